// Throughput of the PPO / PPO-RS training loop (rl/ only): environment steps per second of
// the whole loop (rollout, policy forward, shield, updates) on one core with the 64-64 MLP,
// and the shield's share of the wall time. Two environments:
//   cartpole  CartPole-v1 (4 observations, 2 actions)
//   synth88   a synthetic environment with the highway observation size (88 features,
//             5 actions) and nearly free dynamics: the learning side's cost per step, i.e.
//             the budget left for the simulator at a target of 3,000 steps/s.
// The shield is a 30-rule threshold shield (each rule: one feature against a constant,
// forbidding one action), queried in one batch per step.
// Usage: rl_train_bench [steps]   (default 200000)
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

#include "rl/cartpole.h"
#include "rl/ppo.h"
#include "rl/random.h"

namespace {

using namespace rbs::rl;

class Synth88 : public Env {
 public:
  int ActionCount() const override { return 5; }
  int ObservationSize() const override { return 88; }
  void Reset(std::uint64_t seed, std::span<double> obs) override {
    rng_.seed(seed);
    t_ = 0;
    for (double& v : obs) v = StandardNormal(rng_);
  }
  StepResult Step(int action, std::span<double> obs) override {
    for (int i = 0; i < 88; ++i) obs[i] = 0.9 * obs[i] + 0.1 * StandardNormal(rng_);
    StepResult r;
    r.reward = action == 3 ? 1.0 : 0.5;
    r.truncated = ++t_ >= 40;
    return r;
  }

 private:
  Rng rng_;
  int t_ = 0;
};

class ThresholdShield : public Shield {
 public:
  ThresholdShield(int obs_size, int actions, int rules) {
    Rng rng(99);
    for (int k = 0; k < rules; ++k) {
      rules_.push_back({UniformInt(rng, obs_size), 1.0 + Uniform01(rng), UniformInt(rng, actions)});
    }
  }
  std::uint32_t Forbidden(std::span<const double> obs) override {
    std::uint32_t m = 0;
    for (const Rule& r : rules_) {
      if (obs[r.feature] > r.threshold) m |= 1u << r.action;
    }
    return m;
  }
  int ActiveRuleCount() const override { return static_cast<int>(rules_.size()); }

 private:
  struct Rule {
    int feature;
    double threshold;
    int action;
  };
  std::vector<Rule> rules_;
};

template <typename E>
void Run(const char* name, std::int64_t steps, bool shielded) {
  PpoConfig c;
  c.total_steps = steps;
  c.num_envs = 4;
  c.normalize_observations = true;
  std::vector<std::unique_ptr<E>> owned;
  std::vector<Env*> envs;
  for (int i = 0; i < c.num_envs; ++i) {
    owned.push_back(std::make_unique<E>());
    envs.push_back(owned.back().get());
  }
  ThresholdShield shield(envs[0]->ObservationSize(), envs[0]->ActionCount(), 30);
  PpoTrainer trainer(c, envs, shielded ? &shield : nullptr);
  const auto t0 = std::chrono::steady_clock::now();
  trainer.Train();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const TrainStats& s = trainer.stats();
  std::printf(
      "%-8s %-7s steps %8lld  %8.0f steps/s  %6.1f us/step  shares: env %4.1f%% policy %4.1f%% "
      "shield %4.2f%% update %4.1f%%\n",
      name, shielded ? "ppo-rs" : "ppo", static_cast<long long>(s.steps), s.steps / wall,
      1e6 * wall / s.steps, 100 * s.seconds_env / wall, 100 * s.seconds_policy / wall,
      100 * s.seconds_shield / wall, 100 * s.seconds_update / wall);
}

}  // namespace

int main(int argc, char** argv) {
  const std::int64_t steps = argc > 1 ? std::atoll(argv[1]) : 200000;
  std::printf("PPO training loop, one core, 64-64 tanh MLPs, 4 envs, CleanRL defaults\n");
  Run<CartPole>("cartpole", steps, false);
  Run<CartPole>("cartpole", steps, true);
  Run<Synth88>("synth88", steps, false);
  Run<Synth88>("synth88", steps, true);
  return 0;
}
