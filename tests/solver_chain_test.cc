// The verifier with chained rules (forbidden/allowed, rulebase/strata.h) against brute force.
//
// A grid schema: scalars x, y in [0, 6] and a bool b; rules compare x and y with integers
// only. Every condition is then constant on each cell of the integer grid (open intervals and
// the integer points), so the grid of multiples of 1/2 holds a point of every cell and
// enumerating it decides vacuous, tautology, redundant and deadlock exactly.
#include <catch2/catch.hpp>

#include <random>
#include <sstream>

#include "rulebase/eval_exact.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"
#include "rulebase/strata.h"
#include "solver/verifier.h"
#include "tests/test_scale.h"

namespace rbs::solver {
namespace {

const rulebase::Schema& Grid() {
  static const rulebase::Schema schema = [] {
    const char* json = R"({"name": "grid", "actions": ["a", "b", "c"], "features": [
      {"name": "x", "type": "real", "lo": 0, "hi": 6},
      {"name": "y", "type": "real", "lo": 0, "hi": 6},
      {"name": "wet", "type": "bool", "lo": 0, "hi": 1}]})";
    std::string error;
    auto s = rulebase::ParseSchemaJson(json, "grid.json", &error);
    if (!s) FAIL("grid schema: " << error);
    return *s;
  }();
  return schema;
}

std::vector<std::vector<double>> GridPoints() {
  std::vector<std::vector<double>> out;
  for (int i = 0; i <= 12; ++i) {
    for (int j = 0; j <= 12; ++j) {
      for (int w = 0; w <= 1; ++w) out.push_back({i / 2.0, j / 2.0, double(w)});
    }
  }
  return out;
}

// A random rule for action `action`; chained tests only on actions below it (no cycles).
std::string RandomRule(std::mt19937_64& rng, const std::string& name, int action) {
  const char* actions[] = {"a", "b", "c"};
  auto atom = [&]() -> std::string {
    const int k = static_cast<int>(rng() % 5) + 1;
    switch (rng() % (action > 0 ? 8 : 6)) {
      case 0: return "x > " + std::to_string(k);
      case 1: return "x <= " + std::to_string(k);
      case 2: return "y >= " + std::to_string(k);
      case 3: return "y < " + std::to_string(k);
      case 4: return "wet";
      case 5: return "not wet";
      case 6: return std::string("forbidden(") + actions[rng() % static_cast<unsigned>(action)] + ")";
      default: return std::string("allowed(") + actions[rng() % static_cast<unsigned>(action)] + ")";
    }
  };
  std::string cond = atom();
  const int more = static_cast<int>(rng() % 3);
  for (int i = 0; i < more; ++i) cond += (rng() % 3 == 0 ? " or " : " and ") + atom();
  return "rule " + name + ": forbid " + actions[action] + " when " + cond + "\n";
}

struct Brute {
  bool vacuous = true, tautology = true, redundant = true, new_deadlock = false;
};

Brute BruteForce(const std::vector<rulebase::Rule>& base, const rulebase::Rule& cand) {
  const auto& s = Grid();
  std::vector<rulebase::Rule> with = base;
  with.push_back(cand);
  const std::uint32_t all = 0b111;
  Brute b;
  for (const auto& p : GridPoints()) {
    const std::uint32_t before = rulebase::ExactForbidden(base, s, p);
    std::vector<int> fired;
    const std::uint32_t after = rulebase::ExactForbidden(with, s, p, &fired);
    const bool fires = !fired.empty() && fired.back() == static_cast<int>(with.size()) - 1;
    b.vacuous = b.vacuous && !fires;
    b.tautology = b.tautology && fires;
    if (fires) {
      for (int a : cand.actions) b.redundant = b.redundant && (before >> a & 1u);
    }
    b.new_deadlock = b.new_deadlock || (after == all && before != all);
  }
  return b;
}

}  // namespace

TEST_CASE("chained rules: the verifier's answers agree with brute force on the grid") {
  std::mt19937_64 rng(7);
  int chained_candidates = 0, deadlocks = 0, redundant = 0, unknown_deadlock = 0;
  const int trials = rbs::test::Scaled(120, 60);  // 60 in a sanitized build
  for (int trial = 0; trial < trials; ++trial) {
    std::string text;
    const int n = 2 + static_cast<int>(rng() % 4);
    for (int i = 0; i < n; ++i) {
      text += RandomRule(rng, "r" + std::to_string(i), static_cast<int>(rng() % 3));
    }
    // The candidate forbids a random action and may be tested by chained base rules.
    text += RandomRule(rng, "cand", static_cast<int>(rng() % 3));
    rulebase::RuleParseResult parsed = rulebase::ParseRules(text, "t.rules", Grid());
    if (!parsed.ok()) continue;  // a cycle through the candidate: refused, as it should be
    std::vector<rulebase::Rule> base(parsed.rules.begin(), parsed.rules.end() - 1);
    const rulebase::Rule cand = parsed.rules.back();
    chained_candidates += cand.tests != 0 || rulebase::AnyTests(base, rulebase::ActionMask(cand));
    const Brute truth = BruteForce(base, cand);
    Verifier v(Grid());
    v.SetBase(base);
    INFO(text);
    const Result vac = v.Vacuous(cand).result;
    REQUIRE(vac != Result::kUnknown);
    CHECK((vac == Result::kFail) == truth.vacuous);
    if (truth.vacuous) continue;
    const Result taut = v.Tautology(cand).result;
    REQUIRE(taut != Result::kUnknown);
    CHECK((taut == Result::kFail) == truth.tautology);
    const Result red = v.Redundant(cand).result;
    REQUIRE(red != Result::kUnknown);
    CHECK((red == Result::kFail) == truth.redundant);
    redundant += truth.redundant;
    const DeadlockResult d = v.Deadlock(cand);
    if (d.check.result == Result::kUnknown) {
      // Only where chained base rules test the candidate's actions, and never hiding one.
      CHECK(rulebase::AnyTests(base, rulebase::ActionMask(cand)));
      ++unknown_deadlock;
      continue;
    }
    CHECK((d.check.result == Result::kFail) == truth.new_deadlock);
    deadlocks += truth.new_deadlock;
    if (d.check.result == Result::kFail) {
      REQUIRE(d.witness);
      // The witness is a real new deadlock.
      std::vector<rulebase::Rule> with = base;
      with.push_back(cand);
      CHECK(rulebase::ExactForbidden(with, Grid(), d.witness->observation) == 0b111u);
      CHECK(rulebase::ExactForbidden(base, Grid(), d.witness->observation) != 0b111u);
    }
  }
  // The random sets exercise what they should.
  CHECK(chained_candidates > trials / 4);
  CHECK(deadlocks > 0);
  CHECK(redundant > 0);
  CHECK(unknown_deadlock * 4 < trials);
  WARN(chained_candidates << " chained cases, " << deadlocks << " new deadlocks, " << redundant
                          << " redundant, " << unknown_deadlock << " deadlock unknown");
}

TEST_CASE("chained rules: a candidate that chained base rules test changes the deadlock answer") {
  // turn.b fires where a is forbidden; adding a.x (forbid a when x > 3) makes b forbidden there
  // too, and c.all forbids c everywhere with y < 2: a new deadlock only through the chain.
  const auto base = rulebase::ParseRules(
      "rule b.chain: forbid b when forbidden(a)\nrule c.low: forbid c when y < 2\n", "t", Grid());
  REQUIRE(base.ok());
  const auto cand = rulebase::ParseRules("rule a.x: forbid a when x > 3\n", "c", Grid());
  REQUIRE(cand.ok());
  Verifier v(Grid());
  v.SetBase(base.rules);
  const DeadlockResult d = v.Deadlock(cand.rules[0]);
  REQUIRE(d.check.result == Result::kFail);
  REQUIRE(d.witness);
  CHECK(d.witness->observation[0] > 3);
  CHECK(d.witness->observation[1] < 2);
  // Redundancy sees through the chain too: b.chain is implied by a rule forbidding b there.
  v.AddRule(cand.rules[0]);
  const auto tight = rulebase::ParseRules("rule b.tight: forbid b when x > 4\n", "t2", Grid());
  CHECK(v.Redundant(tight.rules[0]).result == Result::kFail);
}

}  // namespace rbs::solver
