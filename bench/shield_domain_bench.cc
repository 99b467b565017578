// Cost of the shield's domain-invariant check (issue 28): the compiled expert library on
// simulated multi_task observations (all inside the domain), evaluated with the range check
// only (ShieldEvaluator's default) and with the invariant check that training's RuleShield,
// Python's rbs.Shield and `rbs shield eval` turn on. Alternates the two, three rounds each.
//
//   build-bench/bench/shield_domain_bench [--quick]
#include <ctime>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "loop/sim_env.h"
#include "rulebase/compiled.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"
#include "sim/world.h"

namespace {

double ThreadSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace rbs;
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  const rulebase::Schema& schema = loop::HighwaySchema();
  std::string error;
  const std::optional<std::string> text =
      rulebase::ReadTextFile(std::string(RBS_SOURCE_DIR) + "/examples/rules/highway.rules", &error);
  if (!text) {
    std::fprintf(stderr, "error: %s\n", error.c_str());
    return 2;
  }
  const rulebase::RuleParseResult lib = rulebase::ParseRules(*text, "highway.rules", schema);
  if (!lib.ok()) {
    std::fprintf(stderr, "%s", lib.ErrorText().c_str());
    return 2;
  }
  // Observations from random-action episodes of every task.
  const int count = quick ? 5000 : 20000;
  const std::size_t dim = static_cast<std::size_t>(schema.size());
  std::vector<double> obs(dim * static_cast<std::size_t>(count));
  sim::World world = sim::World::Create("multi_task", std::nullopt).value();
  std::mt19937_64 rng(5);
  std::uint64_t seed = 1;
  world.Reset(seed);
  for (int i = 0; i < count; ++i) {
    world.Observation(std::span<double>(obs.data() + static_cast<std::size_t>(i) * dim, dim));
    const sim::StepResult r = world.Step(static_cast<sim::Action>(rng() % 5));
    if (r.terminated || r.truncated) world.Reset(++seed);
  }
  const auto shield = rulebase::CompiledShield::Compile(schema, lib.rules);
  const int reps = quick ? 20 : 100;
  double ns[2] = {0, 0};
  std::int64_t refused[2] = {0, 0};
  std::uint32_t sink = 0;
  for (int round = 0; round < 3; ++round) {
    for (int check = 0; check < 2; ++check) {
      rulebase::ShieldEvaluator eval(shield);
      eval.set_check_invariants(check == 1);
      const double t0 = ThreadSeconds();
      for (int r = 0; r < reps; ++r) {
        for (int i = 0; i < count; ++i) {
          sink ^= eval.Forbidden(
              std::span<const double>(obs.data() + static_cast<std::size_t>(i) * dim, dim));
        }
      }
      ns[check] += (ThreadSeconds() - t0) * 1e9 / (static_cast<double>(reps) * count * 3);
      refused[check] = eval.refused();
    }
  }
  std::printf("compiled expert library on %d simulated multi_task observations (thread CPU):\n",
              count);
  std::printf("  ranges only          %8.1f ns/obs (refused %lld)\n", ns[0],
              static_cast<long long>(refused[0]));
  std::printf("  ranges + invariants  %8.1f ns/obs (refused %lld)  ratio %.2f%s\n", ns[1],
              static_cast<long long>(refused[1]), ns[1] / ns[0], sink == 12345u ? " " : "");
  return 0;
}
