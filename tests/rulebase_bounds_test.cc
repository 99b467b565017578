// Size bounds of rule conditions (expr.h kMaxExprDepth, kMaxExprNodes): every recursive walk
// over a rule refuses what is too deep or too large with a one-line message, instead of
// overflowing the stack or running for exponential time (issue 13).
#include <catch2/catch.hpp>

#include <stdexcept>

#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "rulebase/printer.h"
#include "rulebase/rules.h"
#include "tests/rulebase_test_util.h"

using namespace rbs::rulebase;
using rbs::test::FirstError;
using rbs::test::HighwaySchema;
using rbs::test::MustParse;

namespace {

const std::string kHead = "rule deep: forbid faster when ";
const std::string kTooDeep =
    ": error: the expression nests more than 256 levels deep (parentheses, operators, 'not', "
    "quantifiers); simplify it or split the rule";
const std::string kTooDeepInlined =
    ": error: the condition nests more than 256 levels deep once defs and constants are "
    "inlined; simplify it or split the rule";

std::string Repeat(const std::string& s, int n) {
  std::string out;
  for (int i = 0; i < n; ++i) out += s;
  return out;
}

// `not` applied n times to `ego.vx > 1`, built by hand (as an embedding program could).
ExprPtr NotChain(int n) {
  auto cmp = std::make_shared<Expr>();
  cmp->op = Op::kGt;
  cmp->type = ExprType::kCondition;
  auto vx = std::make_shared<Expr>();
  vx->op = Op::kFeature;
  vx->offset = HighwaySchema().FlatIndex("ego.vx");
  auto one = std::make_shared<Expr>();
  one->value = {"1", "1", 1.0};
  cmp->args = {vx, one};
  ExprPtr e = cmp;
  for (int i = 0; i < n; ++i) {
    auto x = std::make_shared<Expr>();
    x->op = Op::kNot;
    x->type = ExprType::kCondition;
    x->args = {e};
    e = x;
  }
  return e;
}

Rule HandRule(ExprPtr when) {
  Rule r;
  r.name = "hand";
  r.actions = {HighwaySchema().ActionIndex("faster")};
  r.when = std::move(when);
  return r;
}

}  // namespace

TEST_CASE("bounds: the parser refuses deep nesting at the token that opens level 257") {
  // 256 levels parse; the checked tree is one deeper than the nesting, so keep a margin.
  CHECK(FirstError(kHead + std::string(250, '(') + "ego.vx > 1" + std::string(250, ')'),
                   HighwaySchema()) == "");
  CHECK(FirstError(kHead + std::string(40000, '(') + "ego.vx > 1" + std::string(40000, ')'),
                   HighwaySchema()) ==
        "t.rules:1:" + std::to_string(kHead.size() + 257) + kTooDeep);
  CHECK(FirstError(kHead + Repeat("not ", 100000) + "ego.vx > 1", HighwaySchema()) ==
        "t.rules:1:" + std::to_string(kHead.size() + 4 * 256 + 1) + kTooDeep);
  CHECK(FirstError(kHead + Repeat("-", 5000) + "ego.vx > 1", HighwaySchema()) ==
        "t.rules:1:" + std::to_string(kHead.size() + 257) + kTooDeep);
  CHECK(FirstError(kHead + Repeat("abs(", 5000) + "ego.vx" + std::string(5000, ')') + " > 1",
                   HighwaySchema()) ==
        "t.rules:1:" + std::to_string(kHead.size() + 4 * 256 + 4) + kTooDeep);
  CHECK(FirstError(kHead + Repeat("exists v in vehicles: ", 300) + "ego.vx > 1",
                   HighwaySchema()) ==
        "t.rules:1:" + std::to_string(kHead.size() + 22 * 256 + 1) + kTooDeep);
  // One diagnostic for the rule, and the next declaration is still parsed.
  const RuleParseResult r = ParseRules(
      kHead + Repeat("not ", 100000) + "ego.vx > 1\nrule b: forbid idle when ego.vx >",
      "t.rules", HighwaySchema());
  REQUIRE(r.diagnostics.size() == 2);
  CHECK(r.diagnostics[1].ToString() ==
        "t.rules:2:34: error: expected a number, a name or '(', got end of file");
}

TEST_CASE("bounds: a number literal longer than 400 characters is refused") {
  // 200,000 digits took 12 s to turn into an exact rational (quadratic in the length).
  CHECK(FirstError(kHead + "ego.vx > 0." + std::string(200000, '0') + "1", HighwaySchema()) ==
        "t.rules:1:" + std::to_string(kHead.size() + 10) +
            ": error: number '0.00000000...' has 200003 characters, more than 400");
  const std::string longest = "0." + std::string(397, '0') + "1";  // 400 characters
  const std::vector<Rule> r = MustParse(kHead + "ego.vx > " + longest, HighwaySchema());
  CHECK(r[0].when->args[1]->value.den == "1" + std::string(398, '0'));
}

TEST_CASE("bounds: a long left-leaning chain is refused where it gets too deep") {
  // `ego.vx + 1 + 1 ...`: the parser loops, but the tree gets one level deeper per '+'.
  const std::string ok = kHead + "ego.vx" + Repeat(" + 1", 250) + " > 0";
  CHECK(FirstError(ok, HighwaySchema()) == "");
  const std::string deep = kHead + "ego.vx" + Repeat(" + 1", 100000) + " > 0";
  // The 256th '+' makes a subtree of depth 257.
  CHECK(FirstError(deep, HighwaySchema()) ==
        "t.rules:1:" + std::to_string(kHead.size() + 6 + 4 * 255 + 2) + kTooDeep);
  CHECK(FirstError(kHead + "ego.vx" + Repeat(" * 1", 100000) + " > 0", HighwaySchema())
            .find(kTooDeep) != std::string::npos);
}

TEST_CASE("bounds: the checker measures the condition after defs are inlined") {
  // A chain of 300 defs, each one level deeper: every syntax tree is shallow.
  std::string chain = "def f0(u) = u + 1\n";
  for (int k = 1; k < 300; ++k) {
    chain += "def f" + std::to_string(k) + "(u) = f" + std::to_string(k - 1) + "(u) + 1\n";
  }
  // f_k's body has depth k + 2 once inlined (u is a feature, depth 1): f255's is 257. The
  // error is at the rule's call, where the expansion starts.
  CHECK(FirstError(chain + kHead + "f299(ego.vx) > 0\n", HighwaySchema()) ==
        "t.rules:301:" + std::to_string(kHead.size() + 1) + kTooDeepInlined);
  CHECK(FirstError(chain + kHead + "f200(ego.vx) > 0\n", HighwaySchema()) == "");
  // Constants fold to one node. They are checked in file order, so a long chain of constants
  // each using the one before is fine; written the other way round it recurses and is refused.
  std::string forward, backward;
  for (int k = 0; k < 5000; ++k) {
    forward += "const C" + std::to_string(k) + " = " +
               (k == 0 ? std::string("1") : "C" + std::to_string(k - 1) + " + 1") + "\n";
    backward += "const C" + std::to_string(k) + " = " +
                (k == 4999 ? std::string("1") : "C" + std::to_string(k + 1) + " + 1") + "\n";
  }
  const std::vector<Rule> folded = MustParse(forward + kHead + "ego.vx > C4999\n",
                                             HighwaySchema());
  CHECK(folded[0].when->args[1]->value.num == "5000");
  const RuleParseResult refused =
      ParseRules(backward + kHead + "ego.vx > C0\n", "t.rules", HighwaySchema());
  REQUIRE_FALSE(refused.ok());
  // Each failure is reported once, where the recursion gets too deep, not per use.
  CHECK(refused.diagnostics.size() < 20);
  for (const Diagnostic& d : refused.diagnostics) {
    CHECK(d.ToString().find(kTooDeepInlined) != std::string::npos);
  }
  const std::vector<Rule> short_chain =
      MustParse("const A = 1\nconst B = A + 1\nconst C = B * 2\n" + kHead + "ego.vx > C\n",
                HighwaySchema());
  CHECK(MeasureExpr(*short_chain[0].when).depth == 2);
}

TEST_CASE("bounds: defs that square their argument 40 times are refused, not expanded") {
  // s_k(u) = s1(s_(k-1)(u)) doubles the inlined tree per level with shared arguments: 2^41
  // nodes behind a few hundred checker steps. Without the bound every later walk would be
  // exponential.
  std::string defs = "def s1(u) = u * u\n";
  for (int k = 2; k <= 40; ++k) {
    defs += "def s" + std::to_string(k) + "(u) = s1(s" + std::to_string(k - 1) + "(u))\n";
  }
  const std::string err = FirstError(defs + kHead + "s40(ego.vx) > 0\n", HighwaySchema());
  CHECK(err == "t.rules:41:" + std::to_string(kHead.size() + 1) +
                 ": error: the condition has more than 100000 nodes once defs are inlined (a "
                 "def used twice counts twice); simplify it");
  // a15 has 2^16 - 1 nodes: within the bound (sums, not products: s15 would be of degree
  // 32768, refused by the range analysis, see rulebase_ranges_test.cc).
  std::string sums = "def a1(u) = u + u\n";
  for (int k = 2; k <= 15; ++k) {
    sums += "def a" + std::to_string(k) + "(u) = a1(a" + std::to_string(k - 1) + "(u))\n";
  }
  const std::vector<Rule> ok = MustParse(sums + kHead + "a15(ego.vx) > 0\n", HighwaySchema());
  CHECK(MeasureExpr(*ok[0].when).nodes == 65535 + 2);
  // Parameter kinds are cached: defs that pass a number parameter twice per level stay fast.
  std::string twice = "def t1(u) = u\n";
  for (int k = 2; k <= 60; ++k) {
    twice += "def t" + std::to_string(k) + "(u) = t" + std::to_string(k - 1) + "(u) - t" +
             std::to_string(k - 1) + "(u)\n";
  }
  CHECK(FirstError(twice + kHead + "t60(ego.vx) > 0\n", HighwaySchema())
            .find("more than 100000 nodes") != std::string::npos);
}

TEST_CASE("bounds: MeasureExpr counts depth and uses, saturating above the limits") {
  const std::vector<Rule> r = MustParse(kHead + "abs(ego.vx) > 1 and not ego.vy < 2\n",
                                        HighwaySchema());
  const ExprSize s = MeasureExpr(*r[0].when);
  CHECK(s.depth == 4);   // and > not > < > ego.vy
  CHECK(s.nodes == 9);   // and, >, abs, ego.vx, 1, not, <, ego.vy, 2
  CHECK(s.within_limits());
  const ExprSize deep = MeasureExpr(*NotChain(100000));
  CHECK(deep.depth == kMaxExprDepth + 1);
  CHECK_FALSE(deep.within_limits());
  // A DAG: x_k = x_(k-1) and x_(k-1), 60 levels, 2^60 uses.
  ExprPtr x = NotChain(0);
  for (int k = 0; k < 60; ++k) {
    auto a = std::make_shared<Expr>();
    a->op = Op::kAnd;
    a->type = ExprType::kCondition;
    a->args = {x, x};
    x = a;
  }
  const ExprSize wide = MeasureExpr(*x);
  CHECK(wide.depth == 62);
  CHECK(wide.nodes == kMaxExprNodes + 1);
}

TEST_CASE("bounds: printers, compiler and exact evaluator refuse hand-built deep trees") {
  // Printer of syntax trees.
  SynPtr e = std::make_shared<SynExpr>();
  e->kind = SynKind::kName;
  e->text = "x";
  for (int i = 0; i < 100000; ++i) {
    auto n = std::make_shared<SynExpr>();
    n->kind = SynKind::kNot;
    n->loc = {100000 - i, 3};  // the outermost is line 1, its child line 2, ...
    n->args = {e};
    e = n;
  }
  CHECK_THROWS_WITH(PrintSynExpr(*e), "PrintSynExpr: the expression at line 257, column 3 "
                                      "nests more than 256 levels deep");
  // Printer of checked expressions (duplicate keys).
  const ExprPtr deep = NotChain(100000);
  CHECK_THROWS_WITH(ExprToString(*deep, HighwaySchema()),
                    "ExprToString: the condition nests more than 256 levels deep");
  CHECK(ExprToString(*NotChain(2), HighwaySchema()) == "(not (not (ego.vx > 1)))");
  // The compiled shield's compiler.
  CHECK_THROWS_WITH(CompiledShield::Compile(HighwaySchema(), {HandRule(deep)}),
                    "CompiledShield::Compile: rule 'hand' has a condition nested more than 256 "
                    "levels deep (the limits of expr.h)");
  ExprPtr wide = NotChain(0);
  for (int k = 0; k < 40; ++k) {
    auto a = std::make_shared<Expr>();
    a->op = Op::kOr;
    a->type = ExprType::kCondition;
    a->args = {wide, wide};
    wide = a;
  }
  CHECK_THROWS_WITH(CompiledShield::Compile(HighwaySchema(), {HandRule(wide)}),
                    "CompiledShield::Compile: rule 'hand' has a condition of more than 100000 "
                    "nodes (the limits of expr.h)");
  // The exact evaluator.
  std::vector<double> obs(static_cast<std::size_t>(HighwaySchema().size()), 0.0);
  CHECK_THROWS_WITH(EvaluateExact(HandRule(deep), HighwaySchema(), obs),
                    "EvaluateExact: the condition nests more than 256 levels deep (the limit of "
                    "expr.h)");
  // Just inside the bound everything works and agrees.
  const Rule fine = HandRule(NotChain(kMaxExprDepth - 2));  // depth 256
  REQUIRE(MeasureExpr(*fine.when).depth == kMaxExprDepth);
  ShieldEvaluator eval(CompiledShield::Compile(HighwaySchema(), {fine}));
  obs[static_cast<std::size_t>(HighwaySchema().FlatIndex("ego.vx"))] = 5.0;
  const bool exact = EvaluateExact(fine, HighwaySchema(), obs);  // 254 nots: even, so vx > 1
  CHECK(exact);
  CHECK(eval.Forbidden(obs) == (exact ? 1u << fine.actions[0] : 0u));
}

TEST_CASE("bounds: the expert library is far inside the limits") {
  int depth = 0;
  std::int64_t nodes = 0;
  for (const Rule& r :
       MustParse(rbs::test::ReadSource("examples/rules/highway.rules"), HighwaySchema())) {
    const ExprSize s = MeasureExpr(*r.when);
    depth = std::max(depth, s.depth);
    nodes = std::max(nodes, s.nodes);
  }
  INFO("expert library: largest depth " << depth << ", largest node count " << nodes);
  CHECK(depth * 4 <= kMaxExprDepth);
  CHECK(nodes * 10 <= kMaxExprNodes);
}
