#pragma once
// The rollout buffer of one PPO iteration: num_steps x num_envs transitions, stored step-major
// (index = t * num_envs + e), and generalized advantage estimation (Schulman et al. 2016;
// CleanRL's formulation, safe-rl.md section 2.1 step 3).
#include <Eigen/Dense>
#include <cstdint>
#include <vector>

namespace rbs::rl {

struct RolloutBuffer {
  RolloutBuffer(int observation_size, int num_steps, int num_envs);

  int Size() const { return num_steps * num_envs; }
  int Index(int t, int e) const { return t * num_envs + e; }

  int num_steps, num_envs;
  Eigen::MatrixXd observations;      // observation_size x Size(), as fed to the networks
  std::vector<int> actions;
  std::vector<double> log_probs;     // log pi_old(a|o) under the stored mask
  std::vector<double> values;        // V_old(o)
  std::vector<double> rewards;       // truncation bootstrap already folded in
  std::vector<std::uint8_t> dones;   // the episode ended with this step (terminated/truncated)
  std::vector<std::uint32_t> masks;  // allowed actions at collection time (MaskablePPO)
  // 1 when the action was sampled from the policy; 0 when the shield's default policy chose it
  // (all valid actions forbidden, uniform or fixed fallback): such steps train the critic but
  // not the actor.
  std::vector<std::uint8_t> policy_sampled;
  std::vector<double> advantages, returns;  // filled by ComputeGae
  // The cost signal (the env's cost, truncation bootstrap folded in) and the cost critic's
  // values, advantages and returns; used by ppo-lag and cpo (ComputeCostGae), else zero.
  std::vector<double> costs, cost_values, cost_advantages, cost_returns;
};

// Fills buffer->advantages and ->returns from rewards, values and dones. `last_values[e]` is
// V of each env's observation after the last stored step (ignored where that step ended an
// episode). delta_t = r_t + gamma V_{t+1} (1 - done_t) - V_t; A_t = delta_t + gamma lambda
// (1 - done_t) A_{t+1}; R_t = A_t + V_t.
void ComputeGae(const std::vector<double>& last_values, double gamma, double lambda,
                RolloutBuffer* buffer);

// The same for the cost: costs and cost_values into cost_advantages and cost_returns.
void ComputeCostGae(const std::vector<double>& last_cost_values, double gamma, double lambda,
                    RolloutBuffer* buffer);

}  // namespace rbs::rl
