// Range-sound compilation (rulebase/ranges.h): rules whose double evaluation overflows or whose
// comparisons rounding decides are refused by the checker, naming the sub-expression and its
// bound; what is accepted, the compiled shield evaluates as exact evaluation does; and a NaN
// that reaches a comparison makes the rule fire.
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "rulebase/exact.h"
#include "rulebase/ranges.h"
#include "tests/rulebase_test_util.h"

namespace rbs::test {
namespace {

using rulebase::Expr;
using rulebase::ExprPtr;
using rulebase::Op;

const std::string kHead = "rule r: forbid faster when ";

std::string ErrorOf(const std::string& when) {
  return FirstError(kHead + when + "\n", HighwaySchema());
}

TEST_CASE("ranges: a value that overflows double is refused, naming it and its bound") {
  const std::string err = ErrorOf("(ego.vx * 1e200) * 1e200 > 1");
  INFO(err);
  CHECK(err.rfind("t.rules:1:", 0) == 0);
  CHECK(err.find(": error: rule 'r': '((ego.vx * 1e+200) * 1e+200)' overflows double: its "
                 "operands reach 4e+201 and 1e+200") != std::string::npos);
  CHECK(err.find("past the double range") != std::string::npos);
  // A power of a position times a large constant: x^8 reaches 2.6e34, times 1e280 is past
  // 1.8e308.
  CHECK(ErrorOf("ego.x ^ 8 * 1e280 - ego.y ^ 8 > 0").find("past the double range") !=
        std::string::npos);
  // A power of a bounded feature is a value, up to degree 16.
  CHECK(ErrorOf("ego.cos_h ^ 16 > 0.5").empty());
}

TEST_CASE("ranges: a constant past the double range is an error at the rule, not a failure") {
  const std::string err = ErrorOf("ego.vx > 1e390");
  INFO(err);
  CHECK(err.find("error: rule 'r': '1e+390' is past the double range") != std::string::npos);
  CHECK(ErrorOf("ego.vx > -1e390").find("past the double range") != std::string::npos);
  // Folded constants too: 1e200 * 1e200 is one constant of value 1e400.
  CHECK(ErrorOf("ego.vx > 1e200 * 1e200").find("past the double range") != std::string::npos);
  // A rule file with it is refused as a whole; nothing throws.
  rulebase::RuleParseResult r =
      rulebase::ParseRules(kHead + "ego.vx < 1e390 / 1e389\n", "t.rules", HighwaySchema());
  CHECK(r.ok());  // 10 exactly: the value is folded exactly, in range
}

TEST_CASE("ranges: comparisons that rounding decides are refused") {
  // (ego.vx + 1e20) - 1e20 is exactly ego.vx, but 0 in doubles for every vx in range.
  const std::string cancel = ErrorOf("(ego.vx + 1e20) - 1e20 > 10");
  INFO(cancel);
  CHECK(cancel.find("uncertain by up to") != std::string::npos);
  CHECK(cancel.find("not small against the values compared") != std::string::npos);
  // Underflow: ego.vx * 1e-320 is a subnormal with a few bits left.
  CHECK(ErrorOf("ego.vx * 1e-320 > 1e-321").find("uncertain by up to") != std::string::npos);
  // A constant that underflows to 0.
  CHECK(ErrorOf("ego.vx * 1e-400 > 0").find("uncertain by up to") != std::string::npos);
  // Milder cancellation is a value: the margin is 1e-9 against 10s.
  CHECK(ErrorOf("(ego.vx + 1e6) - 1e6 > 10").empty());
}

TEST_CASE("ranges: exact folding and degrees are bounded (powers of powers)") {
  // Folding (1e300 ^ 64) ^ 64 exactly would build a 1.2-million-digit number (it hung the
  // checker, found by compiled_exact_fuzz); it is refused before it is computed.
  const std::string fold = ErrorOf("ego.vx > (1e300 ^ 64) ^ 64");
  INFO(fold);
  CHECK(fold.find("would have more than 800 digits when computed exactly") !=
        std::string::npos);
  // A bounded feature to a high degree stays finite, but its exact value does not stay small.
  const std::string degree = ErrorOf("(ego.cos_h ^ 4) ^ 5 > 0.5");
  CHECK(degree.find("has degree more than 16 in the features") != std::string::npos);
  CHECK(ErrorOf("ego.cos_h ^ 8 * ego.sin_h ^ 8 > 0.01").empty());  // degree 16
}

TEST_CASE("ranges: the expert library and its chained rules pass the range analysis") {
  for (const char* file : {"examples/rules/highway.rules", "examples/rules/highway_chained.rules"}) {
    INFO(file);
    const std::vector<rulebase::Rule> rules = MustParse(ReadSource(file), HighwaySchema());
    for (const rulebase::Rule& r : rules) {
      INFO(r.name);
      CHECK_FALSE(rulebase::FindRangeProblem(HighwaySchema(), *r.when).has_value());
    }
  }
}

TEST_CASE("ranges: an accepted rule with large constants fires exactly where exact says") {
  const rulebase::Schema& schema = HighwaySchema();
  const std::vector<rulebase::Rule> rules =
      MustParse(kHead + "(ego.vx + 1e6) - 1e6 > 10 and ego.vx * 1e-200 * 1e200 < 30\n", schema);
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(schema, rules));
  std::vector<double> obs(static_cast<std::size_t>(schema.size()), 0.0);
  const int vx = schema.FlatIndex("ego.vx");
  obs[static_cast<std::size_t>(schema.FlatIndex("ego.present"))] = 1;
  obs[static_cast<std::size_t>(schema.FlatIndex("ego.cos_h"))] = 1;
  const double margin = eval.shield()->max_margin();
  CHECK(margin < 1e-8);
  int checked = 0;
  for (double v = 0; v <= 40; v += 0.125) {
    obs[static_cast<std::size_t>(vx)] = v;
    const std::uint32_t exact = rulebase::ExactForbidden(rules, schema, obs);
    const std::uint32_t compiled = eval.Forbidden(obs);
    INFO("vx = " << v);
    CHECK((exact & ~compiled) == 0);  // never forbids less
    // Away from the boundaries (10, 30) by more than the margin, it forbids no more either.
    if (std::fabs(v - 10) > 1e-6 && std::fabs(v - 30) > 1e-6) {
      CHECK(compiled == exact);
      ++checked;
    }
  }
  CHECK(checked > 300);
}

TEST_CASE("ranges: constants with the same double but different exact values keep their margins") {
  // 1e-320 is 0.0 in the compiled graph, as is the 0 of min(7, -0): hash-consing merged the two
  // constants by their double, the merged one kept 0's exact bound, the comparison got a zero
  // margin and the rule stopped firing at sin_h = 0, where exactly 0 != 1e-320 (found by
  // compiled_exact_fuzz; the input is in fuzz/corpus/compiled_exact_fuzz/).
  const rulebase::Schema& schema = HighwaySchema();
  const std::vector<rulebase::Rule> rules = MustParse(
      kHead + "((min(min(7, -0), ego.x)) ^ 0 < ego.sin_h or ego.sin_h != 1e-320)\n", schema);
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(schema, rules));
  std::vector<double> obs(static_cast<std::size_t>(schema.size()), 0.0);
  for (double s : {0.0, 1.0, -1.0, 0.5}) {
    obs[static_cast<std::size_t>(schema.FlatIndex("ego.sin_h"))] = s;
    INFO("sin_h = " << s);
    const std::uint32_t exact = rulebase::ExactForbidden(rules, schema, obs);
    CHECK(exact != 0);
    CHECK((exact & ~eval.Forbidden(obs)) == 0);
  }
}

ExprPtr Node(Op op, std::vector<ExprPtr> args) {
  auto e = std::make_shared<Expr>();
  e->op = op;
  e->type = op == Op::kGt ? rulebase::ExprType::kCondition : rulebase::ExprType::kNumber;
  e->args = std::move(args);
  return e;
}

ExprPtr Const(double v) {
  auto e = std::make_shared<Expr>();
  e->op = Op::kConst;
  e->value = rulebase::BigRational::FromDouble(v).ToRational();
  return e;
}

TEST_CASE("ranges: a NaN that reaches a comparison makes the rule fire (fail safe)") {
  // A rule the checker refuses, built by hand (as a store written by an older version could
  // hold): ego.vx * 1e300 * 1e300 - ego.vx * 1e300 * 1e300 > 0 is never true exactly, and
  // inf - inf = nan in doubles for every vx > 0.
  const rulebase::Schema& schema = HighwaySchema();
  auto vx = std::make_shared<Expr>();
  vx->op = Op::kFeature;
  vx->offset = schema.FlatIndex("ego.vx");
  const ExprPtr big = Node(Op::kMul, {Node(Op::kMul, {vx, Const(1e300)}), Const(1e300)});
  rulebase::Rule rule;
  rule.name = "nan";
  rule.actions = {schema.ActionIndex("faster")};
  rule.when = Node(Op::kGt, {Node(Op::kSub, {big, big}), Const(0)});
  REQUIRE(rulebase::FindRangeProblem(schema, *rule.when).has_value());
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(schema, {rule}));
  std::vector<double> obs(static_cast<std::size_t>(schema.size()), 0.0);
  obs[static_cast<std::size_t>(schema.FlatIndex("ego.present"))] = 1;
  obs[static_cast<std::size_t>(schema.FlatIndex("ego.cos_h"))] = 1;
  obs[static_cast<std::size_t>(vx->offset)] = 20;
  const std::uint32_t faster = 1u << schema.ActionIndex("faster");
  CHECK((eval.Forbidden(obs) & faster) != 0);
  // Negated, the comparison is under-approximated: nan is "not surely true", so not(...) holds
  // and the rule fires again.
  rulebase::Rule negated = rule;
  auto n = std::make_shared<Expr>();
  n->op = Op::kNot;
  n->type = rulebase::ExprType::kCondition;
  n->args = {rule.when};
  negated.when = n;
  rulebase::ShieldEvaluator eval_not(rulebase::CompiledShield::Compile(schema, {negated}));
  CHECK((eval_not.Forbidden(obs) & faster) != 0);
}

}  // namespace
}  // namespace rbs::test
