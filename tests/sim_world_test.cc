// World: determinism, snapshots, task properties over 50 seeds, observation layout, schema.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

#include "json/json.h"
#include "sim/observation.h"
#include "sim/world.h"

using namespace rbs::sim;

namespace {

const char* kTasks[] = {"highway", "merge", "ego_merge", "intersection", "two_way", "u_turn",
                        "multi_task"};

Action RandomAction(Rng* rng, std::uint32_t valid) {
  while (true) {
    const int a = rng->UniformInt(kActionCount);
    if (valid & (1u << a)) return static_cast<Action>(a);
  }
}

struct Trace {
  std::vector<double> obs;
  std::vector<double> rewards;
  std::uint64_t digest = 0;
};

Trace Run(World w, std::uint64_t seed, int steps) {
  Trace t;
  Rng rng(seed * 31 + 1);
  w.Reset(seed);
  std::vector<double> o(kObservationSize);
  for (int i = 0; i < steps; ++i) {
    w.Observation(o);
    t.obs.insert(t.obs.end(), o.begin(), o.end());
    const StepResult r = w.Step(RandomAction(&rng, w.ValidActions()));
    t.rewards.push_back(r.reward);
    if (r.terminated || r.truncated) break;
  }
  t.digest = w.Digest();
  return t;
}

}  // namespace

TEST_CASE("determinism: same seed gives identical observations, rewards and digest") {
  for (const char* task : kTasks) {
    const World w = World::Create(task, std::nullopt).value();
    for (std::uint64_t seed : {0ull, 1ull, 12345ull}) {
      INFO(task << " seed " << seed);
      const Trace a = Run(w, seed, 30), b = Run(w, seed, 30);
      CHECK(a.obs == b.obs);
      CHECK(a.rewards == b.rewards);
      CHECK(a.digest == b.digest);
    }
    INFO(task);
    CHECK(Run(w, 1, 5).digest != Run(w, 2, 5).digest);
  }
}

TEST_CASE("snapshot = copy: step, restore, step gives the same digest") {
  for (const char* task : kTasks) {
    World w = World::Create(task, std::nullopt).value();
    w.Reset(99);
    w.Step(Action::kIdle);
    const World snapshot = w;
    const std::uint64_t before = w.Digest();
    const StepResult a = w.Step(Action::kFaster);
    const std::uint64_t after = w.Digest();
    w = snapshot;
    INFO(task);
    CHECK(w.Digest() == before);
    const StepResult b = w.Step(Action::kFaster);
    CHECK(w.Digest() == after);
    CHECK(a.reward == b.reward);
    CHECK(a.crashed == b.crashed);
  }
}

TEST_CASE("multi_task draws every task, uniformly enough") {
  World w = World::Create("multi_task", std::nullopt).value();
  int count[kTaskCount] = {};
  for (std::uint64_t seed = 0; seed < 600; ++seed) {
    w.Reset(seed);
    ++count[static_cast<int>(w.task())];
  }
  for (int c : count) {
    CHECK(c > 60);
    CHECK(c < 140);
  }
}

TEST_CASE("properties over 50 seeds per task: finite states, IDM bounds, observation layout") {
  const std::vector<Feature>& schema = FeatureSchema();
  for (int t = 0; t < kTaskCount; ++t) {
    const TaskId task = static_cast<TaskId>(t);
    World w(task, DefaultConfig(task));
    for (std::uint64_t seed = 0; seed < 50; ++seed) {
      Rng rng(seed + 1000);
      w.Reset(seed);
      std::vector<double> o(kObservationSize);
      for (int step = 0; step < 60; ++step) {
        w.Observation(o);
        INFO(TaskName(task) << " seed " << seed << " step " << step);
        bool ok = true;
        for (int i = 0; i < kObservationSize; ++i) {
          ok &= std::isfinite(o[i]) && o[i] >= schema[i].lo && o[i] <= schema[i].hi;
          if (schema[i].is_bool) ok &= (o[i] == 0.0 || o[i] == 1.0);
        }
        REQUIRE(ok);
        CHECK(o[0] == 1.0);
        // Present rows first, then zero rows; sorted by |longitudinal distance|.
        bool seen_empty = false;
        for (int r = 0; r < kObservedVehicles; ++r) {
          const double* row = &o[7 * (r + 1)];
          if (row[0] == 0.0) {
            seen_empty = true;
            for (int k = 0; k < 7; ++k) CHECK(row[k] == 0.0);
          } else {
            CHECK_FALSE(seen_empty);
            CHECK(std::hypot(row[1], row[2]) < kPerceptionDistance);
          }
        }
        CHECK(o[82 + t] == 1.0);
        for (const Vehicle& v : w.road().vehicles()) {
          REQUIRE(std::isfinite(v.position.x));
          REQUIRE(std::isfinite(v.position.y));
          REQUIRE(std::isfinite(v.speed));
          REQUIRE(std::isfinite(v.heading));
          if (v.kind == VehicleKind::kIdm && !v.crashed) {
            CHECK(v.acceleration >= -6.0);
            CHECK(v.acceleration <= 6.0);
          }
        }
        const StepResult r = w.Step(RandomAction(&rng, w.ValidActions()));
        REQUIRE(std::isfinite(r.reward));
        if (r.crashed) CHECK(r.terminated);
        if (r.terminated || r.truncated) break;
      }
    }
  }
}

TEST_CASE("observation: relative frame and ordering by |lane distance| on a known scene") {
  Config c = DefaultConfig(TaskId::kMerge);
  c.randomize = false;
  World w(TaskId::kMerge, c);
  w.Reset(0);
  std::vector<double> o(kObservationSize);
  w.Observation(o);
  // Ego at (30, 4); traffic at s = 90 (lane 0), 70 (lane 1), 5 (lane 0), merger (110, 14.5).
  CHECK(o[1] == 30.0);
  CHECK(o[2] == 4.0);
  CHECK(o[3] == 30.0);
  const double expected_dx[4] = {-25, 40, 60, 80};  // |dx| = 25, 40, 60, 80
  for (int r = 0; r < 4; ++r) {
    CHECK(o[7 * (r + 1)] == 1.0);
    CHECK(o[7 * (r + 1) + 1] == Approx(expected_dx[r]));
  }
  CHECK(o[7 * 1 + 3] == Approx(31.5 - 30));  // relative vx of the car at s = 5
  CHECK(o[7 * 5] == 0.0);
  CHECK(o[77] == 0.0);  // the obstacle at (310, 8) is 280 m away
  CHECK(o[80] == 1.0);  // lane 1 of 2: a lane on the left
  CHECK(o[81] == 0.0);
  CHECK(o[82 + 1] == 1.0);
}

TEST_CASE("valid actions: the intersection has no lane changes, other tasks have all five") {
  for (int t = 0; t < kTaskCount; ++t) {
    const TaskId task = static_cast<TaskId>(t);
    World w(task, DefaultConfig(task));
    w.Reset(0);
    CHECK(w.ValidActions() == (task == TaskId::kIntersection ? 0b11010u : 0b11111u));
  }
}

TEST_CASE("FeatureSchema matches examples/schemas/highway.json in names, types and ranges") {
  std::ifstream in(std::string(RBS_SOURCE_DIR) + "/examples/schemas/highway.json");
  REQUIRE(in);
  std::stringstream ss;
  ss << in.rdbuf();
  std::string error;
  const std::optional<rbs::json::Json> doc = rbs::json::Parse(ss.str(), &error);
  REQUIRE(doc);
  const rbs::json::Json* features = rbs::json::Find(*doc, "features");
  REQUIRE(features != nullptr);
  const std::vector<Feature>& schema = FeatureSchema();
  REQUIRE(features->size() == schema.size());
  for (size_t i = 0; i < schema.size(); ++i) {
    const rbs::json::Json& f = (*features)[i];
    INFO(schema[i].name);
    CHECK(f.at("name").get<std::string>() == schema[i].name);
    CHECK(f.at("group").get<std::string>() == schema[i].group);
    CHECK(f.at("type").get<std::string>() == (schema[i].is_bool ? "bool" : "real"));
    CHECK(f.at("lo").get<double>() == schema[i].lo);
    CHECK(f.at("hi").get<double>() == schema[i].hi);
    CHECK(f.at("unit").get<std::string>() == schema[i].unit);
    CHECK(f.at("doc").get<std::string>() == schema[i].doc);
  }
}

TEST_CASE("configs: highway-v0-like and highway-fast-v0-like by highway-env's keys") {
  World v0(TaskId::kHighway, HighwayV0Config());
  v0.Reset(3);
  CHECK(v0.road().vehicles().size() == 51);
  CHECK(v0.road().network().LaneCount() == 4);
  World fast(TaskId::kHighway, HighwayFastV0Config());
  fast.Reset(3);
  CHECK(fast.road().vehicles().size() == 21);
  CHECK(fast.road().network().LaneCount() == 3);
  // The ego is placed first (x ~ 150 m with 3 lanes, spacing 1.5), all traffic ahead.
  const double ego_x = fast.ego().position.x;
  CHECK(ego_x > 120);
  CHECK(ego_x < 190);
  for (size_t i = 1; i < fast.road().vehicles().size(); ++i) {
    CHECK(fast.road().vehicle(static_cast<int>(i)).position.x > ego_x);
  }
  Config c = DefaultConfig(TaskId::kHighway);
  CHECK(SetConfigText(&c, "lanes_count", "4").empty());
  CHECK(c.lanes_count == 4);
  CHECK(SetConfigText(&c, "target_speeds", "[20, 25, 30]").empty());
  CHECK(c.target_speeds.size() == 3);
  CHECK(SetConfigText(&c, "lanes", "4") .rfind("unknown config key \"lanes\"", 0) == 0);
  CHECK(SetConfigText(&c, "duration", "\"long\"") == "duration must be a number, got \"long\"");
  c.duration = -1;
  std::string error;
  CHECK_FALSE(World::Create("highway", c, &error).has_value());
  CHECK(error == "duration must be > 0, got -1");
  CHECK_FALSE(World::Create("roundabout", std::nullopt, &error).has_value());
  CHECK(error.rfind("unknown task \"roundabout\"", 0) == 0);
}

TEST_CASE("every task terminates or truncates with a random policy; crashes are terminal") {
  for (int t = 0; t < kTaskCount; ++t) {
    const TaskId task = static_cast<TaskId>(t);
    World w(task, DefaultConfig(task));
    Rng rng(5);
    int crashes = 0, episodes = 0;
    for (std::uint64_t seed = 0; seed < 20; ++seed) {
      w.Reset(seed);
      for (int step = 0; step < 1000; ++step) {
        const StepResult r = w.Step(RandomAction(&rng, w.ValidActions()));
        if (r.terminated || r.truncated) {
          crashes += r.crashed;
          ++episodes;
          break;
        }
      }
    }
    INFO(TaskName(task));
    CHECK(episodes == 20);
    CHECK(crashes > 0);  // random driving crashes in every task
  }
}
