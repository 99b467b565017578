// Embedding the rule shield in another C++ program, with a schema of its own.
//
// A toy warehouse robot: it sees its own speed, the distance to a wall ahead, and up to three
// people around it. Two rules are verified with Z3, compiled, and used as the shield; a third,
// tighter rule is shown to be redundant (the verifier names the rule that implies it).
//
//   build/examples/embed/embed_shield
//
// Links rbs_rulebase (language, schema, compiled shield) and rbs_solver (verification).
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "rulebase/compiled.h"
#include "rulebase/rules.h"
#include "rulebase/schema.h"
#include "solver/verifier.h"

namespace {

using rbs::rulebase::FeatureType;
using rbs::rulebase::FlatFeature;

// The flat observation: robot.present, robot.speed, wall_distance, then per person slot
// present, x (ahead, m), y (left, m). Ranges are the verifier's domain.
rbs::rulebase::Schema RobotSchema() {
  std::vector<FlatFeature> f;
  f.push_back({"robot.present", "robot", FeatureType::kBool, 0, 1, "", "always true"});
  f.push_back({"robot.speed", "robot", FeatureType::kReal, 0, 3, "m/s", "forward speed"});
  f.push_back({"wall_distance", "wall", FeatureType::kReal, 0, 50, "m", "wall straight ahead"});
  for (int i = 0; i < 3; ++i) {
    const std::string p = "people." + std::to_string(i) + ".";
    f.push_back({p + "present", "people", FeatureType::kBool, 0, 1, "", "slot holds a person"});
    f.push_back({p + "x", "people", FeatureType::kReal, -20, 20, "m", "ahead of the robot"});
    f.push_back({p + "y", "people", FeatureType::kReal, -20, 20, "m", "left of the robot"});
  }
  std::string error;
  auto schema = rbs::rulebase::Schema::FromFlat("robot", {"stop", "creep", "drive"}, f, &error);
  if (!schema) {
    std::fprintf(stderr, "error: %s\n", error.c_str());
    std::exit(3);
  }
  return *schema;
}

const char* const kRules = R"(
const BRAKE = 1.5   # m/s^2
def stop_dist(u) = u * u / (2 * BRAKE)

rule wall.drive "Driving on although the wall is within stopping distance at full speed":
  forbid drive when wall_distance < stop_dist(3) + 1
  class obstacle

rule person.near "A person in the corridor ahead, closer than 4 m":
  forbid drive, creep when exists p in people: p.x > 0 and p.x < 4 and abs(p.y) < 1
  class pedestrian
)";

const char* const kCandidate = R"(
rule person.very_near "A person right in front, closer than 2 m":
  forbid drive when exists p in people: p.x > 0 and p.x < 2 and abs(p.y) < 0.5
)";

}  // namespace

int main() {
  const rbs::rulebase::Schema schema = RobotSchema();

  // 1. Parse and type-check the rules against the schema.
  auto parsed = rbs::rulebase::ParseRules(kRules, "robot.rules", schema);
  if (!parsed.ok()) {
    std::fputs(parsed.ErrorText().c_str(), stderr);
    return 2;
  }

  // 2. Verify: neither rule is vacuous or a tautology; then a candidate against the base.
  rbs::solver::Verifier verifier(schema);
  for (const auto& rule : parsed.rules) {
    const bool ok = verifier.Vacuous(rule).result == rbs::solver::Result::kPass &&
                    verifier.Tautology(rule).result == rbs::solver::Result::kPass;
    std::printf("rule %-16s vacuous/tautology: %s\n", rule.name.c_str(), ok ? "pass" : "FAIL");
    if (!ok) return 1;
  }
  verifier.SetBase(parsed.rules);
  auto candidate = rbs::rulebase::ParseRules(kCandidate, "candidate.rules", schema);
  if (!candidate.ok()) {
    std::fputs(candidate.ErrorText().c_str(), stderr);
    return 2;
  }
  const auto redundant = verifier.Redundant(candidate.rules[0]);
  std::printf("candidate %s redundant: %s", candidate.rules[0].name.c_str(),
              rbs::solver::ResultName(redundant.result));
  for (const auto& name : redundant.rules) std::printf(" (implied by %s)", name.c_str());
  std::printf("\n");

  // 3. Compile the base into the fast shield and mask actions.
  auto shield = rbs::rulebase::CompiledShield::Compile(schema, parsed.rules);
  rbs::rulebase::ShieldEvaluator evaluator(shield);
  // robot.present, speed, wall, then (present, x, y) for three people.
  const std::vector<std::vector<double>> observations = {
      {1, 2.0, 30.0, 0, 0, 0, 0, 0, 0, 0, 0, 0},  // open corridor
      {1, 2.0, 3.0, 0, 0, 0, 0, 0, 0, 0, 0, 0},   // wall close
      {1, 1.0, 30.0, 1, 3.0, 0.2, 0, 0, 0, 0, 0, 0},  // a person 3 m ahead
  };
  for (std::size_t i = 0; i < observations.size(); ++i) {
    const std::uint32_t forbidden = evaluator.Forbidden(observations[i]);
    std::printf("observation %zu: allowed", i);
    for (int a = 0; a < schema.action_count(); ++a) {
      if (!(forbidden & (1u << a))) std::printf(" %s", schema.actions()[a].c_str());
    }
    std::printf("\n");
  }
  return 0;
}
