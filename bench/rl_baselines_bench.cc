// Throughput of the paper's baselines (issue 11) against PPO in the same run: the whole
// training loop on multi_task (simulation, policy, shield, updates), one core, 64-64 MLPs,
// 4 envs, observation normalization on, each with the config `rbs train --algo NAME` uses
// (loop/training_session.h): ppo, ppo-car, ppo-lag, cpo (4 x 512 steps per update),
// shield-ppo-tabular, shield-ppo (64-64 ReLU shield, batch 256, 10 steps every 500).
// Usage: rl_baselines_bench [steps]   (default 100000 per algorithm)
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "loop/sim_env.h"
#include "rl/learned_shield.h"
#include "rl/ppo.h"
#include "rl/tabular_shield.h"

namespace {

using namespace rbs;

double Run(const std::string& algo, std::int64_t steps, double ppo_rate) {
  rl::PpoConfig c;
  c.total_steps = steps;
  c.num_envs = 4;
  c.normalize_observations = true;
  if (algo == "ppo-car") c.replace_catastrophe_reward = true;
  if (algo == "ppo-lag") c.cost_method = rl::CostMethod::kLagrangian;
  if (algo == "cpo") {
    c.cost_method = rl::CostMethod::kCpo;
    c.num_steps = 512;
  }
  auto owned = loop::MakeEnvs("multi_task", c.num_envs);
  std::vector<rl::Env*> envs;
  for (auto& e : owned) envs.push_back(e.get());
  std::unique_ptr<rl::Shield> shield;
  if (algo == "shield-ppo-tabular") shield = std::make_unique<rl::TabularShield>();
  if (algo == "shield-ppo") {
    shield = std::make_unique<rl::LearnedShield>(envs[0]->ObservationSize(),
                                                 envs[0]->ActionCount(), rl::LearnedShieldConfig{});
  }
  rl::PpoTrainer trainer(c, envs, shield.get());
  const auto t0 = std::chrono::steady_clock::now();
  trainer.Train();
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const rl::TrainStats& s = trainer.stats();
  const double rate = s.steps / wall;
  std::printf(
      "%-19s steps %7lld  %6.0f steps/s  %5.2fx ppo  env %4.1f%%  policy %4.1f%%  "
      "shield %4.1f%%  hooks %4.1f%%  update %4.1f%%\n",
      algo.c_str(), static_cast<long long>(s.steps), rate, ppo_rate > 0 ? rate / ppo_rate : 1.0,
      100 * s.seconds_env / wall, 100 * s.seconds_policy / wall, 100 * s.seconds_shield / wall,
      100 * s.seconds_incident / wall, 100 * s.seconds_update / wall);
  return rate;
}

}  // namespace

int main(int argc, char** argv) {
  const std::int64_t steps = argc > 1 ? std::atoll(argv[1]) : 100000;
  std::printf("baselines' training loop on multi_task, one core, 64-64 tanh, 4 envs\n");
  const double ppo = Run("ppo", steps, 0);
  for (const char* a : {"ppo-car", "ppo-lag", "cpo", "shield-ppo-tabular", "shield-ppo"}) {
    Run(a, steps, ppo);
  }
  Run("ppo", steps, ppo);  // again, for the load's drift
  return 0;
}
