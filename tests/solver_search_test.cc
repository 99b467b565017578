// The concrete-state search (solver/search.h) and how the verifier uses it: confirmed states
// inside the domain, the same verdicts as Z3 alone, new-deadlock semantics, and the expert
// library's questions answered definitely.
#include <catch2/catch.hpp>
#include <map>
#include <random>

#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "rulebase/invariants.h"
#include "solver/random_rules.h"
#include "solver/search.h"
#include "solver/verifier.h"
#include "tests/solver_fixtures.h"

namespace rbs::solver {
namespace {

using testing::One;
using testing::Parse;
using testing::ToySchema;

const rulebase::Schema& Highway() {
  static const rulebase::Schema schema = [] {
    std::string error;
    auto s = rulebase::LoadSchemaFile(RBS_SOURCE_DIR "/examples/schemas/highway.json", &error);
    if (!s) FAIL(error);
    return *s;
  }();
  return schema;
}

const std::vector<rulebase::Rule>& Library() {
  static const std::vector<rulebase::Rule> rules = [] {
    std::string error;
    auto text = rulebase::ReadTextFile(RBS_SOURCE_DIR "/examples/rules/highway.rules", &error);
    if (!text) FAIL(error);
    return Parse(*text, Highway());
  }();
  return rules;
}

const rulebase::Rule& Named(const std::string& name) {
  for (const auto& r : Library()) {
    if (r.name == name) return r;
  }
  FAIL("no library rule " << name);
  return Library().front();
}

TEST_CASE("the search finds a real state where each library rule fires, and one where not") {
  for (const rulebase::Rule& r : Library()) {
    INFO(r.name);
    for (bool holds : {true, false}) {
      const auto obs = SearchState(Highway(), {{{&r, holds}}});
      REQUIRE(obs);
      CHECK_FALSE(rulebase::CheckObservation(Highway(), *obs));  // ranges and invariants
      CHECK(rulebase::EvaluateExact(r, Highway(), *obs) == holds);
    }
  }
}

TEST_CASE("the search finds nothing for a contradiction, and is deterministic for a seed") {
  const rulebase::Rule& r = Named("rear_end.faster");
  SearchOptions o;
  o.restarts = 2;
  CHECK_FALSE(SearchState(Highway(), {{{&r, true}}, {{&r, false}}}, o));
  const auto a = SearchState(Highway(), {{{&Named("obstacle.idle"), true}}}, o);
  const auto b = SearchState(Highway(), {{{&Named("obstacle.idle"), true}}}, o);
  REQUIRE(a);
  CHECK(*a == *b);
}

TEST_CASE("the library's whole-base deadlock is a real state where the shield forbids all") {
  Verifier v(Highway());
  v.SetBase(Library());
  const DeadlockResult d = v.BaseDeadlock();
  REQUIRE(d.check.result == Result::kFail);
  CHECK(d.check.method == "search");
  REQUIRE(d.witness);
  CHECK(d.witness->exact);
  CHECK_FALSE(rulebase::CheckObservation(Highway(), d.witness->observation));
  rulebase::ShieldEvaluator shield(rulebase::CompiledShield::Compile(Highway(), Library()));
  CHECK(shield.Forbidden(d.witness->observation) == 0x1fu);
  CHECK(rulebase::ExactForbidden(Library(), Highway(), d.witness->observation) == 0x1fu);
}

TEST_CASE("a deadlock that existed before the rule is information, a new one fails") {
  // Every action is forbidden once `flag` is set; a rule that adds faster where it already is
  // creates no new deadlock state.
  Verifier v(ToySchema());
  v.SetBase(Parse(R"(
rule f.left: forbid left when flag
rule f.idle: forbid idle when flag
rule f.right: forbid right when flag
rule f.faster: forbid faster when flag
rule f.slower: forbid slower when flag
rule near.left: forbid left when exists v in vehicles: abs(v.x) < 10 and v.y < 0
rule near.right: forbid right when exists v in vehicles: abs(v.x) < 10 and v.y > 0
rule fast.idle: forbid idle when ego.vx > 30
rule slow.slower: forbid slower when ego.vx < 5
)"));
  const DeadlockResult old = v.Deadlock(One("rule old: forbid faster when flag and ego.vx > 10"));
  CHECK(old.check.result == Result::kPass);
  REQUIRE(old.existing);
  CHECK(old.existing->fired[3] != "");
  // faster was allowed when not flagged: a fast ego between two vehicles is a new deadlock
  // (idle: too fast, both lanes taken, slower... allowed). Add a slower rule to close it.
  v.AddRule(One("rule brake.slower: forbid slower when ego.vx > 30"));
  const DeadlockResult fresh =
      v.Deadlock(One("rule new: forbid faster when ego.vx > 30 and not flag"));
  REQUIRE(fresh.check.result == Result::kFail);
  REQUIRE(fresh.witness);
  CHECK(fresh.witness->exact);
  const auto& o = fresh.witness->observation;
  CHECK(o[static_cast<std::size_t>(ToySchema().FlatIndex("flag"))] == 0.0);
}

TEST_CASE("the search and Z3 alone agree on every decided check of a random corpus") {
  std::mt19937_64 rng(7);
  RandomRuleOptions ro;
  ro.forall_probability = 0.0;
  std::string text;
  for (int i = 0; i < 24; ++i) {
    text += RandomRuleText(ToySchema(), std::string("r").append(std::to_string(i)), rng, ro);
  }
  const auto rules = Parse(text);
  VerifierOptions z3_only;
  z3_only.search_first = false;
  Verifier with(ToySchema()), without(ToySchema(), z3_only);
  int compared = 0, searched = 0;
  for (std::size_t i = 0; i < rules.size(); ++i) {
    const auto& r = rules[i];
    INFO(r.canonical);
    const CheckResult a[] = {with.Vacuous(r), with.Tautology(r), with.Redundant(r),
                             with.Deadlock(r).check};
    const CheckResult b[] = {without.Vacuous(r), without.Tautology(r), without.Redundant(r),
                             without.Deadlock(r).check};
    for (int k = 0; k < 4; ++k) {
      if (a[k].method == "search") ++searched;
      if (a[k].result == Result::kUnknown || b[k].result == Result::kUnknown) continue;
      CHECK(a[k].result == b[k].result);
      ++compared;
    }
    with.AddRule(r);
    without.AddRule(r);
  }
  CHECK(compared >= 80);
  CHECK(searched >= 40);
}

}  // namespace
}  // namespace rbs::solver
