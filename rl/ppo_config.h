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
  // The shield's declared deadlock semantics (Shield::DeadlockChoice; for the rule shield the
  // least severe actions, rules.md): `fallback_action` when it is among them, else the policy
  // renormalized over them. A shield that declares nothing gets kFixedAction.
  kDeclared,
  // The declared choice, then, among the actions it allows, the one nearest to being allowed
  // (Shield::LeastViolated; for the rule shield the shallowest worst forbidding rule,
  // rulebase/deadlock.h); `fallback_action` on a tie. A shield that says nothing: kDeclared.
  kLeastViolated,
};

// How the trainer uses the cost signal (issue 11, rl.md "The seven algorithms").
enum class CostMethod {
  kNone,        // ppo, ppo-rs, ppo-car, shield-ppo*: the cost is only logged
  kLagrangian,  // ppo-lag: cost critic, learned penalty, penalized surrogate / (1 + lambda)
  kCpo,         // cpo: cost critic, trust-region step of CPO instead of the clipped surrogate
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

  // Safe-RL baselines (issue 11; safe-rl.md sections 1.3, 3). The defaults change nothing.
  // ppo-car (PPOCaR): the reward of a step with cost > 0 is replaced by catastrophe_reward.
  // -100 is about the discounted return of a long episode at gamma 0.99 (1 / (1 - gamma)
  // steps of reward 1); the authors' code used -1e6 on standardized Monte-Carlo returns.
  bool replace_catastrophe_reward = false;
  double catastrophe_reward = -100.0;
  CostMethod cost_method = CostMethod::kNone;
  // The cost critic (kLagrangian, kCpo): same shape as the reward critic, fit to GAE cost
  // returns with these discounts (safety-starter-agents: 0.99 and 0.97).
  double cost_gamma = 0.99;
  double cost_gae_lambda = 0.95;
  // The cost limit C per episode (the paper's 0.01; the authors' code 1e-4), for both.
  double cost_limit = 0.01;
  // kLagrangian: rl/lagrange.h (safety-starter-agents' softplus + Adam; `pid` for OmniSafe's
  // PID Lagrangian with its gains).
  double penalty_init = 1.0;
  double penalty_lr = 0.05;
  bool pid_lagrangian = false;
  double pid_kp = 0.1, pid_ki = 0.01, pid_kd = 0.01;
  int pid_d_delay = 10;
  // kCpo (safety-starter-agents' CPOAgent): trust region delta, CG iterations and damping,
  // backtracking; with cpo_per_step_offset the offset J_c - C is divided by the mean episode
  // length (safety-starter-agents; OmniSafe does not). The critics are fit with this config's
  // epochs, minibatches and learning rate (safety-starter-agents: 80 full-batch steps at 1e-3).
  double cpo_target_kl = 0.01;
  double cpo_damping = 0.1;
  int cpo_cg_iters = 10;
  double cpo_backtrack_coeff = 0.8;
  int cpo_backtrack_iters = 10;
  bool cpo_per_step_offset = true;
  // The Fisher-vector products use every cpo_fvp_stride-th step of the batch (1: all; the
  // authors' safety-starter-agents uses all, OpenAI baselines' TRPO every 5th).
  int cpo_fvp_stride = 4;

  // Every problem, one message each ("num_minibatches: 3 does not divide the batch 512");
  // empty when valid.
  std::vector<std::string> Validate() const;

  int BatchSize() const { return num_envs * num_steps; }
  int MinibatchSize() const { return BatchSize() / num_minibatches; }
  std::int64_t Iterations() const { return total_steps / BatchSize(); }
};

// "none", "lagrangian", "cpo".
const char* CostMethodName(CostMethod method);
std::optional<CostMethod> ParseCostMethod(const std::string& name);

// "uniform_valid", "policy_valid", "fixed_action", "declared", "least_violated".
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
