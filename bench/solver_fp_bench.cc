// Benchmark of the false-positive check (issue 5 target: 1 million logged transitions in under
// 1 s): one library-like rule scanned over 1M random highway transitions with the compiled
// evaluator, each hit confirmed by the exact reference evaluator. The baseline in the same run
// is the exact evaluator alone on the first 100k transitions of the same action.
//
//   build-solver/bench/solver_fp_bench [--rows 1000000] [--seed 1]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "audit/transitions.h"
#include "rulebase/eval_exact.h"
#include "rulebase/rule_gen.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"

namespace {

// Observations that look like highway traffic. `spread`: the range of vehicle x in metres
// (narrow = dense traffic, so the rule fires on many rows).
std::vector<double> Observation(const rbs::rulebase::Schema& schema, std::mt19937_64& rng,
                                double spread) {
  auto obs = rbs::rulebase::RandomObservation(schema, rng);
  obs[schema.FlatIndex("ego.vx")] = 20 + 10 * rbs::rulebase::UniformDouble(rng, -1, 1);
  for (int s = 0; s < 10; ++s) {
    const std::string p = "vehicles." + std::to_string(s) + ".";
    obs[schema.FlatIndex(p + "x")] = rbs::rulebase::UniformDouble(rng, -spread, spread);
    obs[schema.FlatIndex(p + "y")] = 4.0 * static_cast<int>(rng() % 3) - 4.0;
    obs[schema.FlatIndex(p + "cos_h")] = 1;
    obs[schema.FlatIndex(p + "sin_h")] = 0;
  }
  obs[schema.FlatIndex("ego.cos_h")] = 1;
  obs[schema.FlatIndex("ego.sin_h")] = 0;
  return obs;
}

}  // namespace

int main(int argc, char** argv) {
  int rows = 1'000'000;
  std::uint64_t seed = 1;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::string(argv[i]) == "--rows") rows = std::atoi(argv[i + 1]);
    if (std::string(argv[i]) == "--seed") seed = std::strtoull(argv[i + 1], nullptr, 10);
  }
  std::string error;
  const auto schema =
      rbs::rulebase::LoadSchemaFile(RBS_SOURCE_DIR "/examples/schemas/highway.json", &error);
  if (!schema) {
    std::fprintf(stderr, "error: %s\n", error.c_str());
    return 2;
  }
  // A library-like rear-end rule; `narrow` looks 15 m ahead (few logged safe transitions are
  // forbidden), `wide` uses the braking-distance test (many are: the worst case).
  const auto parsed = rbs::rulebase::ParseRules(
      "rule narrow: forbid faster, idle when exists v in vehicles:\n"
      "  abs(v.y) < 2 and v.x > 0 and v.x < 15 and v.cos_h * ego.cos_h + v.sin_h * ego.sin_h > 0.9"
      "\n  and ego.vx - v.vx > 8\n"
      "rule wide: forbid faster, idle when exists v in vehicles:\n"
      "  abs(v.y) < 2 and v.x > 0 and v.cos_h * ego.cos_h + v.sin_h * ego.sin_h > 0.9\n"
      "  and (ego.vx + 5) + (ego.vx + 5) * (ego.vx + 5) / 10 > v.x - 6 + (ego.vx + v.vx) * "
      "(ego.vx + v.vx) / 10\n",
      "bench.rules", *schema);
  if (!parsed.ok()) {
    std::fprintf(stderr, "error: %s\n", parsed.ErrorText().c_str());
    return 2;
  }
  std::printf("%-8s %-8s %8s %9s %9s %11s %9s %10s %12s\n", "rule", "traffic", "rows", "checked",
              "forbidden", "unconfirmed", "scan_ms", "M rows/s", "exact ns/row");
  bool met = true;
  for (const auto& rule : parsed.rules) {
    for (double spread : {200.0, 60.0}) {
      rbs::audit::MemoryTransitionLog log(schema->size(), 1024);
      std::mt19937_64 rng(seed);
      for (int i = 0; i < rows; ++i) {
        log.Add(Observation(*schema, rng, spread), static_cast<int>(rng() % 5),
                {"bench", i / 1000, i % 1000, "highway"});
      }
      const auto t0 = std::chrono::steady_clock::now();
      const rbs::audit::FalsePositiveResult fp = rbs::audit::ScanFalsePositives(*schema, rule, log);
      const double ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      // Baseline: the exact evaluator alone on the first 100k rows with a forbidden action.
      std::int64_t seen = 0;
      const auto t1 = std::chrono::steady_clock::now();
      log.ForEachBatch([&](const rbs::audit::TransitionBatch& b) {
        for (int i = 0; i < b.count && seen < 100'000; ++i) {
          if (b.actions[i] != 1 && b.actions[i] != 3) continue;
          ++seen;
          (void)rbs::rulebase::EvaluateExact(
              rule, *schema, b.observations.subspan(i * schema->size(), schema->size()));
        }
      });
      const double exact_ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count();
      std::printf("%-8s %-8s %8d %9lld %9lld %11lld %9.1f %10.2f %12.0f\n", rule.name.c_str(),
                  spread > 100 ? "sparse" : "dense", rows, static_cast<long long>(fp.checked),
                  static_cast<long long>(fp.forbidden), static_cast<long long>(fp.unconfirmed), ms,
                  rows / ms / 1000.0, exact_ms * 1e6 / static_cast<double>(seen));
      if (rule.name == "narrow") met = met && ms < 1000;
    }
  }
  std::printf("target (rule narrow, 1M rows < 1000 ms): %s\n", met ? "met" : "MISSED");
  return 0;
}
