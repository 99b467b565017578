// The deadlock-entry root cause (loop/deadlock_entry.h) on a committed scene where braking too
// late is the mistake, its edge cases, and the library and synth analysts submitting their rule
// for the entry step of a fallback crash.
#include <catch2/catch.hpp>
#include <filesystem>

#include "audit/library_analyst.h"
#include "loop/deadlock_entry.h"
#include "loop/library_mae.h"
#include "loop/sim_env.h"
#include "loop/synth_mae.h"
#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "rulebase/rules.h"
#include "tests/loop_test_util.h"

namespace rbs::loop {
namespace {

using rbs::test::LoadScene;

constexpr int kIdle = static_cast<int>(sim::Action::kIdle);
constexpr int kSlower = static_cast<int>(sim::Action::kSlower);
constexpr int kFaster = static_cast<int>(sim::Action::kFaster);

// Rules that brake too late: they forbid keeping the speed, accelerating and braking only once
// the obstacle is closer than 1.2 s at the ego's speed, when not even braking stops in time
// (the expert library's no_lane rules close the lane changes on the one-lane road).
// (Written in world axes, the straight road's frame: linear, so the verifier's checks against
// it stay quick.)
const char* kLateRules = R"(
rule late.obstacle "Too close to the obstacle to do anything about it":
  forbid idle, faster, slower
  when exists o in obstacles: abs(o.y) < 2 and o.x > 0 and o.x < 1.2 * ego.vx
  class obstacle
rule no_lane.left "There is no lane on the left":
  forbid lane_left when not lane_left_exists class no_lane severity 5
rule no_lane.right "There is no lane on the right":
  forbid lane_right when not lane_right_exists class no_lane severity 5
)";

std::vector<rulebase::Rule> ParseText(const std::string& text) {
  rulebase::RuleParseResult r = rulebase::ParseRules(text, "test.rules", HighwaySchema());
  REQUIRE(r.ok());
  return std::move(r.rules);
}

std::shared_ptr<const rulebase::CompiledShield> Compile(const std::string& text) {
  return rulebase::CompiledShield::Compile(HighwaySchema(), ParseText(text));
}

// The scene's episode up to the crash, as training hands it to an analyst.
rl::Incident ToCrash(const sim::Scene& scene) {
  sim::World w = scene.world;
  rl::Incident incident;
  for (sim::Action a : scene.actions) {
    incident.observations.emplace_back(sim::kObservationSize);
    w.Observation(incident.observations.back());
    incident.actions.push_back(static_cast<int>(a));
    if (w.Step(a).crashed) return incident;
  }
  FAIL("the scene does not crash");
  return incident;
}

// Brute force: the logged actions up to t, then b, then `hold` for h - 1 steps: crashes?
bool Crashes(const sim::World& start, const std::vector<int>& actions, int t, int b, int hold,
             int h) {
  sim::World w = start;
  for (int k = 0; k < t; ++k) w.Step(static_cast<sim::Action>(actions[k]));
  for (int k = 0; k < h; ++k) {
    const sim::StepResult r = w.Step(static_cast<sim::Action>(k == 0 ? b : hold));
    if (r.crashed) return true;
    if (r.terminated || r.truncated) return false;
  }
  return false;
}

TEST_CASE("deadlock entry: braking too late, the step where braking was still possible",
          "[deadlock_entry]") {
  const sim::Scene scene = LoadScene("late_braking.json");
  const rl::Incident incident = ToCrash(scene);
  // Idle four times, then the fallback brakes twice: the crash follows the sixth action.
  REQUIRE(incident.actions.size() == 6);
  const auto rules = Compile(kLateRules);
  const DeadlockEntry e = FindDeadlockEntry(scene.world, incident.actions, rules, {});
  REQUIRE(e.status == DeadlockEntryStatus::kFound);
  CHECK(e.crash_step == 5);
  CHECK(e.deadlock_from == 4);  // every valid action forbidden at the two braking steps
  CHECK(e.first_step == 0);
  CHECK(e.step == 3);
  CHECK(e.action == kIdle);
  CHECK(e.survivors == 1u << kSlower);  // faster crashes; there is no other lane
  CHECK(e.alternative == kSlower);
  CHECK(e.continuation == kSlower);
  CHECK(e.steps_examined == 1);
  CHECK(e.observation == incident.observations[3]);
  CHECK((e.forbidden >> kIdle & 1u) == 0);
  // The physics behind it: braking from step 3 stops short, from step 4 it is too late.
  CHECK_FALSE(Crashes(scene.world, incident.actions, 3, kSlower, kSlower, 5));
  CHECK(Crashes(scene.world, incident.actions, 4, kSlower, kSlower, 5));
  CHECK(Crashes(scene.world, incident.actions, 3, kFaster, kSlower, 5));
  // At both braking steps the rules forbade every valid action: the fallback braked.
  rulebase::ShieldEvaluator eval(rules);
  sim::World w = scene.world;
  for (int k = 0; k < 6; ++k) {
    const std::uint32_t allowed = w.ValidActions() & ~eval.Forbidden(incident.observations[k]);
    CHECK((allowed == 0) == (k >= 4));
    w.Step(static_cast<sim::Action>(incident.actions[k]));
  }
  CHECK(DescribeDeadlockEntry(e, 5).rfind(
            "entered at step 3 (idle): slower then slower held avoids the crash and every "
            "all-forbidden state for 5 steps; deadlock from step 4, crash after step 5",
            0) == 0);
  // Deterministic.
  const DeadlockEntry again = FindDeadlockEntry(scene.world, incident.actions, rules, {});
  CHECK(again.step == e.step);
  CHECK(again.rollout_steps == e.rollout_steps);
}

TEST_CASE("deadlock entry: a crash at step 0, no survivor, not a fallback crash, budget",
          "[deadlock_entry]") {
  const char* forbid_all = "rule all: forbid lane_left, idle, lane_right, faster, slower when true";
  // Crash at step 0: the deadlock run starts at the first step, there is nothing before it.
  const sim::Scene unavoidable = LoadScene("unavoidable_crash.json");
  const rl::Incident first = ToCrash(unavoidable);
  REQUIRE(first.actions.size() == 1);
  const DeadlockEntry at0 =
      FindDeadlockEntry(unavoidable.world, first.actions, Compile(forbid_all), {});
  CHECK(at0.status == DeadlockEntryStatus::kNone);
  CHECK(at0.deadlock_from == 0);
  CHECK(at0.steps_examined == 0);
  CHECK(at0.step == -1);
  CHECK(DescribeDeadlockEntry(at0, 5).rfind("no entry: ", 0) == 0);

  const sim::Scene scene = LoadScene("late_braking.json");
  const rl::Incident incident = ToCrash(scene);
  // No surviving alternative: everything is forbidden within 110 m of the obstacle, so braking
  // from the steps before (120 and 150 m away) still ends in the all-forbidden state (braking
  // from 150 m stops 102 m short of it).
  const char* wide = R"(
def lon(o) = o.x * ego.cos_h + o.y * ego.sin_h
rule near.obstacle: forbid lane_left, idle, lane_right, faster, slower
  when exists o in obstacles: lon(o) > 0 and lon(o) < 110
)";
  const DeadlockEntry none = FindDeadlockEntry(scene.world, incident.actions, Compile(wide), {});
  CHECK(none.status == DeadlockEntryStatus::kNone);
  CHECK(none.deadlock_from == 2);
  CHECK(none.first_step == 0);
  CHECK(none.steps_examined == 2);
  CHECK(none.rollout_steps > 0);
  // H decides: one braking step from 150 m (to 125 m) is clear of it.
  const DeadlockEntry h1 =
      FindDeadlockEntry(scene.world, incident.actions, Compile(wide), {.horizon = 1});
  CHECK(h1.status == DeadlockEntryStatus::kFound);
  CHECK(h1.step == 0);
  CHECK((h1.survivors >> kSlower & 1u) == 1);  // and the others: one step from 150 m is clear
  CHECK(h1.continuation == -1);
  // Not a fallback crash: no rules, the policy chose idle at the crash step.
  CHECK(FindDeadlockEntry(scene.world, incident.actions, Compile(""), {}).status ==
        DeadlockEntryStatus::kNotFallback);
  // The budget, a replay that does not crash, bad options.
  const DeadlockEntry tight = FindDeadlockEntry(scene.world, incident.actions, Compile(kLateRules),
                                                {.max_rollout_steps = 1});
  CHECK(tight.status == DeadlockEntryStatus::kBudget);
  CHECK(tight.rollout_steps <= 1);
  std::vector<int> short_of_crash(incident.actions.begin(), incident.actions.end() - 1);
  CHECK(FindDeadlockEntry(scene.world, short_of_crash, Compile(kLateRules), {}).status ==
        DeadlockEntryStatus::kNotReproduced);
  CHECK(FindDeadlockEntry(scene.world, {}, Compile(kLateRules), {}).status ==
        DeadlockEntryStatus::kNotReproduced);
  CHECK(DeadlockEntryOptions{.horizon = 0}.Validate().front() ==
        "horizon must be in [1, 100], got 0");
  CHECK(DeadlockEntryOptions{.lookback = 0}.Validate().front() ==
        "lookback must be in [1, 100], got 0");
  CHECK(DeadlockEntryOptions{.max_rollout_steps = 0}.Validate().front() ==
        "max_rollout_steps must be positive, got 0");
  // A lookback of one step before the deadlock run still reaches step 3.
  CHECK(
      FindDeadlockEntry(scene.world, incident.actions, Compile(kLateRules), {.lookback = 1}).step ==
      3);
}

EpisodeStart SceneStart(const sim::Scene& scene) {
  return [world = scene.world](const rl::Incident&) { return world; };
}

TEST_CASE("the library analyst submits the rule for the deadlock entry of a fallback crash",
          "[deadlock_entry]") {
  const sim::Scene scene = LoadScene("late_braking.json");
  const rl::Incident incident = ToCrash(scene);
  const std::vector<rulebase::Rule> active = ParseText(kLateRules);
  LibraryMae mae(HighwaySchema(), std::string(RBS_SOURCE_DIR) + "/examples/rules/highway.rules",
                 "test-run", ReviewPolicy::kForce, nullptr, {.timeout_ms = 5000});
  mae.UseDeadlockEntry(SceneStart(scene), {});
  std::filesystem::create_directories(RBS_TEST_TMP);
  REQUIRE(mae.OpenLog(std::string(RBS_TEST_TMP) + "/deadlock-entry-library.log"));
  const SafeTransitionLog empty(5, 0);
  const AnalysisOutcome out = mae.Analyze(incident, active, empty);
  CHECK(out.explained);
  CHECK(out.root_cause_step == 3);
  CHECK(out.mistake_class == "obstacle");
  REQUIRE(out.accepted.size() == 1);
  const rulebase::Rule& rule = out.accepted.front();
  CHECK(rule.name == "obstacle.idle");
  const std::vector<double>& o3 = incident.observations[3];
  CHECK(rulebase::EvaluateExact(rule, HighwaySchema(), o3));
  CHECK(std::find(rule.actions.begin(), rule.actions.end(), kIdle) != rule.actions.end());
  CHECK(std::find(rule.actions.begin(), rule.actions.end(), kSlower) == rule.actions.end());
  // With it in force the shield forbids idle at step 3 and still allows braking there.
  std::vector<rulebase::Rule> next = active;
  next.push_back(rule);
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(HighwaySchema(), next));
  CHECK((eval.Forbidden(o3) >> kIdle & 1u) == 1);
  CHECK((eval.Forbidden(o3) >> kSlower & 1u) == 0);
  REQUIRE(mae.deadlock_entry_stats() != nullptr);
  CHECK(mae.deadlock_entry_stats()->fallback_crashes == 1);
  CHECK(mae.deadlock_entry_stats()->found == 1);
  CHECK(mae.deadlock_entry_stats()->rules_submitted == 1);
  // Without the search the library blames the last step a library rule forbids: the
  // fallback's braking at the crash step (obstacle.slower, already of no use there).
  std::string error;
  const std::optional<audit::LibraryAnalyst> plain = audit::LibraryAnalyst::Load(
      HighwaySchema(), std::string(RBS_SOURCE_DIR) + "/examples/rules/highway.rules", &error);
  REQUIRE(plain);
  const audit::RootCause old = plain->Analyze({incident.observations, incident.actions});
  CHECK(old.step == 5);
  CHECK(old.action == kSlower);
}

TEST_CASE("the synth analyst synthesizes the rule for the deadlock entry of a fallback crash",
          "[deadlock_entry]") {
  const sim::Scene scene = LoadScene("late_braking.json");
  const rl::Incident incident = ToCrash(scene);
  const std::vector<rulebase::Rule> active = ParseText(kLateRules);
  SynthMaeOptions options;
  options.verifier.timeout_ms = 5000;
  SynthMae mae(HighwaySchema(), "highway", "test-run", options);
  mae.SetEpisodeStart(SceneStart(scene));
  const SafeTransitionLog empty(5, 0);
  const AnalysisOutcome out = mae.Analyze(incident, active, empty);
  CHECK(out.explained);
  CHECK(out.root_cause_step == 3);
  CHECK(mae.stats().entries == 1);
  CHECK(mae.stats().already_forbidden == 0);
  REQUIRE(out.accepted.size() == 1);
  const rulebase::Rule& rule = out.accepted.front();
  CHECK(rule.actions == std::vector<int>{kIdle});
  CHECK(rulebase::EvaluateExact(rule, HighwaySchema(), incident.observations[3]));
  CHECK(rule.doc.find("entered the all-forbidden state; slower instead avoids it") !=
        std::string::npos);
  CHECK(mae.deadlock_entry_stats()->rules_submitted == 1);
}

}  // namespace
}  // namespace rbs::loop
