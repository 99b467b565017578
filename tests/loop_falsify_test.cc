// Falsification (issue 26): the scenario space's mapping, the robustness, the searches'
// determinism, and crash scenes that replay to the same crash.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "loop/falsify.h"
#include "loop/falsify_loop.h"
#include "tests/falsify_test_util.h"
#include "loop/sim_env.h"
#include "rulebase/store.h"
#include "sim/observation.h"
#include "sim/random.h"
#include "sim/scene.h"

namespace rbs::loop {
namespace {

using test::FixedPolicy;
using test::TempPath;

std::vector<sim::TaskId> AllTasks() {
  std::vector<sim::TaskId> out;
  for (int t = 0; t < sim::kTaskCount; ++t) out.push_back(static_cast<sim::TaskId>(t));
  return out;
}

}  // namespace

TEST_CASE("every point of a task's scenario space maps in range to a valid, fixed scene") {
  for (const sim::TaskId task : AllTasks()) {
    const ScenarioSpace space(task);
    INFO("task " << sim::TaskName(task));
    REQUIRE(space.size() > 0);
    sim::Rng rng(11 + static_cast<int>(task));
    for (int k = 0; k < 60; ++k) {
      std::vector<double> u(space.size());
      for (double& x : u) x = k == 0 ? 0.0 : k == 1 ? 1.0 : rng.Uniform01();
      const std::vector<double> v = space.Values(u);
      for (int i = 0; i < space.size(); ++i) {
        const ScenarioDim& d = space.dims()[i];
        INFO(d.name << " = " << v[i]);
        CHECK(v[i] >= d.lo);
        CHECK(v[i] <= d.hi);
        if (d.choices > 0) CHECK(v[i] == std::floor(v[i]));
      }
      const std::string text = space.SceneText(u, {});
      CHECK(space.SceneText(u, {}) == text);
      sim::Scene scene;
      std::string error;
      INFO(text);
      REQUIRE(sim::ParseScene(text, &scene, &error));
      CHECK(scene.world.task() == task);
      // The task's own config (randomize off), the ego at its start speed.
      sim::Config want = sim::DefaultConfig(task);
      CHECK(scene.config.simulation_frequency == want.simulation_frequency);
      CHECK(scene.config.duration == want.duration);
      CHECK(scene.config.target_speeds == want.target_speeds);
      CHECK(scene.config.lanes_count == want.lanes_count);
      CHECK_FALSE(scene.config.randomize);
      for (int i = 0; i < space.size(); ++i) {
        if (space.dims()[i].name == "ego.speed") CHECK(scene.world.ego().speed == v[i]);
      }
      // The first observation is inside the schema (the shield can judge it).
      std::vector<double> obs(sim::kObservationSize);
      scene.world.Observation(obs);
      const auto& features = sim::FeatureSchema();
      for (std::size_t f = 0; f < features.size(); ++f) {
        INFO(features[f].name << " = " << obs[f]);
        CHECK(obs[f] >= features[f].lo);
        CHECK(obs[f] <= features[f].hi);
      }
    }
  }
}

TEST_CASE("a scenario point out of the cube is clamped, and a choice reads [k/n, (k+1)/n)") {
  const ScenarioSpace space(sim::TaskId::kHighway);
  std::vector<double> u(space.size(), 0.5);
  u[0] = 0.34;  // ego.lane: 3 lanes -> lane 1
  u[1] = 7.0;   // ego.s -> its hi
  u[2] = -1.0;  // ego.speed -> its lo
  const std::vector<double> v = space.Values(u);
  CHECK(space.dims()[0].name == "ego.lane");
  CHECK(v[0] == 1);
  CHECK(v[1] == space.dims()[1].hi);
  CHECK(v[2] == space.dims()[2].lo);
}

TEST_CASE("the separation is the bumper-to-bumper distance") {
  const std::string scene_text =
      R"({"scenario": "straight", "config": {"lanes_count": 2}, "vehicles": [
        {"role": "ego", "lane": ["0", "1", 0], "s": 50, "speed": 20},
        {"role": "idm", "lane": ["0", "1", 0], "s": 62, "speed": 20},
        {"role": "idm", "lane": ["0", "1", 1], "s": 50, "speed": 20}]})";
  const sim::World w = SceneWorld(scene_text);
  // Ahead: 12 m centre to centre, 5 m long vehicles: 7 m. Beside: 4 m apart, 2 m wide: 2 m.
  CHECK(EgoSeparation(w) == Approx(2.0));
  const sim::World far = SceneWorld(
      R"({"scenario": "straight", "vehicles": [
        {"role": "ego", "lane": ["0", "1", 0], "s": 50, "speed": 20},
        {"role": "idm", "lane": ["0", "1", 0], "s": 62, "speed": 20}]})");
  CHECK(EgoSeparation(far) == Approx(7.0));
}

TEST_CASE("the time to collision counts only what closes in") {
  // 12 m centre to centre (7 m gap), the ego 5 m/s faster: 1.4 s. The one alongside never
  // closes in.
  const sim::World w = SceneWorld(
      R"({"scenario": "straight", "config": {"lanes_count": 2}, "vehicles": [
        {"role": "ego", "lane": ["0", "1", 0], "s": 50, "speed": 25},
        {"role": "idm", "lane": ["0", "1", 0], "s": 62, "speed": 20},
        {"role": "idm", "lane": ["0", "1", 1], "s": 50, "speed": 25}]})");
  CHECK(EgoTimeToCollision(w) == Approx(7.0 / 5.0));
  const sim::World apart = SceneWorld(
      R"({"scenario": "straight", "vehicles": [
        {"role": "ego", "lane": ["0", "1", 0], "s": 50, "speed": 20},
        {"role": "idm", "lane": ["0", "1", 0], "s": 62, "speed": 25}]})");
  CHECK(EgoTimeToCollision(apart) == kFarTimeToCollision);
}

TEST_CASE("the seeds baseline runs the task's own episodes and replays their crashes") {
  FalsifyConfig c;
  c.policy = FixedPolicy(static_cast<int>(sim::Action::kFaster), "faster_seeds.bin");
  c.task = "highway";
  c.budget = 8;
  c.population = 4;
  c.method = FalsifyMethod::kSeeds;
  const FalsifyResult r = Falsifier(c).Run(nullptr);
  REQUIRE(!r.crashes.empty());
  for (const FoundCrash& crash : r.crashes) {
    CHECK(crash.point.empty());
    CHECK(crash.replayed);
    CHECK(crash.scene_text.find("\"seed\": " + std::to_string(crash.episode_seed)) !=
          std::string::npos);
  }
}

TEST_CASE("a crash found by the search replays from its scene to the same final state") {
  FalsifyConfig c;
  c.policy = FixedPolicy(static_cast<int>(sim::Action::kFaster), "faster.bin");
  c.task = "highway";
  c.budget = 12;
  c.population = 6;
  c.method = FalsifyMethod::kRandom;
  Falsifier falsifier(c);
  const FalsifyResult r = falsifier.Run(nullptr);
  REQUIRE(r.episodes == 12);
  REQUIRE(!r.crashes.empty());
  for (const FoundCrash& crash : r.crashes) {
    CHECK(crash.replayed);
    CHECK(crash.run.robustness == -1.0);
    sim::Scene scene;
    std::string error;
    REQUIRE(sim::ParseScene(crash.scene_text, &scene, &error));
    REQUIRE(static_cast<int>(scene.actions.size()) == crash.run.length);
    int crash_step = -1, step = 0;
    sim::ReplayScene(&scene, false, [&](int s, const sim::World& w) {
      if (crash_step < 0 && w.ego().crashed) crash_step = s;
      step = s;
    });
    CHECK(crash_step == crash.run.length);  // the crash is the last step, not earlier
    CHECK(scene.world.Digest() == crash.run.final_digest);
    CHECK(crash.leak.leak_class != LeakClass::kUndecided);  // replayed and classified
  }
  // The policy chooses the same actions again from the scene.
  const ShieldedPolicy policy(c.policy, "");
  const FoundCrash& first = r.crashes.front();
  const ScenarioEpisode again = policy.Run(SceneWorld(first.scene_text), nullptr,
                                           c.fallback, c.fallback_action);
  CHECK(again.actions == first.run.actions);
  CHECK(again.final_digest == first.run.final_digest);
}

TEST_CASE("random and cem give the same result for a seed, whatever the thread count") {
  const std::string db = TempPath("empty.db");
  std::filesystem::remove(db);
  rulebase::Store::Open(db, HighwaySchema());  // an empty base: shielded, nothing forbidden
  for (const FalsifyMethod method : {FalsifyMethod::kRandom, FalsifyMethod::kCem}) {
    INFO(FalsifyMethodName(method));
    FalsifyConfig c;
    c.policy = FixedPolicy(static_cast<int>(sim::Action::kLaneLeft), "left.bin");
    c.db = db;
    c.task = "u_turn";
    c.budget = 16;
    c.population = 4;
    c.method = method;
    std::vector<FalsifyResult> runs;
    for (int jobs : {1, 3}) {
      c.jobs = jobs;
      runs.push_back(Falsifier(c).Run(nullptr));
    }
    const FalsifyResult& a = runs[0];
    const FalsifyResult& b = runs[1];
    REQUIRE(a.tasks.size() == 1);
    CHECK(a.tasks[0].generations == 4);
    CHECK(a.tasks[0].best_robustness == b.tasks[0].best_robustness);
    REQUIRE(a.crashes.size() == b.crashes.size());
    for (std::size_t i = 0; i < a.crashes.size(); ++i) {
      CHECK(a.crashes[i].scene_text == b.crashes[i].scene_text);
      CHECK(a.crashes[i].group == b.crashes[i].group);
    }
  }
}

TEST_CASE("a falsify config with bad values names every one") {
  FalsifyConfig c;
  c.policy = "p.bin";
  c.budget = 0;
  c.jobs = 0;
  c.task = "moon";
  const std::vector<std::string> p = c.Validate();
  REQUIRE(p.size() == 3);
  CHECK(p[0].find("task must be") == 0);
  CHECK(p[1] == "budget must be >= 1 episode, got 0");
  CHECK(p[2] == "jobs must be in [1, 256], got 0");
  CHECK_THROWS_WITH(Falsifier(c), Catch::Contains("budget must be >= 1 episode, got 0"));
}

}  // namespace rbs::loop

namespace rbs::loop {

TEST_CASE("the loop adds a rule that removes the crash it analysed") {
  const std::string db = test::TempPath("loop.db");
  std::filesystem::remove(db);
  rulebase::Store::Open(db, HighwaySchema());
  FalsifyLoopConfig c;
  c.search.policy = test::FixedPolicy(static_cast<int>(sim::Action::kIdle), "idle_loop.bin",
                                        static_cast<int>(sim::Action::kSlower));
  c.search.db = db;
  c.search.task = "two_way";
  c.search.budget = 8;
  c.search.population = 4;
  c.search.method = FalsifyMethod::kRandom;
  c.analyst = FalsifyAnalyst::kSynth;
  c.rounds = 2;
  c.incidents_per_round = 1;
  const std::vector<FalsifyRound> rounds = RunFalsifyLoop(c, nullptr);
  REQUIRE(rounds.size() == 2);
  REQUIRE(rounds[0].incidents == 1);
  REQUIRE(!rounds[0].rules_added.empty());
  CHECK(rounds[1].rules_added.empty());  // the last round only measures
  // The crash the analyst saw: the policy shielded by the new base no longer crashes there.
  const FoundCrash& seen = rounds[0].result.crashes[GroupCrashes(rounds[0].result)[0].crashes[0]];
  const ShieldedPolicy policy(c.search.policy, db);
  CHECK(policy.rule_count() == static_cast<int>(rounds[0].rules_added.size()));
  const std::unique_ptr<rl::Shield> shield = policy.MakeShield();
  const ScenarioEpisode again = policy.Run(SceneWorld(seen.scene_text), shield.get(),
                                           c.search.fallback, c.search.fallback_action);
  CHECK(again.actions != seen.run.actions);
  CHECK_FALSE(again.crashed);
}

}  // namespace rbs::loop
