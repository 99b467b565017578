#pragma once
// Evaluation of a (saved) policy: whole episodes, no learning, optionally shielded.
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "rl/env.h"
#include "rl/policy.h"
#include "rl/ppo_config.h"
#include "rl/shield.h"

namespace rbs::rl {

// One evaluation step, for EvalConfig::on_step.
struct EvalStep {
  int episode = 0, t = 0, task = 0, action = 0;
  std::span<const double> obs;     // the observation the action was chosen in
  std::uint32_t valid = 0, forbidden = 0;  // forbidden: by the shield, within valid
  bool fallback = false;           // every valid action was forbidden
  double reward = 0, cost = 0;
  bool done = false;               // terminated or truncated after this step
};

struct EvalConfig {
  int episodes = 10;        // >= 1
  std::uint64_t seed = 12345;  // episode seeds derive from it (distinct from training's)
  bool greedy = true;       // argmax of the masked policy; false: sample
  int max_steps = 100000;   // per episode, a guard for environments without a time limit
  ShieldFallback fallback = ShieldFallback::kUniformValid;
  int fallback_action = 1;
  std::function<void(const EvalStep&)> on_step = nullptr;  // optional: after every step
};

struct EvalEpisode {
  std::uint64_t episode_seed = 0;
  int task = 0;
  double episode_return = 0, cost = 0;
  int length = 0;
  std::int64_t forbidden_steps = 0;  // steps where the shield forbade a valid action
  std::int64_t fallback_steps = 0;   // steps where it forbade every valid action
  bool crashed_on_fallback = false;  // the catastrophic action was chosen with all forbidden
};

struct EvalResult {
  std::vector<EvalEpisode> episodes;
  double mean_return = 0, std_return = 0, crash_rate = 0, mean_length = 0;
};

// Runs cfg.episodes episodes of `policy` on `env` (sizes must match the policy's), masking
// with `shield` when non-null. Deterministic for cfg.seed.
EvalResult Evaluate(const ActorCritic& policy, Env& env, Shield* shield, const EvalConfig& cfg);

}  // namespace rbs::rl
