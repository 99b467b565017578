// Differential test of the slot-symmetry reduction: the reduced and the full encoding give the
// same verdicts on a random corpus (rule-verification.md 6.4).
#include <catch2/catch.hpp>
#include <random>

#include "solver/random_rules.h"
#include "solver/verifier.h"
#include "tests/solver_fixtures.h"

namespace rbs::solver {
namespace {

using testing::Parse;
using testing::ToySchema;

std::vector<rulebase::Rule> Corpus(std::uint64_t seed, int n) {
  std::mt19937_64 rng(seed);
  RandomRuleOptions o;
  o.two_vehicle_probability = 0.25;
  o.forall_probability = 0.15;
  std::string text;
  for (int i = 0; i < n; ++i)
    text += RandomRuleText(ToySchema(), std::string("r").append(std::to_string(i)), rng, o);
  // Quantifier shapes the random templates do not produce: exists under forall (every slot is
  // encoded) and a negated exists.
  text += R"(
rule shape.fe: forbid idle when forall v in vehicles: exists w in vehicles: w.x - v.x > 5
rule shape.ne: forbid faster when not (exists v in vehicles: v.x > 0 and v.x < 20) and ego.vx > 20
rule shape.fa: forbid slower when forall v in vehicles: v.x > 0
)";
  return Parse(text);
}

bool Decided(Result r) { return r == Result::kPass || r == Result::kFail; }

TEST_CASE("symmetry-reduced and full encodings agree on a random corpus") {
  VerifierOptions reduced_options;
  VerifierOptions full_options;
  full_options.symmetry_reduction = false;
  int compared = 0, failures = 0;
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const auto rules = Corpus(seed, 24);
    const size_t split = rules.size() / 2;
    std::vector<rulebase::Rule> base(rules.begin(), rules.begin() + split);
    Verifier reduced(ToySchema(), reduced_options);
    Verifier full(ToySchema(), full_options);
    reduced.SetBase(base);
    full.SetBase(base);
    auto agree = [&](Result a, Result b, const std::string& what) {
      INFO("seed " << seed << ": " << what);
      if (!Decided(a) || !Decided(b)) return;
      CHECK(a == b);
      ++compared;
      failures += a == Result::kFail ? 1 : 0;
    };
    for (const auto& r : rules) {
      agree(reduced.Vacuous(r).result, full.Vacuous(r).result, "vacuous " + r.canonical);
      agree(reduced.Tautology(r).result, full.Tautology(r).result, "tautology " + r.canonical);
    }
    for (size_t i = split; i < rules.size(); ++i) {
      const auto& r = rules[i];
      agree(reduced.Redundant(r).result, full.Redundant(r).result, "redundant " + r.canonical);
      agree(reduced.Subsumes(r).result, full.Subsumes(r).result, "subsumes " + r.canonical);
      agree(reduced.Deadlock(r).check.result, full.Deadlock(r).check.result,
            "deadlock " + r.canonical);
      // Redundant against a base that contains the rule's own tightening: the rule itself.
      if (i % 3 == 0) {
        reduced.AddRule(r);
        full.AddRule(r);
      }
    }
    agree(reduced.BaseDeadlock().check.result, full.BaseDeadlock().check.result, "base deadlock");
  }
  CHECK(compared > 200);
  CHECK(failures > 5);  // the corpus exercises both verdicts
}

}  // namespace
}  // namespace rbs::solver
