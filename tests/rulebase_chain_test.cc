// Stratified chaining (rules.md 1.1, rulebase/strata.h): forbidden(a) / allowed(a) in the
// language, cycle errors, the printer's fixed point, the exact stratified semantics, flattening
// and the compiled shield against the exact evaluation.
#include <catch2/catch.hpp>

#include <random>

#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "rulebase/printer.h"
#include "rulebase/rule_gen.h"
#include "rulebase/strata.h"
#include "tests/rulebase_test_util.h"
#include "tests/test_scale.h"

using namespace rbs::rulebase;
using rbs::test::FirstError;
using rbs::test::MustParse;
using rbs::test::Scaled;
using rbs::test::ToySchema;

namespace {

// go is forbidden near a car ahead; stop when wet; turn when go is forbidden and a car backs
// up; a third stratum forbids stop when turn is allowed and a car is fast (stop is then
// forbidden by two strata, which is no cycle: stop.fast tests turn only).
const char* kChain = R"(
rule near.go: forbid go when exists c in cars: c.x > 0 and c.x < 10
rule wet.stop: forbid stop when wet
rule turn.chain "no turn when blocked": forbid turn when forbidden(go) and exists c in cars: c.v < 0
rule stop.fast: forbid stop when allowed(turn) and exists c in cars: c.fast
)";

std::vector<double> Toy(double me_x, double speed, std::vector<std::array<double, 4>> cars,
                        bool wet, double limit) {
  std::vector<double> obs(static_cast<std::size_t>(ToySchema().size()), 0.0);
  obs[0] = me_x;
  obs[1] = speed;
  for (std::size_t s = 0; s < cars.size(); ++s) {
    for (int k = 0; k < 4; ++k) obs[2 + 4 * s + static_cast<std::size_t>(k)] = cars[s][static_cast<std::size_t>(k)];
  }
  obs[14] = wet ? 1 : 0;
  obs[15] = limit;
  return obs;
}

}  // namespace

TEST_CASE("chaining: forbidden/allowed parse, record what they test, and print back") {
  const auto rules = MustParse(kChain, ToySchema());
  REQUIRE(rules.size() == 4);
  CHECK(rules[0].tests == 0);
  CHECK(rules[2].tests == 0b001u);  // go
  CHECK(rules[3].tests == 0b100u);  // turn
  // allowed(a) is not forbidden(a) in the resolved form.
  CHECK(ExprToString(*rules[3].when, ToySchema()) ==
        "((not forbidden(turn)) and (exists v0 in cars: v0.fast))");
  // The canonical text parses back to itself.
  for (const Rule& r : rules) {
    const auto again = MustParse(r.canonical, ToySchema());
    REQUIRE(again.size() == 1);
    CHECK(again[0].canonical == r.canonical);
    CHECK(RuleKey(again[0], ToySchema()) == RuleKey(r, ToySchema()));
  }
  const auto st = Stratify(rules);
  REQUIRE(st);
  CHECK(st->stratum == std::vector<int>{0, 0, 1, 2});
}

TEST_CASE("chaining: cycles and misuse are FILE:LINE:COL errors that name the rules") {
  const auto& s = ToySchema();
  CHECK(FirstError("rule a: forbid go when forbidden(go)", s) ==
        "t.rules:1:1: error: cycle through forbidden/allowed: a (tests go) -> a; a rule may "
        "not depend, directly or through other rules, on an action it forbids");
  CHECK(FirstError("rule a: forbid go when forbidden(stop)\n"
                   "rule b: forbid stop when wet and allowed(turn)\n"
                   "rule c: forbid turn when forbidden(go)\n", s) ==
        "t.rules:1:1: error: cycle through forbidden/allowed: a (tests stop) -> b (tests turn) "
        "-> c (tests go) -> a; a rule may not depend, directly or through other rules, on an "
        "action it forbids");
  CHECK(FirstError("rule a: forbid go when forbidden(fly)", s) ==
        "t.rules:1:34: error: 'forbidden' takes an action name, got 'fly' (actions: go, stop, "
        "turn)");
  CHECK(FirstError("rule a: forbid go when forbiden(stop)", s) ==
        "t.rules:1:24: error: unknown function 'forbiden' (did you mean 'forbidden'?)");
  CHECK(FirstError("rule a: forbid go when forbidden(stop, turn)", s).find(
            "arity: 'forbidden' takes 1 action name, got 2 arguments") != std::string::npos);
  CHECK(FirstError("rule a: forbid go when allowed", s).find(
            "'allowed' needs an action name, e.g. 'allowed(go)'") != std::string::npos);
  CHECK(FirstError("rule a: forbid go when forbidden(stop) + 1 > 0", s).find("type mismatch") !=
        std::string::npos);
  CHECK(FirstError("def forbidden(x) = x\nrule a: forbid go when wet", s).find(
            "the built-in 'forbidden'") != std::string::npos);
  // A def may hold a chained test; it counts for the rule that uses it.
  const auto r = MustParse("def blocked = forbidden(stop)\nrule a: forbid go when blocked", s);
  CHECK(r[0].tests == 0b010u);
}

TEST_CASE("chaining: the exact stratified semantics on hand-picked observations") {
  const auto rules = MustParse(kChain, ToySchema());
  const auto& s = ToySchema();
  std::vector<int> fired;
  // Nothing near, dry, slow: nothing forbidden.
  CHECK(ExactForbidden(rules, s, Toy(0, 10, {{1, 50, 0, 0}}, false, 10), &fired) == 0u);
  // A car near backing up: go forbidden, so turn is; allowed(turn) is false: stop allowed.
  fired.clear();
  CHECK(ExactForbidden(rules, s, Toy(0, 10, {{1, 5, -1, 1}}, false, 10), &fired) == 0b101u);
  CHECK(fired == std::vector<int>{0, 2});
  // A fast car near, moving forward: go forbidden, turn allowed, so stop.fast fires.
  fired.clear();
  CHECK(ExactForbidden(rules, s, Toy(0, 10, {{1, 5, 1, 1}}, false, 10), &fired) == 0b011u);
  CHECK(fired == std::vector<int>{0, 3});
  // Nothing near: turn.chain cannot fire, so the fast car alone forbids stop (stratum 2 sees
  // the final decision on turn).
  fired.clear();
  CHECK(ExactForbidden(rules, s, Toy(0, 10, {{1, 50, -1, 1}}, false, 10), &fired) == 0b010u);
  CHECK(fired == std::vector<int>{3});
  // Wet too: stop is forbidden by two strata.
  fired.clear();
  CHECK(ExactForbidden(rules, s, Toy(0, 10, {{1, 50, -1, 1}}, true, 10), &fired) == 0b010u);
  CHECK(fired == std::vector<int>{1, 3});
  // A chained rule evaluated on its own is a programmer error, not a silent "false".
  CHECK_THROWS_AS(EvaluateExact(rules[2], s, Toy(0, 10, {}, false, 10)), std::logic_error);
}

TEST_CASE("chaining: flattened rules mean the same, one rule at a time") {
  const auto rules = MustParse(kChain, ToySchema());
  const auto flat = FlattenRules(rules);
  REQUIRE(flat.size() == rules.size());
  for (const Rule& r : flat) CHECK(r.tests == 0);
  CHECK(flat[2].var_count == 2);  // its own and near.go's, renumbered
  CHECK(flat[3].var_count == 3);  // its own and turn.chain's two
  std::mt19937_64 rng(3);
  for (int i = 0; i < Scaled(20000); ++i) {
    const std::vector<double> obs = RandomObservation(ToySchema(), rng);
    std::uint32_t by_flat = 0;
    for (const Rule& r : flat) {
      if (EvaluateExact(r, ToySchema(), obs)) {
        for (int a : r.actions) by_flat |= 1u << a;
      }
    }
    REQUIRE(by_flat == ExactForbidden(rules, ToySchema(), obs));
  }
  // FlattenAgainst: a candidate within a base.
  const Rule c = FlattenAgainst(rules[2], {rules[0], rules[1]});
  CHECK(c.tests == 0);
  CHECK(ExprToString(*c.when, ToySchema()) == ExprToString(*flat[2].when, ToySchema()));
  // With no rule for the tested action, forbidden(a) is false.
  const Rule alone = FlattenAgainst(rules[3], {});
  CHECK(ExprToString(*alone.when, ToySchema()) == "((not false) and (exists v0 in cars: v0.fast))");
}

TEST_CASE("chaining: the compiled shield never forbids less than the stratified semantics") {
  // Random observations with many exact ties (RandomObservation puts values on a grid), over
  // the toy chain and over generated rules with chained rules stacked on top.
  const auto& s = ToySchema();
  RuleGenOptions opt;
  opt.rules = 12;
  opt.seed = 9;
  std::string text = GenerateRuleText(s, opt);
  text += R"(
rule chain.turn: forbid turn when forbidden(go) and not wet
rule chain.stop2: forbid stop when allowed(turn) and exists c in cars: c.v > 3
)";
  // Free of cycles by construction: chain.turn tests go, chain.stop2 turn, and the generated
  // rules test nothing.
  auto parsed = ParseRules(text, "gen.rules", s);
  if (!parsed.ok()) FAIL(parsed.ErrorText());
  for (const auto& rules : {MustParse(kChain, s), parsed.rules}) {
    ShieldEvaluator eval(CompiledShield::Compile(s, rules));
    std::mt19937_64 rng(17);
    long exact_forbids = 0;
    for (int i = 0; i < Scaled(100000); ++i) {
      const std::vector<double> obs = RandomObservation(s, rng);
      const std::uint32_t exact = ExactForbidden(rules, s, obs);
      const std::uint32_t fast = eval.Forbidden(obs);
      if ((fast & exact) != exact) {
        FAIL("observation " << i << ": exact forbids " << exact << ", compiled " << fast);
      }
      exact_forbids += __builtin_popcount(exact);
    }
    CHECK(exact_forbids > Scaled(10000));
  }
}

TEST_CASE("chaining: a cycle handed to the compiler or the exact evaluator is refused") {
  auto a = MustParse("rule a: forbid go when forbidden(stop)", ToySchema());
  auto b = MustParse("rule b: forbid stop when forbidden(go)", ToySchema());
  std::vector<Rule> both{a[0], b[0]};
  std::string cycle;
  CHECK_FALSE(Stratify(both, &cycle, &ToySchema()));
  CHECK(cycle == "a (tests stop) -> b (tests go) -> a");
  CHECK_THROWS_AS(CompiledShield::Compile(ToySchema(), both), std::invalid_argument);
  CHECK_THROWS_AS(ExactForbidden(both, ToySchema(), Toy(0, 0, {}, false, 0)),
                  std::invalid_argument);
}

TEST_CASE("severity: the clause parses, defaults to 1, and prints back") {
  const auto r = MustParse("rule a: forbid go when wet class skid severity 3\n"
                           "rule b: forbid stop when wet\n", ToySchema());
  CHECK(r[0].severity == 3);
  CHECK(r[1].severity == kDefaultSeverity);
  CHECK(r[0].canonical.find("  class skid\n  severity 3\n") != std::string::npos);
  CHECK(MustParse(r[0].canonical, ToySchema())[0].severity == 3);
  CHECK(r[1].canonical.find("severity") == std::string::npos);
}
