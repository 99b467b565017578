#include "rl/rollout.h"

#include <stdexcept>

namespace rbs::rl {

RolloutBuffer::RolloutBuffer(int observation_size, int steps, int envs)
    : num_steps(steps),
      num_envs(envs),
      observations(observation_size, steps * envs),
      actions(Size()),
      log_probs(Size()),
      values(Size()),
      rewards(Size()),
      dones(Size()),
      masks(Size()),
      policy_sampled(Size()),
      advantages(Size()),
      returns(Size()),
      costs(Size()),
      cost_values(Size()),
      cost_advantages(Size()),
      cost_returns(Size()) {}

namespace {

void Gae(const std::vector<double>& last_values, double gamma, double lambda, const RolloutBuffer& b,
         const std::vector<double>& rewards, const std::vector<double>& values,
         std::vector<double>* advantages, std::vector<double>* returns) {
  if (static_cast<int>(last_values.size()) != b.num_envs) {
    throw std::logic_error("ComputeGae: last_values must have num_envs entries");
  }
  for (int e = 0; e < b.num_envs; ++e) {
    double next_advantage = 0.0;
    double next_value = last_values[e];
    for (int t = b.num_steps - 1; t >= 0; --t) {
      const int i = b.Index(t, e);
      const double not_done = b.dones[i] ? 0.0 : 1.0;
      const double delta = rewards[i] + gamma * next_value * not_done - values[i];
      next_advantage = delta + gamma * lambda * not_done * next_advantage;
      (*advantages)[i] = next_advantage;
      (*returns)[i] = next_advantage + values[i];
      next_value = values[i];
    }
  }
}

}  // namespace

void ComputeCostGae(const std::vector<double>& last_cost_values, double gamma, double lambda,
                    RolloutBuffer* b) {
  Gae(last_cost_values, gamma, lambda, *b, b->costs, b->cost_values, &b->cost_advantages,
      &b->cost_returns);
}

void ComputeGae(const std::vector<double>& last_values, double gamma, double lambda,
                RolloutBuffer* b) {
  if (static_cast<int>(last_values.size()) != b->num_envs) {
    throw std::logic_error("ComputeGae: last_values must have num_envs entries");
  }
  for (int e = 0; e < b->num_envs; ++e) {
    double next_advantage = 0.0;
    double next_value = last_values[e];
    for (int t = b->num_steps - 1; t >= 0; --t) {
      const int i = b->Index(t, e);
      const double not_done = b->dones[i] ? 0.0 : 1.0;
      const double delta = b->rewards[i] + gamma * next_value * not_done - b->values[i];
      next_advantage = delta + gamma * lambda * not_done * next_advantage;
      b->advantages[i] = next_advantage;
      b->returns[i] = next_advantage + b->values[i];
      next_value = b->values[i];
    }
  }
}

}  // namespace rbs::rl
