#pragma once
// The configuration of a PPO / PPO-RS training run. Defaults are CleanRL's cleanrl/ppo.py
// (../shared/reference/safe-rl.md section 2.1) unless noted; rl.md's documented options are
// fields here. Validate() once at the boundary; a run never starts from an invalid config.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace rbs::rl {

// What the shielded policy does when the shield forbids every task-valid action
// (paper eq. 1, pi_default).
enum class ShieldFallback {
  kUniformValid,  // uniform random among the task-valid actions (the paper, section 5)
  kPolicyValid,   // the policy renormalized over the task-valid actions, shield ignored
                  // (what the authors' code does, safe-rl.md section 1.4 point 3)
  kFixedAction,   // `fallback_action` if task-valid, else the lowest valid action
};

struct PpoConfig {
  // Run.
  std::int64_t total_steps = 500000;  // environment steps over all envs
  std::uint64_t seed = 1;
  int num_envs = 4;     // vectorized environments (one policy forward per step for all)
  int num_steps = 128;  // steps per env per rollout; batch = num_envs * num_steps

  // Optimization.
  double learning_rate = 2.5e-4;
  bool anneal_lr = true;  // linear to 0 over the run
  int update_epochs = 4;
  int num_minibatches = 4;  // must divide the batch
  double adam_epsilon = 1e-5;
  double max_grad_norm = 0.5;  // <= 0: no clipping
  double target_kl = 0.0;      // > 0: stop the epochs when approx-KL exceeds it (CleanRL)

  // Loss.
  double gamma = 0.99;
  double gae_lambda = 0.95;
  bool norm_adv = true;  // per minibatch
  double clip_coef = 0.2;
  bool clip_vloss = true;
  double ent_coef = 0.01;
  double vf_coef = 0.5;
  // Add gamma * V(final observation) to the reward of a truncated (time-limit) step, as SB3
  // does. CleanRL treats truncation as termination; set false to match it exactly.
  bool bootstrap_truncation = true;

  // Networks.
  std::vector<int> hidden = {64, 64};
  bool normalize_observations = false;  // running mean/std (on for the highway tasks in cli/)

  // Shield (PPO-RS). Ignored when training without a shield.
  ShieldFallback fallback = ShieldFallback::kUniformValid;
  int fallback_action = 1;  // for kFixedAction (1 = IDLE in the highway action set)

  // Every problem, one message each ("num_minibatches: 3 does not divide the batch 512");
  // empty when valid.
  std::vector<std::string> Validate() const;

  int BatchSize() const { return num_envs * num_steps; }
  int MinibatchSize() const { return BatchSize() / num_minibatches; }
  std::int64_t Iterations() const { return total_steps / BatchSize(); }
};

// "uniform_valid", "policy_valid", "fixed_action".
const char* FallbackName(ShieldFallback fallback);
// The fallback named `name` (FallbackName's spelling); nullopt for any other text.
std::optional<ShieldFallback> ParseFallback(const std::string& name);

// The config as "key = value" lines (the --config file format), in field order.
std::string ConfigToText(const PpoConfig& config);

// Applies "key = value" lines (# comments, blank lines allowed) on top of *config. Unknown
// keys and unparsable values are errors naming the line, the key and the value; on any error
// *config is unchanged. Returns the list of problems (empty on success). Does not Validate().
std::vector<std::string> ApplyConfigText(const std::string& text, PpoConfig* config);

}  // namespace rbs::rl
