// Benchmark of the submission checks (issue 5 speed targets): the full Z3 report (vacuous,
// tautology, redundant with core, subsumes, deadlock delta) for one new slot-quantified rule
// against bases of 30, 100 and 1,000 rules, through the supervised worker. Targets: median
// <= 50 ms, 200 ms, 2 s; no check exceeds the watchdog bound.
//
//   build-bench/bench/solver_bench [--sizes 30,100,1000] [--queries 15] [--seed 1]
//
// The real workload first (issue 15): the expert library replayed rule by rule, in the order a
// training run submits it and in a shuffled order, against a growing base, with the logged
// transitions of a real training run's database when one is given:
//   solver_bench --library [--db demo-out/rbs.db] [--order file|shuffle|NAME,NAME,...]
//                [--shuffle-seed 1] [--no-search] [--sizes ""]
// Without --order, both the training order and a shuffled order are replayed.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "bench/solver_library.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"
#include "solver/random_rules.h"
#include "solver/supervised.h"

namespace {

using rbs::solver::UniformDouble;

// A rule shaped like the expert library's: a vehicle in a lane window ahead or behind, a speed
// condition, sometimes the quadratic braking-distance gap test.
std::string PaperRule(const rbs::rulebase::Schema& schema, const std::string& name,
                      std::mt19937_64& rng) {
  const std::string action = schema.actions()[rng() % schema.action_count()];
  char buf[512];
  const double lane = 4.0 * static_cast<double>(static_cast<int>(rng() % 3) - 1);
  const double near = UniformDouble(rng, -40, 40);
  const double width = UniformDouble(rng, 5, 40);
  const double speed = UniformDouble(rng, 0, 30);
  std::snprintf(buf, sizeof buf,
                "rule %s: forbid %s when exists v in vehicles: abs(v.y - %.1f) < 2 and "
                "v.x > %.1f and v.x < %.1f and ego.vx > %.1f",
                name.c_str(), action.c_str(), lane, near, near + width, speed);
  std::string text = buf;
  if (rng() % 3 == 0) {
    std::snprintf(buf, sizeof buf, " and ego.vx * ego.vx / 10 + %.1f > v.x - 5 + v.vx * v.vx / 10",
                  UniformDouble(rng, 0, 10));
    text += buf;
  }
  if (rng() % 4 == 0) text += " and v.cos_h * ego.cos_h + v.sin_h * ego.sin_h > 0.9";
  return text + "\n";
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

// The order in which a PPO-RS training run (`rbs demo`, seed 1) submitted the library's rules.
constexpr const char* kTrainingOrder = RBS_TRAINING_ORDER;

struct Args {
  std::vector<int> sizes{30, 100, 1000};
  int queries = 15;
  std::uint64_t seed = 1;
  bool library = false;
  bool search = true;
  std::string db;
  std::string order;
  std::uint64_t shuffle_seed = 1;
};

Args ParseArgs(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (k == "--library") {
      a.library = true;
      continue;
    }
    if (k == "--no-search") {
      a.search = false;
      continue;
    }
    if (i + 1 >= argc) break;
    const std::string v = argv[++i];
    if (k == "--db") {
      a.db = v;
    } else if (k == "--order") {
      a.order = v;
    } else if (k == "--shuffle-seed") {
      a.shuffle_seed = std::strtoull(v.c_str(), nullptr, 10);
    } else if (k == "--sizes") {
      a.sizes.clear();
      for (size_t p = 0; p < v.size() && v != "none";) {
        const size_t q = v.find(',', p);
        a.sizes.push_back(std::atoi(v.substr(p, q - p).c_str()));
        p = q == std::string::npos ? v.size() : q + 1;
      }
    } else if (k == "--queries") {
      a.queries = std::atoi(v.c_str());
    } else if (k == "--seed") {
      a.seed = std::strtoull(v.c_str(), nullptr, 10);
    }
  }
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  const Args args = ParseArgs(argc, argv);
  if (args.library) {
    rbs::bench::LibraryReplayOptions o;
    o.schema_path = RBS_SOURCE_DIR "/examples/schemas/highway.json";
    o.library_path = RBS_SOURCE_DIR "/examples/rules/highway.rules";
    o.db_path = args.db;
    o.search_first = args.search;
    o.shuffle_seed = args.shuffle_seed;
    const std::vector<std::string> orders =
        args.order.empty() ? std::vector<std::string>{kTrainingOrder, "shuffle"}
                           : std::vector<std::string>{args.order};
    for (const std::string& order : orders) {
      o.order = order;
      if (const int rc = rbs::bench::ReplayLibrary(o); rc != 0) return rc;
    }
    if (args.sizes.empty()) return 0;
  }
  std::string error;
  const auto schema =
      rbs::rulebase::LoadSchemaFile(RBS_SOURCE_DIR "/examples/schemas/highway.json", &error);
  if (!schema) {
    std::fprintf(stderr, "error: %s\n", error.c_str());
    return 2;
  }
  std::printf("%-6s %9s %9s %9s %9s %9s %9s %9s %9s %6s\n", "rules", "cold_ms", "median_ms",
              "max_ms", "vac+taut", "redund", "subsumes", "deadlock", "limit_ms", "unk");
  for (int n : args.sizes) {
    std::mt19937_64 rng(args.seed * 1000 + static_cast<std::uint64_t>(n));
    std::string text;
    for (int i = 0; i < n; ++i)
      text += PaperRule(*schema, std::string("b").append(std::to_string(i)), rng);
    auto base = rbs::rulebase::ParseRules(text, "base.rules", *schema);
    if (!base.ok()) {
      std::fprintf(stderr, "error: %s\n", base.ErrorText().c_str());
      return 3;
    }
    rbs::solver::SupervisedVerifier v(*schema);
    v.SetBase(base.rules);
    std::vector<double> total, vt, red, sub, dead;
    double cold = 0, worst = 0;
    int unknown = 0;
    for (int q = 0; q <= args.queries; ++q) {
      auto rule = rbs::rulebase::ParseRules(
                      PaperRule(*schema, std::string("new").append(std::to_string(q)), rng),
                      "new.rules", *schema)
                      .rules.at(0);
      const auto t0 = std::chrono::steady_clock::now();
      const auto a = v.Vacuous(rule);
      const auto b = v.Tautology(rule);
      const auto c = v.Redundant(rule);
      const auto d = v.Subsumes(rule);
      const auto e = v.Deadlock(rule);
      const double ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      for (const auto* r : {&a, &b, &c, &d, &e.check}) {
        unknown += r->result == rbs::solver::Result::kUnknown ? 1 : 0;
        worst = std::max(worst, r->ms);
      }
      if (q == 0) {  // the first query builds the solvers
        cold = ms;
        std::printf(
            "       cold: vacuous %.1f, tautology %.1f, redundant %.1f (%s), subsumes %.1f "
            "(%s), deadlock %.1f (%s) ms\n",
            a.ms, b.ms, c.ms, rbs::solver::ResultName(c.result), d.ms,
            rbs::solver::ResultName(d.result), e.check.ms, rbs::solver::ResultName(e.check.result));
        if (!d.reason.empty()) std::printf("       subsumes: %s\n", d.reason.c_str());
        if (!e.check.reason.empty()) std::printf("       deadlock: %s\n", e.check.reason.c_str());
        continue;
      }
      total.push_back(ms);
      vt.push_back(a.ms + b.ms);
      red.push_back(c.ms);
      sub.push_back(d.ms);
      dead.push_back(e.check.ms);
    }
    std::printf("%-6d %9.1f %9.1f %9.1f %9.2f %9.2f %9.2f %9.2f %9u %6d\n", n, cold, Median(total),
                *std::max_element(total.begin(), total.end()), Median(vt), Median(red), Median(sub),
                Median(dead), v.limits().watchdog_ms, unknown);
    std::printf("       worst single check %.1f ms (watchdog %u ms)\n", worst,
                v.limits().watchdog_ms);
    std::fflush(stdout);
  }
  return 0;
}
