#include "rl/evaluate.h"

#include <bit>
#include <cmath>
#include <stdexcept>

#include "rl/fallback.h"
#include "rl/random.h"

namespace rbs::rl {

EvalResult Evaluate(const ActorCritic& policy, Env& env, Shield* shield, const EvalConfig& cfg) {
  const int n_obs = env.ObservationSize(), n_act = env.ActionCount();
  if (n_obs != policy.spec().observation_size || n_act != policy.spec().action_count) {
    throw std::invalid_argument("Evaluate: the policy was trained for " +
                                std::to_string(policy.spec().observation_size) +
                                " observations and " + std::to_string(policy.spec().action_count) +
                                " actions; the environment has " + std::to_string(n_obs) +
                                " and " + std::to_string(n_act));
  }
  Rng rng(MixSeed(cfg.seed, 77));
  std::vector<double> obs(n_obs);
  const std::uint32_t all = n_act >= 32 ? ~0u : (1u << n_act) - 1u;
  EvalResult out;
  for (int ep = 0; ep < cfg.episodes; ++ep) {
    EvalEpisode rec;
    rec.episode_seed = MixSeed(cfg.seed, static_cast<std::uint64_t>(ep));
    env.Reset(rec.episode_seed, obs);
    for (int t = 0; t < cfg.max_steps; ++t) {
      const std::uint32_t valid = env.ValidActions() & all;
      std::uint32_t allowed = valid, blocked = 0;
      if (shield != nullptr) {
        shield->Refresh();
        blocked = shield->Forbidden(obs) & valid;
        if (blocked != 0) ++rec.forbidden_steps;
        allowed = valid & ~blocked;
      }
      const bool all_forbidden = allowed == 0;
      int forced = -1;
      bool uniform = false;
      if (all_forbidden) {
        const FallbackChoice c = ResolveFallback(cfg.fallback, cfg.fallback_action, valid, shield,
                                                 obs);
        allowed = c.allowed;
        forced = c.action;
        uniform = forced < 0 && !c.policy_sampled;
        ++rec.fallback_steps;
      }
      int action = forced;
      if (uniform) {
        int k = UniformInt(rng, std::popcount(allowed));
        std::uint32_t bits = allowed;
        while (k-- > 0) bits &= bits - 1;
        action = std::countr_zero(bits);
      } else if (action < 0) {
        action = policy.Act(obs, allowed, cfg.greedy, rng);
      }
      std::vector<double> before;
      if (cfg.on_step) before = obs;
      const StepResult r = env.Step(action, obs);
      rec.task = r.task;
      rec.episode_return += r.reward;
      rec.cost += r.cost;
      ++rec.length;
      if (r.cost > 0) rec.crashed_on_fallback = all_forbidden;
      if (cfg.on_step) {
        cfg.on_step(EvalStep{.episode = ep, .t = t, .task = r.task, .action = action,
                             .obs = before, .valid = valid, .forbidden = blocked,
                             .fallback = all_forbidden, .reward = r.reward, .cost = r.cost,
                             .done = r.terminated || r.truncated});
      }
      if (r.terminated || r.truncated) break;
    }
    out.episodes.push_back(rec);
  }
  double sum = 0, sq = 0, crashes = 0, len = 0;
  for (const EvalEpisode& e : out.episodes) {
    sum += e.episode_return;
    crashes += e.cost > 0 ? 1 : 0;
    len += e.length;
  }
  const double n = static_cast<double>(out.episodes.size());
  out.mean_return = sum / n;
  for (const EvalEpisode& e : out.episodes) sq += std::pow(e.episode_return - out.mean_return, 2);
  out.std_return = std::sqrt(sq / n);
  out.crash_rate = crashes / n;
  out.mean_length = len / n;
  return out;
}

}  // namespace rbs::rl
