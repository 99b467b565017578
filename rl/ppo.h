#pragma once
// PPO and PPO-RS training (rl.md, "PPO core"; paper section 5 and equations 1 and 3).
//
//   rbs::rl::PpoConfig config{.total_steps = 100000, .seed = 7};
//   std::vector<std::unique_ptr<CartPole>> owned = ...;   // config.num_envs environments
//   rbs::rl::PpoTrainer trainer(config, envs, /*shield=*/nullptr);
//   trainer.Train(&observer);
//   SavePolicy(trainer.policy(), "policy.bin");
//
// Each step: one batched forward pass of actor and critic over all environments, one batched
// shield query, then per environment: allowed = ValidActions() & ~forbidden (if empty, the
// configured fallback), sample from the masked policy, Step. The allowed mask is stored with
// the step and reused in the update (MaskablePPO). On a step with cost > 0 the trainer hands
// the episode to Shield::OnIncident; at every episode end to Shield::OnEpisodeEnd; between
// steps it calls Shield::Refresh. Deterministic for a seed (given deterministic envs/shield).
//
// The same trainer runs the cost-aware baselines (issue 11), chosen by PpoConfig fields:
// - replace_catastrophe_reward (ppo-car): a step with cost > 0 gets catastrophe_reward.
// - cost_method kLagrangian (ppo-lag): a cost critic (same shape as the critic, its own Adam)
//   and GAE cost advantages from the same rollout; before each update the penalty lambda is
//   updated from the mean cost of the episodes that ended in the rollout (rl/lagrange.h; no
//   update when none ended); the clipped surrogate uses the advantage
//   (A_norm - lambda A_c_centred) / (1 + lambda), with A normalized over the whole batch
//   (safety-starter-agents and OmniSafe) instead of per minibatch.
// - cost_method kCpo (cpo): the same critics; the actor takes CPO's trust-region step
//   (rl/cpo_math.h, CpoUpdate in rl/cpo_update.cc) instead of the clipped-surrogate epochs.
// Shields (ppo-rs, shield-ppo, shield-ppo-tabular) combine with any of them.
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "rl/adam.h"
#include "rl/env.h"
#include "rl/policy.h"
#include "rl/ppo_config.h"
#include "rl/random.h"
#include "rl/rollout.h"
#include "rl/shield.h"

namespace rbs::rl {

// One finished episode.
struct EpisodeRecord {
  int env_index = 0;
  std::int64_t episode = 0;        // index of the episode within its environment
  std::uint64_t episode_seed = 0;  // the seed it was reset with (replay)
  int task = 0;
  std::int64_t step = 0;           // global environment steps when it ended
  double episode_return = 0.0;     // undiscounted sum of rewards
  double cost = 0.0;               // sum of costs (1 when it ended in a collision)
  int length = 0;
  bool terminated = false;         // false: truncated by the time limit
  int active_rules = 0;            // Shield::ActiveRuleCount() at the end (0 without a shield)
};

// Cumulative counters and timings of a run, plus the losses of the last update.
struct TrainStats {
  std::int64_t steps = 0, episodes = 0, catastrophes = 0;
  int iterations = 0, total_iterations = 0;
  // Steps on which the shield forbade at least one task-valid action; steps on which it
  // forbade all of them (the fallback acted); per action, how often it was forbidden while valid.
  std::int64_t shield_interventions = 0, shield_fallbacks = 0;
  // Fallback steps decided by the shield's declared deadlock semantics (ShieldFallback::
  // kDeclared and a shield that declares one).
  std::int64_t shield_declared = 0;
  std::array<std::int64_t, 32> forbidden_by_action{};
  int rules_taken = 0;  // sum of OnIncident's return values
  // Wall-clock seconds by phase (steady clock).
  double seconds_total = 0, seconds_env = 0, seconds_policy = 0, seconds_shield = 0,
         seconds_incident = 0, seconds_update = 0;
  // Last update.
  double learning_rate = 0, policy_loss = 0, value_loss = 0, entropy = 0, approx_kl = 0,
         clip_fraction = 0;
  // The cost side (ppo-lag, cpo): the penalty lambda after the last update, the mean
  // episodic cost of the last rollout that ended an episode, the cost critic's loss; CPO's
  // case (rl/cpo_math.h CpoCase, -1 before the first update) and whether the line search
  // accepted a step; how many CPO steps were rejected in total.
  double lagrange_multiplier = 0, mean_episode_cost = 0, cost_value_loss = 0;
  int cpo_case = -1;
  bool cpo_accepted = false;
  std::int64_t cpo_rejected = 0;
};

class TrainObserver {
 public:
  virtual ~TrainObserver() = default;
  virtual void OnEpisode(const EpisodeRecord& episode) { (void)episode; }
  // After every update.
  virtual void OnIteration(const TrainStats& stats) { (void)stats; }
  // Polled once per iteration; true stops the run after the current update.
  virtual bool StopRequested() { return false; }
};

class PpoTrainer {
 public:
  // `envs`: config.num_envs environments (not owned) with equal ActionCount() (<= 32) and
  // ObservationSize(). `shield`: null for plain PPO (task-valid masks only); not owned.
  // Precondition: config.Validate() is empty (checked; throws std::invalid_argument).
  PpoTrainer(const PpoConfig& config, std::vector<Env*> envs, Shield* shield);
  ~PpoTrainer();

  // Runs config.Iterations() iterations (collect + update), or until the observer asks to stop.
  void Train(TrainObserver* observer = nullptr);

  // One iteration (Collect, then Update); returns false when the run is complete.
  bool RunIteration(TrainObserver* observer = nullptr);

  // The two halves of an iteration, public for tests: Collect fills buffer() with num_steps
  // steps of every env and computes GAE; Update runs the epochs over buffer() with the learning
  // rate in stats().learning_rate.
  void Collect(TrainObserver* observer);
  void Update();

  // The cost critic (ppo-lag, cpo); null otherwise.
  const Mlp* cost_critic() const { return cost_critic_.get(); }
  const ActorCritic& policy() const { return *policy_; }
  ActorCritic& policy() { return *policy_; }
  const TrainStats& stats() const { return stats_; }
  const RolloutBuffer& buffer() const { return buffer_; }
  const PpoConfig& config() const { return config_; }

 private:
  struct EnvState {
    std::int64_t episode = 0;
    std::uint64_t episode_seed = 0;
    double episode_return = 0, episode_cost = 0;
    int length = 0, task = 0;
    std::vector<int> actions;                       // this episode (when a shield is present)
    std::vector<std::vector<double>> observations;  // raw, before each action
  };

  void ResetEnv(int e);
  void StepEnv(int e, int t, std::uint32_t allowed, bool policy_sampled,
               std::span<const double> logits, double value, TrainObserver* observer);
  std::uint32_t AllowedMask(int e, std::uint32_t forbidden, bool* policy_sampled);
  // `forced` >= 0: the fallback's action; else the policy (policy_sampled) or uniform.
  int ChooseAction(std::span<const double> logits, std::uint32_t allowed, bool policy_sampled,
                   int forced,
                   double* log_prob);
  void FinishEpisode(int e, const StepResult& result, TrainObserver* observer);
  void CpoUpdate();      // rl/cpo_update.cc
  void UpdateCritics();  // the reward and cost critics alone (CPO)
  bool HasCostCritic() const { return config_.cost_method != CostMethod::kNone; }

  PpoConfig config_;
  std::vector<Env*> envs_;
  Shield* shield_;
  int obs_size_, action_count_;
  Rng rng_;
  std::unique_ptr<ActorCritic> policy_;
  Adam actor_adam_, critic_adam_;
  RolloutBuffer buffer_;
  Eigen::MatrixXd raw_obs_;  // obs_size x num_envs, the current observation of each env
  std::vector<std::uint32_t> forbidden_;
  std::vector<int> forced_;  // per env: the fallback's action this step, -1 when none
  std::vector<EnvState> env_state_;
  TrainStats stats_;
  // The cost side.
  std::unique_ptr<Mlp> cost_critic_;
  std::unique_ptr<Adam> cost_adam_;
  std::unique_ptr<class Lagrange> lagrange_;
  double rollout_cost_ = 0, rollout_length_ = 0;
  int rollout_episodes_ = 0;
  double last_mean_cost_ = 0, last_mean_length_ = 1;
};

}  // namespace rbs::rl
