// The rule language: parsing, checking, errors with their exact text, canonical printing.
#include <catch2/catch.hpp>

#include "rulebase/printer.h"
#include "rulebase/rules.h"
#include "tests/rulebase_test_util.h"

using namespace rbs::rulebase;
using rbs::test::FirstError;
using rbs::test::HighwaySchema;
using rbs::test::MustParse;
using rbs::test::ToySchema;

namespace {

const char* kSpecExample = R"(
# comments run to the end of the line
const BRAKE = 5          # m/s^2, braking of FASTER/SLOWER
const CAR_LEN = 5        # m
const LANE_W = 4         # m

def same_lane(v) = abs(v.y) < LANE_W / 2
def ahead(v)     = v.x > 0
def same_dir(v)  = v.cos_h * ego.cos_h + v.sin_h * ego.sin_h > 0.9
def stop(u)      = u * u / (2 * BRAKE)       # braking distance from speed u

rule rear_end.faster "Accelerating behind a vehicle that could brake now":
  forbid faster
  when exists v in vehicles:
         same_lane(v) and ahead(v) and same_dir(v)
         and (ego.vx + 5) + stop(ego.vx + 5) > v.x - CAR_LEN - 1 + stop(ego.vx + v.vx)
  class rear_end
)";

std::string Reprint(const std::string& text) {
  std::vector<Diagnostic> d;
  SynFile f = ParseSyntax(text, "x.rules", &d);
  REQUIRE(d.empty());
  return PrintFileCanonical(f);
}

}  // namespace

TEST_CASE("the spec's example parses into a checked rule") {
  const auto rules = MustParse(kSpecExample, HighwaySchema());
  REQUIRE(rules.size() == 1);
  const Rule& r = rules[0];
  CHECK(r.name == "rear_end.faster");
  CHECK(r.doc == "Accelerating behind a vehicle that could brake now");
  CHECK(r.mistake_class == "rear_end");
  CHECK(r.actions == std::vector<int>{HighwaySchema().ActionIndex("faster")});
  CHECK(r.var_count == 1);
  REQUIRE(r.when->op == Op::kExists);
  CHECK(r.when->row == HighwaySchema().RowIndex("vehicles"));
  const Expr& body = *r.when->args[0];
  REQUIRE(body.op == Op::kAnd);
  CHECK(body.args.size() == 4);
  // abs(v.y) < LANE_W / 2: the constant folds to exactly 2.
  const Expr& lane = *body.args[0];
  CHECK(lane.op == Op::kLt);
  CHECK(lane.args[1]->op == Op::kConst);
  CHECK(lane.args[1]->value.num == "2");
  CHECK(lane.args[1]->value.den == "1");
  // The canonical text carries exactly the consts and defs the rule uses.
  CHECK(r.canonical.find("const BRAKE = 5\n") == 0);
  CHECK(r.canonical.find("def stop(u) = u * u / (2 * BRAKE)") != std::string::npos);
  CHECK(r.canonical.find("#") == std::string::npos);
}

TEST_CASE("decimal literals are exact rationals in lowest terms") {
  const auto rules = MustParse("rule a: forbid idle when ego.vx > 0.1 + 1e-3 - 2.50E+1",
                               HighwaySchema());
  const Expr& c = *rules[0].when->args[1];
  REQUIRE(c.op == Op::kConst);
  CHECK(c.value.num == "-24899");
  CHECK(c.value.den == "1000");
  CHECK(c.value.value == Approx(-24.899));
  const auto tiny = MustParse("rule a: forbid idle when ego.vx > 1e-30", HighwaySchema());
  CHECK(tiny[0].when->args[1]->value.den == "1" + std::string(30, '0'));
}

TEST_CASE("precedence: -x^2 is -(x^2), not binds looser than comparison") {
  const auto r = MustParse("rule a: forbid idle when not -ego.vx^2 < 3 or ego.x > 1 and ego.y > 2",
                           HighwaySchema());
  const Expr& w = *r[0].when;
  REQUIRE(w.op == Op::kOr);
  REQUIRE(w.args[0]->op == Op::kNot);
  const Expr& cmp = *w.args[0]->args[0];
  REQUIRE(cmp.op == Op::kLt);
  CHECK(cmp.args[0]->op == Op::kNeg);
  CHECK(cmp.args[0]->args[0]->op == Op::kPow);
  CHECK(cmp.args[0]->args[0]->exponent == 2);
  CHECK(w.args[1]->op == Op::kAnd);
}

TEST_CASE("a quantifier's body extends to the right") {
  const auto r = MustParse(
      "rule a: forbid go when exists c in cars: c.x > 0 and c.fast or wet", ToySchema());
  REQUIRE(r[0].when->op == Op::kExists);
  CHECK(r[0].when->args[0]->op == Op::kOr);
  const auto p = MustParse(
      "rule a: forbid go when (exists c in cars: c.x > 0) and wet", ToySchema());
  CHECK(p[0].when->op == Op::kAnd);
}

TEST_CASE("defs: number and slot parameters, nested calls, bool features") {
  const char* text = R"(
def near(c, d) = abs(c.x - me.x) < d
def close(c) = near(c, 10) and c.fast
rule r1 "doc": forbid stop, go when exists c in cars: close(c) and not wet
rule r2: forbid turn when forall c in cars: c.v >= min(limit, 3, me.speed) class k
)";
  const auto r = MustParse(text, ToySchema());
  REQUIRE(r.size() == 2);
  CHECK(r[0].actions == std::vector<int>{0, 1});  // schema order
  CHECK(r[0].canonical.find("forbid go, stop") != std::string::npos);
  CHECK(r[1].when->op == Op::kForall);
  CHECK(r[1].when->args[0]->args[1]->op == Op::kMin);
  CHECK(r[1].when->args[0]->args[1]->args.size() == 3);
  CHECK(r[1].canonical.find("def") == std::string::npos);
}

TEST_CASE("syntax errors name the problem with FILE:LINE:COL") {
  const auto& s = HighwaySchema();
  CHECK(FirstError("rule a forbid idle when true", s) ==
        "t.rules:1:8: error: expected ':' after the rule name and doc string, got keyword 'forbid'");
  CHECK(FirstError("rule a: forbid idle when ego.x < 1 < 2", s) ==
        "t.rules:1:36: error: comparisons do not chain: write 'a < b and b < c'");
  CHECK(FirstError("rule a: forbid idle when ego.x = 1", s) ==
        "t.rules:1:32: error: '=' is not a comparison: use '=='");
  CHECK(FirstError("const X = 3\nrule a: forbid idle\n  when (ego.x > 1", s) ==
        "t.rules:3:18: error: expected ')' to close '(', got end of file");
  CHECK(FirstError("rule a: forbid idle when ego.x > 1 $", s) ==
        "t.rules:1:36: error: unexpected character '$'");
  CHECK(FirstError("rule a \"doc: forbid idle when true", s) ==
        "t.rules:1:8: error: unterminated string (a doc string ends with '\"' on the same line)");
  CHECK(FirstError("rule a: forbid idle when ego.x > 1 ego.y", s) ==
        "t.rules:1:36: error: expected 'class', 'severity', 'rule', 'def', 'const' or the end "
        "of the file after the condition, got 'ego'");
  CHECK(FirstError("rule a: forbid idle when ego.x > 1 severity 12", s) ==
        "t.rules:1:45: error: expected a severity from 0 to 9 after 'severity', got number '12'");
  CHECK(FirstError("rule a: forbid idle when ego.x > 1 class c severity", s) ==
        "t.rules:1:52: error: expected a severity from 0 to 9 after 'severity', got end of "
        "file");
  CHECK(FirstError("rule a: forbid idle when ego.x^x > 1", s) ==
        "t.rules:1:32: error: expected a non-negative integer exponent after '^', got 'x'");
  CHECK(FirstError("forbid idle", s) ==
        "t.rules:1:1: error: expected 'const', 'def' or 'rule', got keyword 'forbid'");
  CHECK(FirstError("rule a: forbid idle when 3x > 1", s) ==
        "t.rules:1:26: error: malformed number '3x...': a number is digits with an optional "
        "fraction and exponent (5, 0.5, 1e-3)");
}

TEST_CASE("every syntax error in a file is reported, one per declaration") {
  RuleParseResult r = ParseRules("rule a forbid idle when true\nrule b: forbid when true\n"
                                 "rule c: forbid idle when true\n", "f.rules", HighwaySchema());
  REQUIRE(r.diagnostics.size() == 2);
  CHECK(r.diagnostics[1].ToString() ==
        "f.rules:2:16: error: expected an action name after 'forbid', got keyword 'when'");
  CHECK(r.rules.empty());
}

TEST_CASE("name and type errors name the problem") {
  const auto& s = HighwaySchema();
  CHECK(FirstError("rule a: forbid fastr when true", s) ==
        "t.rules:1:16: error: unknown action 'fastr' (did you mean 'faster'?) "
        "(actions: lane_left, idle, lane_right, faster, slower)");
  CHECK(FirstError("rule a: forbid idle when ego.cosh > 0", s) ==
        "t.rules:1:30: error: unknown feature 'ego.cosh' (did you mean 'cos_h'?)");
  CHECK(FirstError("rule a: forbid idle when ego.speed > 0", s) ==
        "t.rules:1:30: error: unknown feature 'ego.speed' (ego has: present, x, y, vx, vy, "
        "cos_h, sin_h)");
  CHECK(FirstError("rule a: forbid idle when lane_left_exist", s) ==
        "t.rules:1:26: error: unknown name 'lane_left_exist' (did you mean 'lane_left_exists'?)");
  CHECK(FirstError("rule a: forbid idle when exists v in vehicles: w.x > 0", s) ==
        "t.rules:1:48: error: unknown variable or record 'w' in 'w.x' (did you mean 'v'?)");
  CHECK(FirstError("rule a: forbid idle when exists v in vehicle: v.x > 0", s) ==
        "t.rules:1:38: error: unknown group 'vehicle' (did you mean 'vehicles'?) "
        "(groups: vehicles, obstacles)");
  CHECK(FirstError("rule a: forbid idle when exists v in obstacles: v.vx > 0", s) ==
        "t.rules:1:51: error: unknown feature 'v.vx' (did you mean 'x'?)");
  CHECK(FirstError("rule a: forbid idle when ego.x + 1", s) ==
        "t.rules:1:26: error: type mismatch: 'when' needs a condition, but 'ego.x + 1' is a "
        "number");
  CHECK(FirstError("rule a: forbid idle when lane_left_exists + 1 > 0", s) ==
        "t.rules:1:26: error: type mismatch: '+' needs a number, but 'lane_left_exists' is a "
        "condition");
  CHECK(FirstError("rule a: forbid idle when ego.x / ego.vx > 1", s) ==
        "t.rules:1:34: error: division by a feature: the divisor 'ego.vx' must be a constant "
        "expression; multiply out instead (write 'a < b * c' for 'a / c < b', minding the sign "
        "of c)");
  CHECK(FirstError("rule a: forbid idle when ego.x / (2 - 2) > 1", s) ==
        "t.rules:1:35: error: division by zero");
  CHECK(FirstError("rule a: forbid idle when abs(ego.x, 1) > 1", s) ==
        "t.rules:1:26: error: arity: 'abs' takes 1 argument, got 2");
  CHECK(FirstError("def f(u) = u + 1\nrule a: forbid idle when f(1, 2) > 1", s) ==
        "t.rules:2:26: error: arity: 'f' takes 1 argument, got 2");
  CHECK(FirstError("def f(u) = f(u) + 1\nrule a: forbid idle when f(1) > 1", s) ==
        "t.rules:1:12: error: recursion: def 'f' calls itself (f -> f); defs may not be "
        "recursive");
  CHECK(FirstError("def f(u) = g(u)\ndef g(u) = f(u)\nrule a: forbid idle when f(1) > 1", s) ==
        "t.rules:2:12: error: recursion: def 'f' calls itself (f -> g -> f); defs may not be "
        "recursive");
  CHECK(FirstError("def f(v) = v.x > 0\nrule a: forbid idle when f(ego.x)", s) ==
        "t.rules:2:28: error: type mismatch: argument 1 of 'f' must be a slot variable (bound by "
        "exists/forall), got 'ego.x'");
  CHECK(FirstError("rule a: forbid idle when true\nrule a: forbid idle when false", s) ==
        "t.rules:2:1: error: duplicate rule name 'a' (first defined at line 1)");
  CHECK(FirstError("const A = 1\nconst A = 2\nrule a: forbid idle when ego.x > A", s) ==
        "t.rules:2:1: error: duplicate name 'A': it is already a constant or def of that name");
  // Found by fuzz/rule_encode_fuzz: a constant named like a built-in, a feature or a row was
  // refused, then evaluated anyway: std::out_of_range escaped ParseRules (rbs rule check died).
  CHECK(FirstError("const max = 1\nrule a: forbid idle when ego.x > 1", s) ==
        "t.rules:1:1: error: duplicate name 'max': it is already the built-in 'max'");
  CHECK(FirstError("const lane_left_exists = 1\nrule a: forbid idle when ego.x > 1", s) ==
        "t.rules:1:1: error: duplicate name 'lane_left_exists': it is already the feature "
        "'lane_left_exists'");
  CHECK(FirstError("const vehicles = 2\nrule a: forbid idle when ego.x > 1", s) ==
        "t.rules:1:1: error: duplicate name 'vehicles': it is already the row 'vehicles'");
  CHECK(FirstError("const A = ego.x\nrule a: forbid idle when ego.x > A", s) ==
        "t.rules:1:11: error: a constant cannot use the feature 'ego.x'");
  CHECK(FirstError("rule a: forbid idle, idle when true", s) ==
        "t.rules:1:22: error: action 'idle' is listed twice");
  CHECK(FirstError("rule a: forbid idle when exists v in vehicles: v > 1", s) ==
        "t.rules:1:48: error: type mismatch: slot variable 'v' is not a number; use one of its "
        "features, e.g. 'v.sin_h'");
}

TEST_CASE("printing is canonical: print, parse, print is a fixed point") {
  const std::vector<std::string> inputs = {
      kSpecExample,
      "rule a: forbid idle when (ego.x > 1 or ego.y > 2) and not (ego.vx < 3 and ego.vy < 1)",
      "rule b: forbid idle when -(ego.x - (ego.y - 1))^2 * (2 / 3) >= -ego.vx^3",
      "rule c: forbid idle when (exists v in vehicles: v.x > 0) or "
      "forall o in obstacles: o.x < 0 and o.y > 1",
      "rule d \"say \\\"hi\\\"\": forbid idle when a or (b or c) class x\n"
      "const a = 1 def b = 2 > 1",
      "rule e: forbid idle when not exists v in vehicles: (not v.present) == (1 != 2)",
      "rule f: forbid idle when (ego.x > 1 and ego.y > 1) and ego.vx > 1",
  };
  for (const std::string& in : inputs) {
    const std::string once = Reprint(in);
    INFO(once);
    CHECK(Reprint(once) == once);
  }
  // And each checked rule's standalone text reparses to the same canonical text.
  const auto rules = MustParse(kSpecExample, HighwaySchema());
  const auto again = MustParse(rules[0].canonical, HighwaySchema());
  CHECK(again[0].canonical == rules[0].canonical);
  CHECK(RuleKey(again[0], HighwaySchema()) == RuleKey(rules[0], HighwaySchema()));
}

TEST_CASE("the canonical form keeps needed parentheses") {
  CHECK(Reprint("rule a: forbid idle when (exists v in vehicles: v.x > 0) and true") ==
        "rule a:\n  forbid idle\n  when (exists v in vehicles: v.x > 0) and true\n");
  CHECK(Reprint("rule a: forbid idle when ego.x - (ego.y - 1) > (ego.x - ego.y) - 1") ==
        "rule a:\n  forbid idle\n  when ego.x - (ego.y - 1) > ego.x - ego.y - 1\n");
  CHECK(Reprint("rule a: forbid idle when (-ego.x)^2 > -ego.x^2") ==
        "rule a:\n  forbid idle\n  when (-ego.x)^2 > -ego.x^2\n");
}

TEST_CASE("rule keys detect equal conditions written differently") {
  const auto a = MustParse("const K = 2\nrule a: forbid idle when ego.x > K * 3", HighwaySchema());
  const auto b = MustParse("def six = 6\nrule b: forbid idle when ego.x > six", HighwaySchema());
  const auto c = MustParse("rule c: forbid idle when ego.x >= 6", HighwaySchema());
  CHECK(RuleKey(a[0], HighwaySchema()) == RuleKey(b[0], HighwaySchema()));
  CHECK(RuleKey(a[0], HighwaySchema()) != RuleKey(c[0], HighwaySchema()));
  CHECK(RuleKey(a[0], HighwaySchema()) == "forbid idle when (ego.x > 6)");
}
