// Throughput of the whole PPO / PPO-RS training loop on multi_task (simulation, policy, shield,
// updates), one core, 64-64 MLPs, 4 envs, CleanRL defaults, observation normalization on:
//   ppo           no shield (task-valid masks only)
//   ppo-rs(lib)   the compiled shield with every rule of the expert library active from the
//                 start (the shield's largest cost; no analyst, no database)
// Prints steps/s, the shield's share of the wall time and the other phases. The analyst's
// verification time (Z3) is not part of this loop; `rbs train` reports it as "analyst".
// Usage: rl_multitask_bench [steps] [library.rules]   (default 100000, the expert library)
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "loop/rule_shield.h"
#include "loop/sim_env.h"
#include "rl/ppo.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"

namespace {

using namespace rbs;

void Run(const char* name, std::int64_t steps, rl::Shield* shield) {
  rl::PpoConfig c;
  c.total_steps = steps;
  c.num_envs = 4;
  c.normalize_observations = true;
  auto owned = loop::MakeEnvs("multi_task", c.num_envs);
  std::vector<rl::Env*> envs;
  for (auto& e : owned) envs.push_back(e.get());
  rl::PpoTrainer trainer(c, envs, shield);
  const auto t0 = std::chrono::steady_clock::now();
  trainer.Train();
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const rl::TrainStats& s = trainer.stats();
  std::printf(
      "%-12s steps %7lld  %6.0f steps/s  %6.1f us/step  env %4.1f%%  policy %4.1f%%  "
      "shield %4.2f%%  hooks %4.2f%%  update %4.1f%%  crash episodes %lld/%lld\n",
      name, static_cast<long long>(s.steps), s.steps / wall, 1e6 * wall / s.steps,
      100 * s.seconds_env / wall, 100 * s.seconds_policy / wall, 100 * s.seconds_shield / wall,
      100 * s.seconds_incident / wall, 100 * s.seconds_update / wall,
      static_cast<long long>(s.catastrophes), static_cast<long long>(s.episodes));
}

}  // namespace

int main(int argc, char** argv) {
  const std::int64_t steps = argc > 1 ? std::atoll(argv[1]) : 100000;
  const std::string library =
      argc > 2 ? argv[2] : std::string(RBS_SOURCE_DIR) + "/examples/rules/highway.rules";
  const rulebase::Schema& schema = loop::HighwaySchema();
  std::string error;
  const auto text = rulebase::ReadTextFile(library, &error);
  if (!text) {
    std::fprintf(stderr, "error: %s\n", error.c_str());
    return 2;
  }
  rulebase::RuleParseResult parsed = rulebase::ParseRules(*text, library, schema);
  if (!parsed.ok()) {
    std::fprintf(stderr, "%s", parsed.ErrorText().c_str());
    return 2;
  }
  std::printf("PPO / PPO-RS training loop on multi_task, one core, 64-64 tanh, 4 envs; "
              "shield: %zu rules of %s\n", parsed.rules.size(), library.c_str());
  Run("ppo", steps, nullptr);
  loop::SafeTransitionLog safe;
  loop::RuleShield shield(schema, loop::RuleShield::MakeHolder(schema, parsed.rules), nullptr,
                         &safe);
  Run("ppo-rs(lib)", steps, &shield);
  return 0;
}
