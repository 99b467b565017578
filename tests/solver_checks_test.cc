// The verifier cases of rule-verification.md 6.4 on the toy schema.
#include <catch2/catch.hpp>

#include <memory>

#include "solver/supervised.h"
#include "solver/verifier.h"
#include "tests/solver_fixtures.h"

namespace rbs::solver {
namespace {

using testing::One;
using testing::Parse;
using testing::ToySchema;

const char* kNoise = R"(
rule noise.left: forbid left when exists v in vehicles: v.y < 0 and v.y > -4 and abs(v.x) < 8
rule noise.right: forbid right when exists v in vehicles: v.y > 0 and v.y < 4 and abs(v.x) < 8
rule noise.faster: forbid faster when ego.vx > 35
)";

TEST_CASE("a vacuous condition fails the vacuous check") {
  Verifier v(ToySchema());
  const auto rule = One("rule vac: forbid faster when ego.vx > 5 and ego.vx < 3");
  CHECK(v.Vacuous(rule).result == Result::kFail);
  CHECK(v.Tautology(rule).result == Result::kPass);
  // A slot quantifier over the domain: no vehicle can be 150 m ahead (range is [-100, 100]).
  CHECK(v.Vacuous(One("rule far: forbid idle when exists v in vehicles: v.x > 150")).result ==
        Result::kFail);
  CHECK(v.Vacuous(One("rule ok: forbid idle when exists v in vehicles: v.x > 50")).result ==
        Result::kPass);
}

TEST_CASE("a tautology over the domain fails the tautology check") {
  Verifier v(ToySchema());
  const CheckResult t = v.Tautology(One("rule taut: forbid faster when ego.vx >= 0"));
  CHECK(t.result == Result::kFail);
  CHECK(t.reason.find("every state") != std::string::npos);
  CHECK(v.Tautology(One("rule notaut: forbid faster when ego.vx >= 1")).result == Result::kPass);
  // forall over present slots holds when no vehicle is present... but not in every state.
  CHECK(
      v.Tautology(One("rule fa: forbid idle when forall v in vehicles: v.x > -100 or v.x <= -100"))
          .result == Result::kFail);
}

TEST_CASE("a tightened copy is redundant and the core names the origin") {
  Verifier v(ToySchema());
  auto base = Parse(std::string(kNoise) + R"(
rule origin: forbid faster when
  exists v in vehicles: v.x > 0 and v.x < 30 and abs(v.y) < 2 and ego.vx > 10
)");
  v.SetBase(base);
  const CheckResult r = v.Redundant(One(
      "rule tight: forbid faster when exists v in vehicles: v.x > 5 and v.x < 20 and abs(v.y) < 1 "
      "and ego.vx > 15"));
  CHECK(r.result == Result::kFail);
  CHECK(r.rules == std::vector<std::string>{"origin"});
  const CheckResult loose = v.Redundant(One(
      "rule loose: forbid faster when exists v in vehicles: v.x > 5 and v.x < 40 and abs(v.y) < 1 "
      "and ego.vx > 15"));
  CHECK(loose.result == Result::kPass);
  CHECK(loose.rules.empty());
}

TEST_CASE("a rule implied only by the union of two rules names both") {
  Verifier v(ToySchema());
  v.SetBase(Parse(std::string(kNoise) + R"(
rule near: forbid slower when exists v in vehicles: v.x < 0 and v.x > -20 and abs(v.y) < 2
rule mid:  forbid slower when exists v in vehicles: v.x <= -20 and v.x > -40 and abs(v.y) < 2
)"));
  const CheckResult r = v.Redundant(
      One("rule behind: forbid slower when exists v in vehicles: v.x < -5 and v.x > -30 and "
          "abs(v.y) < 1"));
  CHECK(r.result == Result::kFail);
  CHECK(r.rules == std::vector<std::string>{"mid", "near"});
  // A rule for two actions is redundant only if it is for both.
  CHECK(v.Redundant(One("rule two: forbid slower, idle when exists v in vehicles: v.x < -5 and "
                        "v.x > -30 and abs(v.y) < 1"))
            .result == Result::kPass);
}

TEST_CASE("a rule that makes an older one redundant lists it") {
  Verifier v(ToySchema());
  v.SetBase(Parse(std::string(kNoise) + R"(
rule narrow: forbid idle when exists v in vehicles: v.x > 5 and v.x < 10 and abs(v.y) < 1
rule other:  forbid idle when ego.x > 90
)"));
  const CheckResult s = v.Subsumes(One(
      "rule wide: forbid idle when exists v in vehicles: v.x > 0 and v.x < 20 and abs(v.y) < 2"));
  CHECK(s.rules == std::vector<std::string>{"narrow"});
  CHECK(v.Subsumes(One("rule unrelated: forbid idle when ego.x < -90")).rules.empty());
}

TEST_CASE("a base with a known deadlock gives a witness on which every action is forbidden") {
  Verifier v(ToySchema());
  const auto rules = Parse(R"(
rule d.left:   forbid left   when exists v in vehicles: v.y < 0 and v.y > -4 and abs(v.x) < 8
rule d.right:  forbid right  when exists v in vehicles: v.y > 0 and v.y < 4 and abs(v.x) < 8
rule d.idle:   forbid idle   when exists v in vehicles: v.x > 0 and v.x < 10 and abs(v.y) < 2
rule d.faster: forbid faster when exists v in vehicles: v.x > 0 and v.x < 30 and abs(v.y) < 2
rule d.slower: forbid slower when exists v in vehicles: v.x < 0 and v.x > -10 and abs(v.y) < 2
rule d.safe:   forbid slower when ego.vx > 39 and forall v in vehicles: abs(v.x) > 50
)");
  std::vector<rulebase::Rule> four(rules.begin(), rules.begin() + 4);
  four.push_back(rules[5]);
  v.SetBase(four);
  // d.safe needs every vehicle far away, d.idle one close by: no deadlock yet.
  CHECK(v.BaseDeadlock().check.result == Result::kPass);
  const DeadlockResult d = v.Deadlock(rules[4]);
  REQUIRE(d.check.result == Result::kFail);
  REQUIRE(d.witness.has_value());
  const DeadlockWitness& w = *d.witness;
  CHECK(w.exact);
  REQUIRE(w.fired.size() == 5);
  for (int a = 0; a < 5; ++a) {
    INFO("action " << a << " fired " << w.fired[a]);
    CHECK(!w.fired[a].empty());
    bool forbidden = false;
    for (const auto& r : rules) {
      if (r.name == w.fired[a]) {
        forbidden = v.Fires(r, w.observation) &&
                    std::find(r.actions.begin(), r.actions.end(), a) != r.actions.end();
      }
    }
    CHECK(forbidden);
  }
  // Incrementally: after adding, the whole base deadlocks too.
  v.AddRule(rules[4]);
  CHECK(v.BaseDeadlock().check.result == Result::kFail);
  // And retiring the rule rebuilds the solvers: no deadlock again.
  v.RetireRule("d.slower");
  CHECK(v.BaseDeadlock().check.result == Result::kPass);
}

TEST_CASE("no deadlock when the new rule cannot fire with the others") {
  Verifier v(ToySchema());
  v.SetBase(Parse(R"(
rule a: forbid left, right when ego.vx < 20
rule b: forbid idle, faster when ego.vx < 25
)"));
  const DeadlockResult d = v.Deadlock(One("rule c: forbid slower when ego.vx > 30"));
  CHECK(d.check.result == Result::kPass);
  CHECK(!d.witness);
  const DeadlockResult e = v.Deadlock(One("rule c2: forbid slower when ego.vx > 10"));
  CHECK(e.check.result == Result::kFail);
  REQUIRE(e.witness);
  CHECK(e.witness->observation[1] > 10);  // ego.vx
  CHECK(e.witness->observation[1] < 20);
}

TEST_CASE("a deadlock resolved at one state is judged over every new deadlock state") {
  // Leaving the road (left/right when `flag`) has severity 5: where it fires, the declared
  // semantics choose the other actions. Where only severity-1 rules fire, nothing is declared.
  const auto base = Parse(R"(
rule a: forbid idle, faster when ego.vx > 20
rule b: forbid left, right when flag severity 5
rule c: forbid left, right when ego.x > 50
)");
  const auto rule = One("rule n: forbid slower when ego.vx > 30");
  const int x = ToySchema().FlatIndex("ego.x"), flag = ToySchema().FlatIndex("flag");
  for (int supervised = 0; supervised < 2; ++supervised) {
    INFO("supervised " << supervised);
    std::unique_ptr<Checker> v;
    if (supervised) {
      v = std::make_unique<SupervisedVerifier>(ToySchema());
    } else {
      v = std::make_unique<Verifier>(ToySchema());
    }
    v->SetBase(base);
    // New deadlock states: vx > 30 with flag (resolved) or with x > 50 (unresolved without flag).
    const DeadlockResult d = v->Deadlock(rule);
    REQUIRE(d.check.result == Result::kFail);
    CHECK(d.resolution == Result::kFail);
    REQUIRE(d.witness);
    CHECK(d.witness->observation[static_cast<std::size_t>(flag)] == 0);  // the unresolved kind
    CHECK(d.witness->observation[static_cast<std::size_t>(x)] > 50);
    // Without c, every new deadlock state has flag: the severities resolve all of them.
    v->SetBase({base[0], base[1]});
    const DeadlockResult e = v->Deadlock(rule);
    REQUIRE(e.check.result == Result::kFail);
    CHECK(e.resolution == Result::kPass);
    REQUIRE(e.witness);
    CHECK(e.witness->observation[static_cast<std::size_t>(flag)] == 1);
    // A new rule of severity 5 where idle/faster have only severity-1 rules: never a tie, never
    // all at 5, so resolved without a query.
    const DeadlockResult f = v->Deadlock(One("rule m: forbid slower when ego.vx > 30 severity 5"));
    REQUIRE(f.check.result == Result::kFail);
    CHECK(f.resolution == Result::kPass);
    // No deadlock: nothing to judge.
    CHECK(v->Deadlock(One("rule k: forbid slower when ego.vx < 5")).resolution == Result::kSkipped);
  }
}

TEST_CASE("a tiny rlimit gives unknown, which is never a pass") {
  VerifierOptions o;
  o.rlimit = 1;
  o.fallback_rlimit = 1;
  o.search_first = false;  // Z3 alone, so that its limits decide
  Verifier v(ToySchema(), o);
  v.SetBase(Parse(R"(
rule q1: forbid faster when exists v in vehicles: v.x * v.x + v.vx * ego.vx < 50 and v.x > 0
rule q2: forbid faster when exists v in vehicles: v.x * v.vx - ego.vx * ego.vx > 10
)"));
  const auto rule =
      One("rule q3: forbid faster when exists v in vehicles: v.x * v.x + v.vx * ego.vx < 20 and "
          "v.x > 1 and v.x * v.vx > 3");
  const CheckResult r = v.Redundant(rule);
  CHECK(r.result == Result::kUnknown);
  CHECK(!r.reason.empty());
  CHECK(r.fallback_used);
  // Smaller questions may still be decided under the limit, but never wrongly.
  const CheckResult vac = v.Vacuous(rule);
  CHECK((vac.result == Result::kUnknown || vac.result == Result::kPass));
  const CheckResult sub = v.Subsumes(rule);
  CHECK((sub.result == Result::kUnknown || sub.result == Result::kPass));
  // No other action is ever forbidden: no deadlock, decided without the solver.
  CHECK(v.Deadlock(rule).check.result == Result::kPass);
  CHECK(v.limits().rlimit == 1);
}

TEST_CASE("the incident check evaluates the rule exactly on the observation") {
  Verifier v(ToySchema());
  const auto rule = One("rule i: forbid faster when ego.vx > 0.1");
  std::vector<double> obs(ToySchema().size(), 0.0);
  obs[1] = 0.1;  // the double 0.1 is a little above the decimal 0.1
  CHECK(v.Incident(rule, obs, 3).result == Result::kPass);
  obs[1] = 0.09999999999999999;
  CHECK(v.Incident(rule, obs, 3).result == Result::kFail);
  obs[1] = 5;
  CHECK(v.Incident(rule, obs, 4).result == Result::kFail);  // slower is not forbidden
}

}  // namespace
}  // namespace rbs::solver

namespace rbs::solver {
namespace {

TEST_CASE("redundancy among active rules names the implying rules") {
  Verifier v(testing::ToySchema());
  v.SetBase(testing::Parse(R"(
rule origin: forbid faster when exists v in vehicles: v.x > 0 and v.x < 30 and abs(v.y) < 2
rule tight: forbid faster when exists v in vehicles: v.x > 5 and v.x < 20 and abs(v.y) < 1
rule alone: forbid idle when ego.vx > 30
)"));
  const CheckResult t = v.RedundantInBase("tight");
  CHECK(t.result == Result::kFail);
  CHECK(t.rules == std::vector<std::string>{"origin"});
  CHECK(v.RedundantInBase("origin").result == Result::kPass);
  CHECK(v.RedundantInBase("alone").result == Result::kPass);
  CHECK(v.RedundantInBase("missing").result == Result::kSkipped);
}

}  // namespace
}  // namespace rbs::solver
