// The library mistake analyst: root cause by walking back, classes, submission with the incident.
#include <catch2/catch.hpp>

#include "audit/library_analyst.h"
#include "rulebase/schema_json.h"
#include "solver/verifier.h"
#include "tests/solver_fixtures.h"

namespace rbs::audit {
namespace {

using solver::testing::Parse;
using solver::testing::ToySchema;

const char* kLibrary = R"(
rule lib.rear: forbid faster, idle when exists v in vehicles: v.x > 0 and v.x < 15 and abs(v.y) < 2
  class rear_end
rule lib.left: forbid left when exists v in vehicles: v.y < 0 and v.y > -4 and abs(v.x) < 8
  class unsafe_lane_change
rule lib.close: forbid faster when exists v in vehicles: v.x > 0 and v.x < 12 and abs(v.y) < 1
  class obstacle
)";

std::vector<double> WithVehicle(double x, double y) {
  std::vector<double> obs(ToySchema().size(), 0.0);
  obs[1] = 20;  // ego.vx
  obs[2] = 1;   // vehicles.0.present
  obs[3] = x;
  obs[4] = y;
  return obs;
}

Trajectory Crash() {
  Trajectory t;
  t.observations = {WithVehicle(60, 0), WithVehicle(10, 0.5), WithVehicle(20, -6),
                    WithVehicle(-3, 0)};
  t.actions = {3, 3, 4, 2};  // faster, faster (forbidden), slower, right
  return t;
}

TEST_CASE("the analyst finds the latest step a library rule forbids") {
  LibraryAnalyst analyst(ToySchema(), Parse(kLibrary));
  const RootCause c = analyst.Analyze(Crash());
  REQUIRE(c.explained);
  CHECK(c.step == 1);
  CHECK(c.action == 3);
  CHECK(c.rules == std::vector<std::string>{"lib.rear", "lib.close"});
  CHECK(c.mistake_class == "rear_end");  // rear_end comes before obstacle in the class order
  CHECK(c.observation == Crash().observations[1]);
}

TEST_CASE("at a given step, only the library rules that leave the kept actions allowed") {
  LibraryAnalyst analyst(ToySchema(), Parse(kLibrary));
  const std::vector<double> close = WithVehicle(10, 0.5);
  CHECK(analyst.ExplainStep(close, 7, 3).rules ==
        std::vector<std::string>{"lib.rear", "lib.close"});
  // idle must stay allowed (a deadlock entry's survivor): lib.rear forbids it too.
  const RootCause kept = analyst.ExplainStep(close, 7, 3, 1u << 1);
  REQUIRE(kept.explained);
  CHECK(kept.step == 7);
  CHECK(kept.action == 3);
  CHECK(kept.rules == std::vector<std::string>{"lib.close"});
  CHECK(kept.mistake_class == "obstacle");
  CHECK(kept.observation == close);
  // idle with faster kept: the only rule on idle forbids faster as well.
  CHECK_FALSE(analyst.ExplainStep(close, 7, 1, 1u << 3).explained);
  CHECK_FALSE(analyst.ExplainStep(WithVehicle(60, 0), 7, 3).explained);
}

TEST_CASE("an incident no library rule explains is unexplained and submits nothing") {
  LibraryAnalyst analyst(ToySchema(), Parse(kLibrary));
  Trajectory t;
  t.observations = {WithVehicle(60, 0), WithVehicle(50, 0)};
  t.actions = {3, 4};
  const RootCause c = analyst.Analyze(t);
  CHECK(!c.explained);
  CHECK(c.step == -1);
  solver::Verifier v(ToySchema());
  const AnalystSubmission s = analyst.Submit(c, 9, v, {});
  CHECK(s.report.rules.empty());
  CHECK(s.accepted.empty());
}

TEST_CASE("the analyst submits the explaining rules through the verifier with the incident") {
  LibraryAnalyst analyst(ToySchema(), Parse(kLibrary));
  solver::Verifier v(ToySchema());
  const RootCause c = analyst.Analyze(Crash());
  const AnalystSubmission s = analyst.Submit(c, 17, v, {});
  REQUIRE(s.report.rules.size() == 2);
  CHECK(s.report.incident_id == 17);
  CHECK(s.report.rules[0].incident.result == solver::Result::kPass);
  CHECK(s.report.rules[0].verdict == Verdict::kAccept);
  // lib.close is implied by lib.rear, accepted just before it in the same submission.
  CHECK(s.report.rules[1].verdict == Verdict::kReject);
  CHECK(s.report.rules[1].redundant.rules == std::vector<std::string>{"lib.rear"});
  REQUIRE(s.accepted.size() == 1);
  CHECK(s.accepted[0].name == "lib.rear");
  // Once active, the same incident resubmits nothing new.
  const AnalystSubmission again = analyst.Submit(c, 18, v, s.accepted);
  CHECK(again.already_active == std::vector<std::string>{"lib.rear"});
  REQUIRE(again.report.rules.size() == 1);
  CHECK(again.report.rules[0].rule.name == "lib.close");
}

TEST_CASE("the highway library loads against the highway schema") {
  std::string error;
  const auto schema =
      rulebase::LoadSchemaFile(RBS_SOURCE_DIR "/examples/schemas/highway.json", &error);
  REQUIRE(schema);
  const auto analyst =
      LibraryAnalyst::Load(*schema, RBS_SOURCE_DIR "/examples/rules/highway.rules", &error);
  INFO(error);
  REQUIRE(analyst);
  CHECK(analyst->library().size() >= 6);
  CHECK(!LibraryAnalyst::Load(*schema, "/nonexistent.rules", &error));
}

}  // namespace
}  // namespace rbs::audit
