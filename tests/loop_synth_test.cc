// The synth analyst's root-cause search (loop/counterfactual.h) on hand-built scenes, and the
// analyst end to end on a scene's incident (synthesis, verifier, store).
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "audit/transitions.h"
#include "loop/counterfactual.h"
#include "loop/errors.h"
#include "loop/sim_env.h"
#include "loop/synth_mae.h"
#include "loop/training_session.h"
#include "rulebase/eval_exact.h"
#include "sim/scene.h"
#include "tests/loop_test_util.h"

namespace rbs::loop {
namespace {

using rbs::test::LoadScene;

// The scene's actions up to and including the one after which the ego crashed.
std::vector<int> ActionsToCrash(const sim::Scene& scene) {
  sim::World w = scene.world;
  std::vector<int> actions;
  for (sim::Action a : scene.actions) {
    actions.push_back(static_cast<int>(a));
    if (w.Step(a).crashed) return actions;
  }
  return {};
}

// Brute force, independent of the search's order: does action b at step t, then c held,
// keep the ego safe for `h` steps?
bool Avoids(const sim::World& start, const std::vector<int>& actions, int t, int b, int c,
            int h) {
  sim::World w = start;
  for (int k = 0; k < t; ++k) w.Step(static_cast<sim::Action>(actions[k]));
  for (int k = 0; k < h; ++k) {
    const sim::StepResult r = w.Step(static_cast<sim::Action>(k == 0 ? b : c));
    if (r.crashed) return false;
    if (r.terminated || r.truncated) return true;
  }
  return true;
}

TEST_CASE("counterfactual root cause: the latest avoidable step of a rear-end crash",
          "[counterfactual]") {
  const sim::Scene scene = LoadScene("avoidable_rear_end.json");
  const std::vector<int> actions = ActionsToCrash(scene);
  REQUIRE(actions.size() >= 2);
  const CounterfactualOptions options{.horizon = 5};
  const CounterfactualCause c = FindCounterfactualCause(scene.world, actions, options);
  REQUIRE(c.status == CounterfactualStatus::kAvoidable);
  CHECK(c.crash_step == static_cast<int>(actions.size()));
  CHECK(c.action == static_cast<int>(sim::Action::kIdle));
  CHECK(c.alternative != c.action);
  REQUIRE(c.observation.size() == static_cast<size_t>(sim::kObservationSize));
  // The answer holds: b at t, then the continuation, avoids the crash for H steps.
  CHECK(Avoids(scene.world, actions, c.step, c.alternative,
               c.continuation < 0 ? c.alternative : c.continuation, options.horizon));
  // And it is the latest such step: nothing at a later step avoids it.
  for (int t = c.step + 1; t < static_cast<int>(actions.size()); ++t) {
    for (int b = 0; b < sim::kActionCount; ++b) {
      if (b == actions[t]) continue;
      for (int k = 0; k < sim::kActionCount; ++k) {
        CHECK_FALSE(Avoids(scene.world, actions, t, b, k, options.horizon));
      }
    }
  }
  // Known for this scene: at the last step braking is too late, but the free lane on the right
  // is not (lane_left, tried first, has no lane).
  CHECK(c.step == static_cast<int>(actions.size()) - 1);
  CHECK(c.alternative == static_cast<int>(sim::Action::kLaneRight));
  const int slower = static_cast<int>(sim::Action::kSlower);
  CHECK_FALSE(Avoids(scene.world, actions, c.step, slower, slower, options.horizon));
  CHECK(DescribeCause(c, 5).find("lane_right") != std::string::npos);
}

TEST_CASE("counterfactual root cause: an unavoidable crash gives no mistake",
          "[counterfactual]") {
  const sim::Scene scene = LoadScene("unavoidable_crash.json");
  const std::vector<int> actions = ActionsToCrash(scene);
  REQUIRE(actions.size() == 1);
  const CounterfactualCause c = FindCounterfactualCause(scene.world, actions, {.horizon = 5});
  CHECK(c.status == CounterfactualStatus::kUnavoidable);
  CHECK(c.step == -1);
  CHECK(c.steps_examined == 1);
  CHECK(c.rollout_steps >= 4);  // every other action was tried
  for (int b = 0; b < sim::kActionCount; ++b) {
    CHECK_FALSE(Avoids(scene.world, actions, 0, b, b, 5));
  }
}

TEST_CASE("counterfactual root cause: budget, non-crashing replays and bad options",
          "[counterfactual]") {
  const sim::Scene scene = LoadScene("avoidable_rear_end.json");
  const std::vector<int> actions = ActionsToCrash(scene);
  const CounterfactualCause tight =
      FindCounterfactualCause(scene.world, actions, {.horizon = 5, .max_rollout_steps = 1});
  CHECK(tight.status == CounterfactualStatus::kBudget);
  CHECK(tight.rollout_steps <= 1);
  std::vector<int> short_of_crash(actions.begin(), actions.end() - 1);
  CHECK(FindCounterfactualCause(scene.world, short_of_crash, {}).status ==
        CounterfactualStatus::kNotReproduced);
  CHECK(CounterfactualOptions{.horizon = 0}.Validate().front() ==
        "horizon must be in [1, 100], got 0");
  CHECK(CounterfactualOptions{.max_rollout_steps = 0}.Validate().front() ==
        "max_rollout_steps must be positive, got 0");
  // Deterministic.
  const CounterfactualCause a = FindCounterfactualCause(scene.world, actions, {});
  const CounterfactualCause b = FindCounterfactualCause(scene.world, actions, {});
  CHECK(a.step == b.step);
  CHECK(a.alternative == b.alternative);
  CHECK(a.rollout_steps == b.rollout_steps);
}

TEST_CASE("synthesis on a scene's mistake forbids it and no logged safe transition",
          "[synth]") {
  const sim::Scene scene = LoadScene("avoidable_rear_end.json");
  const std::vector<int> actions = ActionsToCrash(scene);
  const CounterfactualCause c = FindCounterfactualCause(scene.world, actions, {});
  REQUIRE(c.status == CounterfactualStatus::kAvoidable);
  const rulebase::Schema& schema = HighwaySchema();
  // Safe data: the same scene's first state (far behind the slow vehicle) with idle, and a
  // vehicle at the same gap that drives as fast as the ego.
  audit::MemoryTransitionLog log(schema.size());
  std::vector<double> first(sim::kObservationSize);
  scene.world.Observation(first);
  log.Add(first, static_cast<int>(sim::Action::kIdle), {});
  std::vector<double> same_speed = c.observation;
  same_speed[schema.FlatIndex("vehicles.0.vx")] = 0;
  log.Add(same_speed, static_cast<int>(sim::Action::kIdle), {});
  const audit::SynthesizedRule r =
      audit::SynthesizeRule(schema, {.observation = c.observation, .action = c.action}, log,
                            {.incident_id = 7});
  REQUIRE(r.found);
  CHECK(r.rule.name == "synth.rear_end.idle.i7");
  CHECK(r.rule.mistake_class == "rear_end");
  CHECK(rulebase::EvaluateExact(r.rule, schema, c.observation));
  CHECK_FALSE(rulebase::EvaluateExact(r.rule, schema, first));
  CHECK_FALSE(rulebase::EvaluateExact(r.rule, schema, same_speed));
  CHECK(r.rule.doc.find("incident 7") != std::string::npos);
}

}  // namespace
}  // namespace rbs::loop

TEST_CASE("an unknown analyst name is refused through the C++ API, before anything is written",
          "[synth]") {
  rbs::loop::TrainOptions o;
  o.algo = "ppo-rs";
  o.env = "multi_task";
  o.steps = 2048;
  o.mae = "synthh";
  o.out = std::string(RBS_TEST_TMP) + "/unknown-mae";
  std::filesystem::remove_all(o.out);
  try {
    rbs::loop::RunTraining(o);
    FAIL("RunTraining accepted --mae synthh");
  } catch (const rbs::loop::InputError& e) {
    CHECK(std::string(e.what()) ==
          "--mae must be one of library, synth, library+synth, human, none; got \"synthh\"");
  }
  CHECK_FALSE(std::filesystem::exists(o.out + "/rbs.db"));
}
