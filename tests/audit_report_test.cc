// The submission report: verdicts, evidence, false positives, and the JSON shape of rules.md
// section 4.
#include <catch2/catch.hpp>
#include <random>

#include "audit/report.h"
#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "json/json.h"
#include "rulebase/rule_gen.h"
#include "solver/supervised.h"
#include "solver/verifier.h"
#include "tests/solver_fixtures.h"

namespace rbs::audit {
namespace {

using solver::Result;
using solver::testing::One;
using solver::testing::Parse;
using solver::testing::ToySchema;

const char* kActive = R"(
rule origin: forbid faster when exists v in vehicles: v.x > 0 and v.x < 30 and abs(v.y) < 2
rule d.left: forbid left when exists v in vehicles: v.y < 0 and v.y > -4 and abs(v.x) < 8
rule d.right: forbid right when exists v in vehicles: v.y > 0 and v.y < 4 and abs(v.x) < 8
rule d.idle: forbid idle when exists v in vehicles: v.x > 0 and v.x < 10 and abs(v.y) < 2
)";

// Observations with the ego at x = 0 and one vehicle at (x, y), logged as safe with `action`.
MemoryTransitionLog SmallLog(int n, std::uint64_t seed) {
  const auto& schema = ToySchema();
  MemoryTransitionLog log(schema.size(), 64);
  std::mt19937_64 rng(seed);
  for (int i = 0; i < n; ++i) {
    std::vector<double> obs = rulebase::RandomObservation(schema, rng);
    log.Add(obs, static_cast<int>(rng() % 5),
            {"run7", i / 100, i % 100, i % 2 ? "merge" : "highway"});
  }
  return log;
}

TEST_CASE("the report gives each rule its verdict and evidence") {
  const auto& schema = ToySchema();
  const auto active = Parse(kActive);
  solver::Verifier v(schema);
  v.SetBase(active);
  const auto candidates = Parse(R"(
rule good: forbid faster when ego.vx > 38 and exists v in vehicles: v.x > 30 and v.x < 35
rule vac: forbid faster when ego.vx > 5 and ego.vx < 3
rule tight: forbid faster when exists v in vehicles: v.x > 5 and v.x < 20 and abs(v.y) < 1
rule dup: forbid faster when exists v in vehicles: v.x > 0 and v.x < 30 and abs(v.y) < 2
rule jam: forbid slower when exists v in vehicles: v.x < 0 and v.x > -10 and abs(v.y) < 2
)");
  const SubmissionReport r = CheckSubmission(schema, v, active, candidates);
  REQUIRE(r.rules.size() == 5);
  CHECK(r.rules[0].verdict == Verdict::kAccept);
  CHECK(r.rules[0].reasons.empty());
  CHECK(r.rules[1].verdict == Verdict::kReject);
  CHECK(r.rules[1].vacuous.result == Result::kFail);
  CHECK(r.rules[1].redundant.result == Result::kSkipped);
  CHECK(r.rules[2].verdict == Verdict::kReject);
  CHECK(r.rules[2].redundant.rules == std::vector<std::string>{"origin"});
  CHECK(r.rules[3].verdict == Verdict::kReject);
  CHECK(r.rules[3].duplicate_of == "origin");
  CHECK(r.rules[4].verdict == Verdict::kReview);
  REQUIRE(r.rules[4].deadlock.witness);
  CHECK(!r.AllAccepted());
  // The witness: the compiled evaluator forbids every action on it.
  std::vector<rulebase::Rule> all = active;
  all.push_back(candidates[0]);
  all.push_back(candidates[4]);
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(schema, all));
  CHECK(eval.Forbidden(r.rules[4].deadlock.witness->observation) == 0x1fu);
  CHECK(rulebase::ExactForbidden(all, schema, r.rules[4].deadlock.witness->observation) == 0x1fu);
  const std::string text = ReportText(r, schema);
  CHECK(text.find("rule tight (forbid faster): reject") != std::string::npos);
  CHECK(text.find("implied by origin") != std::string::npos);
  CHECK(text.find("witness:") != std::string::npos);
  CHECK(text.find("1 of 5 rules accepted") != std::string::npos);
}

TEST_CASE("rules of one submission are checked against the earlier accepted ones") {
  solver::Verifier v(ToySchema());
  const auto candidates = Parse(R"(
rule first: forbid idle when ego.vx > 20
rule second: forbid idle when ego.vx > 25
)");
  const SubmissionReport r = CheckSubmission(ToySchema(), v, {}, candidates);
  CHECK(r.rules[0].verdict == Verdict::kAccept);
  CHECK(r.rules[1].verdict == Verdict::kReject);
  CHECK(r.rules[1].redundant.rules == std::vector<std::string>{"first"});
}

TEST_CASE("the incident check rejects a rule that does not cover the root cause") {
  const auto& schema = ToySchema();
  solver::Verifier v(schema);
  IncidentTarget incident;
  incident.id = 42;
  incident.observation.assign(schema.size(), 0.0);
  incident.observation[1] = 30;  // ego.vx
  incident.action = 3;           // faster
  SubmissionOptions o;
  o.incident = incident;
  const auto r = CheckSubmission(schema, v, {}, Parse(R"(
rule covers: forbid faster when ego.vx > 25
rule misses: forbid faster when ego.vx > 35
)"),
                                 o);
  CHECK(r.rules[0].incident.result == Result::kPass);
  CHECK(r.rules[0].verdict == Verdict::kAccept);
  CHECK(r.rules[1].incident.result == Result::kFail);
  CHECK(r.rules[1].verdict == Verdict::kReject);
  CHECK(r.incident_id == 42);
}

TEST_CASE("false positives are counted exactly and every example is re-checked") {
  const auto& schema = ToySchema();
  const MemoryTransitionLog log = SmallLog(3000, 5);
  const auto rule =
      One("rule fp: forbid faster, idle when exists v in vehicles: v.x > 0 and v.x < 40");
  const FalsePositiveResult fp = ScanFalsePositives(schema, rule, log, 7);
  // Brute force with the exact evaluator over the whole log.
  std::int64_t checked = 0, forbidden = 0;
  log.ForEachBatch([&](const TransitionBatch& b) {
    for (int i = 0; i < b.count; ++i) {
      if (b.actions[i] != 1 && b.actions[i] != 3) continue;
      ++checked;
      const auto obs = b.observations.subspan(i * schema.size(), schema.size());
      forbidden += rulebase::EvaluateExact(rule, schema, obs) ? 1 : 0;
    }
  });
  CHECK(fp.checked == checked);
  CHECK(fp.forbidden == forbidden);
  CHECK(fp.forbidden > 0);
  REQUIRE(fp.examples.size() == 7);
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(schema, {rule}));
  for (const auto& e : fp.examples) {
    CHECK((eval.Forbidden(e.observation) & (1u << e.action)) != 0);
    CHECK(rulebase::EvaluateExact(rule, schema, e.observation));
    CHECK(e.ref.run == "run7");
    CHECK((e.ref.task == "merge" || e.ref.task == "highway"));
  }
  solver::Verifier v(schema);
  SubmissionOptions o;
  o.log = &log;
  const auto r = CheckSubmission(schema, v, {}, {rule}, o);
  CHECK(r.rules[0].verdict == Verdict::kReview);
  CHECK(r.rules[0].false_positives.forbidden == forbidden);
}

TEST_CASE("the JSON report has the shape of rules.md section 4") {
  const auto& schema = ToySchema();
  const auto active = Parse(kActive);
  solver::Verifier v(schema);
  v.SetBase(active);
  const MemoryTransitionLog log = SmallLog(500, 9);
  SubmissionOptions o;
  o.log = &log;
  const auto r = CheckSubmission(schema, v, active, Parse(R"(
rule good: forbid faster when ego.vx > 39.5 and flag
rule jam: forbid slower when exists v in vehicles: v.x < 0 and v.x > -10 and abs(v.y) < 2
)"),
                                 o);
  std::string error;
  const auto doc = json::Parse(ReportJson(r, schema), &error);
  REQUIRE(doc);
  const json::Json* rules = &doc->at("rules");
  REQUIRE(rules);
  REQUIRE(rules->size() == 2);
  const json::Json& good = rules->at(0);
  CHECK(good.at("name").get<std::string>() == "good");
  CHECK(good.at("actions").at(0).get<std::string>() == "faster");
  CHECK(good.at("verdict").get<std::string>() == "accept");
  CHECK(good.at("reasons").empty());
  const json::Json* checks = &good.at("checks");
  REQUIRE(checks);
  for (const char* k : {"duplicate", "vacuous", "tautology", "incident", "redundant", "deadlock",
                        "false_positives"}) {
    INFO(k);
    REQUIRE(checks->contains(k));
    const std::string result = checks->at(k).at("result").get<std::string>();
    CHECK((result == "pass" || result == "fail" || result == "unknown" || result == "skipped"));
  }
  CHECK(checks->at("vacuous").at("ms").is_number());
  CHECK(checks->at("incident").at("result").get<std::string>() == "skipped");
  CHECK(checks->at("redundant").at("implied_by").is_array());
  CHECK(checks->at("subsumes").at("rules").is_array());
  CHECK(checks->at("deadlock").at("witness").is_null());
  const json::Json* fp = &checks->at("false_positives");
  CHECK(fp->at("checked").is_number());
  CHECK(fp->at("forbidden").get<double>() == 0);
  CHECK(fp->at("examples").is_array());
  const json::Json& jam = rules->at(1);
  CHECK(jam.at("verdict").get<std::string>() == "review");
  const json::Json* witness = &jam.at("checks").at("deadlock").at("witness");
  REQUIRE(witness->is_object());
  CHECK(witness->at("ego.vx").is_number());
  CHECK(doc->at("limits").at("z3_version").get<std::string>().rfind("4.", 0) == 0);
}

}  // namespace
}  // namespace rbs::audit

namespace rbs::audit {
namespace {

// Ego at x = 0; vehicles at the given (x, y), in slot order.
std::vector<double> Placed(const std::vector<std::pair<double, double>>& vehicles) {
  std::vector<double> obs(ToySchema().size(), 0.0);
  obs[1] = 20;  // ego.vx
  for (size_t s = 0; s < vehicles.size(); ++s) {
    obs[2 + 4 * s] = 1;
    obs[3 + 4 * s] = vehicles[s].first;
    obs[4 + 4 * s] = vehicles[s].second;
  }
  return obs;
}

}  // namespace

TEST_CASE("a deadlock seen in the logged states is reported without asking the solver") {
  const auto& schema = ToySchema();
  const auto active = Parse(kActive);
  const auto jam = One("rule jam: forbid slower when exists v in vehicles: v.x < 0 and v.x > -10 "
                       "and abs(v.y) < 2");
  // Boxed in: ahead in the lane, behind it, and on both sides.
  const auto boxed = Placed({{5, 0}, {-5, 0}, {0, -2}, {0, 2}});
  const auto open_behind = Placed({{5, 0}, {-40, 0}, {0, -2}, {0, 2}});
  MemoryTransitionLog log = SmallLog(500, 9);
  log.Add(open_behind, 1, {"run8", 3, 4, "highway"});
  CHECK_FALSE(FindObservedDeadlock(schema, active, jam, &log, {}));
  log.Add(boxed, 1, {"run8", 3, 5, "highway"});
  const auto found = FindObservedDeadlock(schema, active, jam, &log, {});
  REQUIRE(found);
  CHECK(found->check.result == Result::kFail);
  CHECK(found->check.reason.find("run run8, episode 3, step 5, task highway") != std::string::npos);
  REQUIRE(found->witness);
  CHECK(found->witness->exact);
  CHECK(found->witness->observation == boxed);
  CHECK(found->witness->fired[4] == "jam");
  CHECK(found->witness->fired[3] == "origin");
  // The incident's own observation is looked at first.
  const auto from_incident = FindObservedDeadlock(schema, active, jam, nullptr, boxed);
  REQUIRE(from_incident);
  CHECK(from_incident->check.reason.find("the incident's observation") != std::string::npos);
  // Without the rule that completes it, the base alone is not reported (the rule must fire).
  const auto other = One("rule far: forbid slower when ego.vx > 39");
  CHECK_FALSE(FindObservedDeadlock(schema, active, other, &log, {}));
  // Seen once, the solver still decides whether the severities resolve every such state (here
  // they declare nothing: review), and the report counts the observed state.
  solver::Verifier v(schema);
  v.SetBase(active);
  SubmissionOptions o;
  o.log = &log;
  const SubmissionReport r = CheckSubmission(schema, v, active, {jam}, o);
  REQUIRE(r.rules.size() == 1);
  CHECK(r.rules[0].verdict == Verdict::kReview);
  CHECK(r.rules[0].deadlock_observed == 1);
  // Seen often (3 observed states), the report uses the logged state without the solver.
  int count = 0;
  log.Add(boxed, 1, {"run8", 4, 5, "highway"});
  log.Add(boxed, 1, {"run8", 5, 5, "highway"});
  CHECK(FindObservedDeadlock(schema, active, jam, &log, {}, 3, &count));
  CHECK(count == 3);
  solver::Verifier v2(schema);
  v2.SetBase(active);
  const SubmissionReport r2 = CheckSubmission(schema, v2, active, {jam}, o);
  REQUIRE(r2.rules.size() == 1);
  CHECK(r2.rules[0].verdict == Verdict::kReview);
  CHECK(r2.rules[0].deadlock_observed == 3);
  CHECK(r2.rules[0].deadlock.check.reason.find("a logged state") != std::string::npos);
  CHECK(r2.rules[0].deadlock_unresolved_why.rfind("a tie", 0) == 0);  // toy rules: severity 1
  solver::Verifier fresh(schema);
  fresh.SetBase(active);
  CHECK(fresh.Deadlock(jam).check.result == Result::kFail);
}

}  // namespace rbs::audit

namespace rbs::audit {

TEST_CASE("rules an observed state shows to stay needed are not asked about subsumption") {
  const auto& schema = ToySchema();
  const auto active = Parse(kActive);
  MemoryTransitionLog log = SmallLog(2000, 11);
  log.Add(Placed({{10, 0}}), 1, {"run9", 0, 0, "highway"});  // origin alone forbids faster
  const auto wide = One("rule wide: forbid faster when exists v in vehicles: v.x > 0 and "
                        "v.x < 40 and abs(v.y) < 2");
  const auto narrow = One("rule narrow: forbid faster when exists v in vehicles: v.x > 20 and "
                          "v.x < 35 and abs(v.y) < 2");
  // wide covers origin everywhere: no state can show origin is still needed.
  const auto for_wide = FindStillNeeded(schema, active, wide, &log, {});
  CHECK(std::find(for_wide.begin(), for_wide.end(), "origin") == for_wide.end());
  const auto for_narrow = FindStillNeeded(schema, active, narrow, &log, {});
  CHECK(std::find(for_narrow.begin(), for_narrow.end(), "origin") != for_narrow.end());
  // Only rules sharing an action with the new one are listed.
  for (const std::string& name : for_narrow) CHECK(name == "origin");
  // The solver's answer is the same with or without the hint.
  solver::Verifier v(schema);
  v.SetBase(active);
  CHECK(v.Subsumes(wide, for_wide).rules == std::vector<std::string>{"origin"});
  CHECK(v.Subsumes(wide).rules == std::vector<std::string>{"origin"});
  CHECK(v.Subsumes(narrow, for_narrow).rules.empty());
  CHECK(v.Subsumes(narrow).rules.empty());
  // The hint reaches the supervised worker: a rule named there is not queried at all.
  solver::SupervisedVerifier worker(schema);
  worker.SetBase(active);
  CHECK(worker.Subsumes(wide, for_wide).rules == std::vector<std::string>{"origin"});
  CHECK(worker.Subsumes(wide, {"origin"}).rules.empty());
}

}  // namespace rbs::audit
