// The audit's bridge to the rule store: transitions, incident targets, check records, metadata.
#include <catch2/catch.hpp>
#include <filesystem>
#include <random>

#include "audit/store_bridge.h"
#include "rulebase/rule_gen.h"
#include "rulebase/store.h"
#include "solver/verifier.h"
#include "tests/solver_fixtures.h"

namespace rbs::audit {
namespace {

using solver::testing::One;
using solver::testing::Parse;
using solver::testing::ToySchema;

std::string FreshDb(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(RBS_TEST_TMP) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return (dir / "rbs.db").string();
}

TEST_CASE("the store's transitions scan like the same rows in memory") {
  const auto& schema = ToySchema();
  auto store = rulebase::Store::Open(FreshDb("bridge_log"), schema);
  rulebase::TransitionRows rows;
  rows.run_id = "run3";
  rows.task = "merge";
  MemoryTransitionLog memory(schema.size());
  std::mt19937_64 rng(4);
  for (int i = 0; i < 2500; ++i) {
    std::vector<double> obs = rulebase::RandomObservation(schema, rng, 1.0);  // float-exact
    const int action = static_cast<int>(rng() % 5);
    rows.observations.insert(rows.observations.end(), obs.begin(), obs.end());
    rows.actions.push_back(action);
    rows.episodes.push_back(i / 50);
    rows.steps.push_back(i % 50);
    memory.Add(obs, action, {"run3", i / 50, i % 50, "merge"});
  }
  store->AppendTransitions(rows);
  const StoreTransitionLog log(*store);
  CHECK(log.size() == 2500);
  const auto rule = One("rule fp: forbid faster when exists v in vehicles: v.x > 0 and v.x < 50");
  const FalsePositiveResult a = ScanFalsePositives(schema, rule, log, 3);
  const FalsePositiveResult b = ScanFalsePositives(schema, rule, memory, 3);
  CHECK(a.checked == b.checked);
  CHECK(a.forbidden == b.forbidden);
  CHECK(a.forbidden > 0);
  REQUIRE(a.examples.size() == 3);
  CHECK(a.examples[0].ref.run == "run3");
  CHECK(a.examples[0].ref.task == "merge");
}

TEST_CASE("incident targets, check records and audit metadata come from the store") {
  const auto& schema = ToySchema();
  auto store = rulebase::Store::Open(FreshDb("bridge_incident"), schema);
  rulebase::IncidentRecord inc;
  inc.run_id = "run1";
  inc.scenario = "highway";
  inc.actions = {1, 3, 3};
  for (int t = 0; t < 3; ++t) {
    std::vector<double> obs(schema.size(), 0.0);
    obs[1] = 10.0 * t;  // ego.vx
    inc.observations.push_back(obs);
  }
  inc.step = 2;
  inc.root_cause_step = 1;
  inc.mistake_class = "rear_end";
  const std::int64_t id = store->AddIncident(inc);
  std::string error;
  const auto target = IncidentTargetFromStore(*store, id, &error);
  REQUIRE(target);
  CHECK(target->action == 3);
  CHECK(target->observation[1] == 10.0);
  CHECK(!IncidentTargetFromStore(*store, id + 7, &error));
  CHECK(error.find("no such incident") != std::string::npos);

  solver::Verifier v(schema);
  SubmissionOptions o;
  o.incident = *target;
  const auto report =
      CheckSubmission(schema, v, {}, Parse("rule r: forbid faster when ego.vx > 5\n"), o);
  REQUIRE(report.rules[0].verdict == Verdict::kAccept);
  const auto records = CheckRecords(report.rules[0], report.limits, schema);
  REQUIRE(records.size() == 8);
  CHECK(records[1].kind == "vacuous");
  CHECK(records[1].solver_version.rfind("z3 4.", 0) == 0);
  CHECK(records[3].kind == "incident");
  CHECK(records[3].result == "pass");
  rulebase::NewRule n;
  n.rule = report.rules[0].rule;
  n.author = "ana";
  n.incident_id = id;
  n.checks = records;
  store->AddRules({n}, "test");
  const AuditInput in =
      AuditInputFromStore(*store, Parse("rule r: forbid faster when ego.vx > 5\n"));
  REQUIRE(in.meta.size() == 1);
  CHECK(in.meta[0].author == "ana");
  CHECK(in.meta[0].incident == id);
  REQUIRE(in.incidents.size() == 1);
  CHECK(in.incidents[0].explained);
  CHECK(in.incidents[0].rules == std::vector<std::string>{"r"});
  // The audit page draws the state before the root-cause action.
  CHECK(in.incidents[0].crash_step == 2);
  CHECK(in.incidents[0].root_cause_step == 1);
  CHECK(in.incidents[0].observation == inc.observations[1]);
}

}  // namespace
}  // namespace rbs::audit
