// Scene files and traces (scene-format.md), episode re-simulation, vectorized stepping, SVG.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <sstream>

#include "sim/render.h"
#include "sim/scene.h"
#include "sim/vector_world.h"

using namespace rbs::sim;

namespace {

const char* kExample = R"({
  "scenario": "straight",
  "config": {"lanes_count": 2, "simulation_frequency": 15, "policy_frequency": 1},
  "vehicles": [
    {"role": "ego", "lane": ["0", "1", 0], "s": 0.0, "speed": 20.0,
     "heading": null, "target_speeds": [20, 25, 30]},
    {"role": "idm", "lane": ["0", "1", 1], "s": 40.0, "speed": 25.0,
     "target_speed": 25.0, "delta": 4.0, "timer": 0.0, "enable_lane_change": true},
    {"role": "obstacle", "lane": ["0", "1", 0], "s": 200.0}
  ],
  "actions": ["IDLE", "LANE_RIGHT", "FASTER", "IDLE"]
})";

std::string Error(const std::string& text) {
  Scene s;
  std::string error;
  CHECK_FALSE(ParseScene(text, &s, &error));
  return error;
}

std::vector<std::string> Lines(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  std::string line;
  while (std::getline(in, line)) out.push_back(line);
  return out;
}

}  // namespace

TEST_CASE("scene: the example of scene-format.md parses, replays and traces") {
  Scene scene;
  std::string error;
  REQUIRE(ParseScene(kExample, &scene, &error));
  CHECK(scene.vehicles.size() == 3);
  CHECK(scene.actions.size() == 4);
  std::string csv = TraceHeader();
  ReplayScene(&scene, false, [&](int step, const World& w) { csv += TraceRows(scene, step, w); });
  const std::vector<std::string> lines = Lines(csv);
  REQUIRE(lines.size() == 1 + 5 * 3);
  CHECK(lines[0] == "step,index,role,x,y,heading,speed,lane_from,lane_to,lane_id,crashed");
  CHECK(lines[1] == "0,0,ego,0.000000,0.000000,0.000000,20.000000,0,1,0,0");
  CHECK(lines[2] == "0,1,idm,40.000000,4.000000,0.000000,25.000000,0,1,1,0");
  CHECK(lines[3] == "0,2,obstacle,200.000000,0.000000,0.000000,0.000000,0,1,0,0");
  CHECK(lines[4].rfind("1,0,ego,20.000000,0.000000,", 0) == 0);
  // After LANE_RIGHT (step 2) and FASTER (step 3) the ego is heading for lane 1 and 25 m/s.
  const Vehicle& ego = scene.world.ego();
  CHECK(ego.target_lane_index.id == 1);
  CHECK(ego.target_speed == 25.0);
}

TEST_CASE("scene: --frames writes one block per simulation frame") {
  Scene scene;
  std::string error;
  REQUIRE(ParseScene(kExample, &scene, &error));
  int blocks = 0;
  ReplayScene(&scene, true, [&](int, const World&) { ++blocks; });
  CHECK(blocks == 1 + 4 * 15);
}

TEST_CASE("scene: IDM stopping before an obstacle, as a scene (x 70.298, v -0.318 at 10 s)") {
  const char* text = R"({"scenario": "straight", "config": {"lanes_count": 1},
    "vehicles": [
      {"role": "ego", "lane": ["0", "1", 0], "s": 1000, "speed": 20, "target_speeds": [20, 25]},
      {"role": "idm", "lane": ["0", "1", 0], "s": 0, "speed": 20},
      {"role": "obstacle", "lane": ["0", "1", 0], "s": 80}],
    "actions": ["IDLE", "IDLE", "IDLE", "IDLE", "IDLE", "IDLE", "IDLE", "IDLE", "IDLE", "IDLE"]})";
  Scene scene;
  std::string error;
  REQUIRE(ParseScene(text, &scene, &error));
  ReplayScene(&scene, false, [](int, const World&) {});
  const Vehicle& v = scene.world.road().vehicle(1);
  CHECK(v.position.x == Approx(70.298).margin(1e-3));
  CHECK(v.speed == Approx(-0.318).margin(1e-3));
  CHECK_FALSE(v.crashed);
}

TEST_CASE("scene: the merge golden trace from a scene file") {
  char buf[2048];
  auto timer = [](double x, double y) { return PyMod((x + y) * kPi, 1.0); };
  std::snprintf(buf, sizeof buf, R"({"scenario": "merge",
    "vehicles": [
      {"role": "ego", "lane": ["a", "b", 1], "s": 30, "speed": 30, "target_speeds": [20, 25, 30]},
      {"role": "idm", "lane": ["a", "b", 0], "s": 90, "speed": 29, "timer": %.17g},
      {"role": "idm", "lane": ["a", "b", 1], "s": 70, "speed": 31, "timer": %.17g},
      {"role": "idm", "lane": ["a", "b", 0], "s": 5, "speed": 31.5, "timer": %.17g},
      {"role": "idm", "lane": ["j", "k", 0], "s": 110, "speed": 20, "target_speed": 30,
       "timer": %.17g},
      {"role": "obstacle", "lane": ["b", "c", 2], "s": 80}],
    "actions": ["IDLE", "IDLE", "IDLE", "IDLE", "IDLE", "IDLE", "IDLE", "IDLE", "IDLE"]})",
                timer(90, 0), timer(70, 4), timer(5, 0), timer(110, 14.5));
  Scene scene;
  std::string error;
  REQUIRE(ParseScene(buf, &scene, &error));
  ReplayScene(&scene, false, [](int, const World&) {});
  const Vehicle& m = scene.world.road().vehicle(4);
  CHECK(m.position.x == Approx(294.83).margin(0.01));
  CHECK(m.position.y == Approx(8.00).margin(0.01));
  CHECK(m.speed == Approx(5.51).margin(0.01));
}

TEST_CASE("scene errors name the JSON path, the problem and what is allowed") {
  const std::string base = R"({"scenario": "straight", "vehicles": [VEHICLES], "actions": [ACTIONS]})";
  auto scene = [&](const std::string& vehicles, const std::string& actions = "\"IDLE\"") {
    std::string s = base;
    s.replace(s.find("VEHICLES"), 8, vehicles);
    s.replace(s.find("ACTIONS"), 7, actions);
    return s;
  };
  const std::string ego = R"({"role": "ego", "lane": ["0", "1", 0], "s": 0, "speed": 20})";
  CHECK(Error("{\"scenario\": ").rfind("line 1, column 14: ", 0) == 0);
  CHECK(Error(scene(R"({"role": "ego", "lane": ["0", "1", 0], "speed": "fast"})")) ==
        "$.vehicles[0].speed: must be a number, got a string");
  CHECK(Error(scene(R"({"role": "ego", "lane": ["0", "1", 0], "spede": 3})"))
            .rfind("$.vehicles[0].spede: unknown key (known: role, lane,", 0) == 0);
  CHECK(Error(scene(R"({"role": "ego", "lane": ["a", "b", 0], "speed": 20})")) ==
        "$.vehicles[0].lane: unknown lane [\"a\", \"b\", 0] on scenario straight");
  CHECK(Error(scene(ego + "," + ego)) ==
        "$.vehicles[1].role: a second \"ego\" (exactly one vehicle must be the ego)");
  CHECK(Error(scene(R"({"role": "idm", "lane": ["0", "1", 0], "speed": 20})")) ==
        "$.vehicles: no vehicle has role \"ego\" (exactly one must)");
  CHECK(Error(scene(ego, "\"IDLE\", \"JUMP\"")) ==
        "$.actions[1]: must be LANE_LEFT, IDLE, LANE_RIGHT, FASTER or SLOWER");
  CHECK(Error(R"({"scenario": "straight", "config": {"lanes": 2}, "vehicles": []})")
            .rfind("$.config.lanes: unknown config key \"lanes\"", 0) == 0);
  CHECK(Error(R"({"scenario": "moon", "vehicles": []})").rfind("$.scenario: must be one of", 0) ==
        0);
  CHECK(Error(R"({"scenario": "straight", "extra": 1, "vehicles": []})")
            .rfind("$.extra: unknown key", 0) == 0);
  CHECK(Error(R"({"scenario": "straight", "config": {"duration": -1}, "vehicles": []})") ==
        "$.config: duration must be > 0, got -1");
  // Found by fuzz/scene_fuzz: names from the file (keys, lane and node names) were echoed raw,
  // so a key with a newline broke the one-line message. A key that is not a plain name is
  // shown as a JSON string in the path; names are quoted as JSON strings.
  CHECK(Error(scene(R"({"role": "ego", "lane": ["0", "1", 0], "s\n": 0, "speed": 20})"))
            .rfind("$.vehicles[0][\"s\\n\"]: unknown key (known: role, lane,", 0) == 0);
  CHECK(Error(R"({"scenario": "straight", "config": {"a b": 2}, "vehicles": []})")
            .rfind("$.config[\"a b\"]: unknown config key \"a b\" (known: ", 0) == 0);
  CHECK(Error(scene(R"({"role": "ego", "lane": ["a\tb", "1", 0], "speed": 20})")) ==
        "$.vehicles[0].lane: unknown lane [\"a\\tb\", \"1\", 0] on scenario straight");
  CHECK(Error(R"({"scenario": "intersection", "config": {"destination": "o\n9"}, "vehicles": []})") ==
        "$.config: destination must be \"o1\", \"o2\" or \"o3\", got \"o\\n9\"");
  // Found by fuzzing the scene reader: a huge lane id was cast to int (undefined behaviour), and
  // huge or infinite numbers went into the dynamics (a 1e300 speed made trace rows longer than
  // their buffer, cut without their newline). Numbers are finite and within 1e9 now.
  CHECK(Error(scene(R"({"role": "ego", "lane": ["0", "1", 1e10], "speed": 20})")) ==
        "$.vehicles[0].lane: unknown lane [\"0\", \"1\", 1e+10] on scenario straight");
  CHECK(Error(scene(R"({"role": "ego", "lane": ["0", "1", -3e9], "speed": 20})")) ==
        "$.vehicles[0].lane: unknown lane [\"0\", \"1\", -3e+09] on scenario straight");
  CHECK(Error(scene(R"({"role": "ego", "lane": ["0", "1", 0], "s": 1e300, "speed": 20})")) ==
        "$.vehicles[0].s: must be a finite number in [-1e9, 1e9], got 1e+300");
  CHECK(Error(scene(R"({"role": "ego", "lane": ["0", "1", 0], "speed": -2e9})")) ==
        "$.vehicles[0].speed: must be a finite number in [-1e9, 1e9], got -2000000000");
  CHECK(Error(R"({"scenario": "straight", "vehicles": [], "config": {"duration": 1e400}})") ==
        "line 1, column 65: number 1e400 is out of range (beyond +-1.8e308)");
  // Issue 28: positions off the lane or outside the observation's ranges, and speeds the
  // dynamics never produce (a reversing vehicle breaks the forward invariant), are refused.
  CHECK(Error(scene(R"({"role": "ego", "lane": ["0", "1", 0], "s": 1e9, "speed": 20})"))
            .rfind("$.vehicles[0].s: must be on the lane, in [0, ", 0) == 0);
  CHECK(Error(scene(R"({"role": "ego", "lane": ["0", "1", 0], "s": -5, "speed": 20})"))
            .find("m, got -5") != std::string::npos);
  CHECK(Error(scene(R"({"role": "obstacle", "lane": ["0", "1", 0], "s": -1})"))
            .rfind("$.vehicles[0].s: must be on the lane", 0) == 0);
  CHECK(Error(scene(R"({"role": "ego", "lane": ["0", "1", 0], "speed": -3})")) ==
        "$.vehicles[0].speed: must be in [0, 40] m/s, got -3");
  CHECK(Error(scene(R"({"role": "ego", "lane": ["0", "1", 0], "speed": 41})")) ==
        "$.vehicles[0].speed: must be in [0, 40] m/s, got 41");
  CHECK(Error(R"({"scenario": "straight", "config": {"ego_spacing": 1e300}, "vehicles": []})") ==
        "$.config: ego_spacing must be in (0, 10], got 1e+300");
  CHECK(Error(R"({"scenario": "straight", "config": {"vehicles_density": 1e-9}, "vehicles": []})") ==
        "$.config: vehicles_density must be in [0.05, 20], got 1e-09");
  for (const std::string& text :
       {scene(R"({"role": "ego", "lane": ["0", "1", 0], "s\n": 0, "speed": 20})"),
        std::string(R"({"scenario": "straight", "config": {"x\ny": 1}, "vehicles": []})")}) {
    CHECK(Error(text).find('\n') == std::string::npos);
  }
}

TEST_CASE("episode re-simulation from (task, seed, actions) confirms a crash") {
  World w = World::Create("highway", std::nullopt).value();
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    w.Reset(seed);
    Rng rng(seed);
    std::vector<Action> actions;
    StepResult r;
    do {
      actions.push_back(static_cast<Action>(rng.UniformInt(kActionCount)));
      r = w.Step(actions.back());
    } while (!r.terminated && !r.truncated);
    const EpisodeReplay replay = ReplayEpisode(World::Create("highway", std::nullopt).value(),
                                               seed, actions);
    INFO("seed " << seed);
    CHECK(replay.crashed == r.crashed);
    if (r.crashed) CHECK(replay.crash_step == static_cast<int>(actions.size()));
    CHECK(replay.final_digest == w.Digest());
  }
}

TEST_CASE("vector world: results do not depend on the thread count; auto-reset") {
  const World proto = World::Create("multi_task", std::nullopt).value();
  const int n = 6;
  std::vector<double> obs1(n * kObservationSize), obs2(n * kObservationSize);
  std::vector<StepResult> res1(n), res2(n);
  VectorWorld one(proto, n, 100, 1), two(proto, n, 100, 2);
  one.Reset(obs1);
  two.Reset(obs2);
  CHECK(obs1 == obs2);
  Rng rng(1);
  int ended = 0;
  for (int step = 0; step < 60; ++step) {
    std::vector<Action> actions(n);
    for (int i = 0; i < n; ++i) {
      do {
        actions[i] = static_cast<Action>(rng.UniformInt(kActionCount));
      } while (!(one.world(i).ValidActions() & (1u << static_cast<int>(actions[i]))));
    }
    one.Step(actions, res1, obs1);
    two.Step(actions, res2, obs2);
    REQUIRE(obs1 == obs2);
    for (int i = 0; i < n; ++i) {
      CHECK(res1[i].reward == res2[i].reward);
      ended += res1[i].terminated || res1[i].truncated;
      CHECK(one.world(i).Digest() == two.world(i).Digest());
    }
  }
  CHECK(ended > 0);
}

TEST_CASE("render: an SVG with lanes, every vehicle, the ego highlighted and crashes marked") {
  World w = World::Create("merge", std::nullopt).value();
  w.Reset(2);
  const std::string svg = RenderSvg(w);
  CHECK(svg.rfind("<svg xmlns=\"http://www.w3.org/2000/svg\"", 0) == 0);
  CHECK(svg.find("<polyline") != std::string::npos);
  CHECK(svg.find("#2f7de1") != std::string::npos);  // the ego
  CHECK(svg.find("CRASHED") == std::string::npos);
  std::vector<World> frames = {w};
  StepResult r;
  do {
    r = w.Step(Action::kFaster);
    frames.push_back(w);
  } while (!r.terminated && !r.truncated);
  const std::string strip = RenderEpisodeSvg(frames);
  size_t groups = 0;
  for (size_t p = strip.find("<g transform"); p != std::string::npos;
       p = strip.find("<g transform", p + 1)) {
    ++groups;
  }
  CHECK(groups == frames.size());
  if (r.crashed) {
    CHECK(strip.find("CRASHED") != std::string::npos);
    CHECK(strip.find("#e03030") != std::string::npos);
  }
}

TEST_CASE("render: an observation draws the ego, each present vehicle and the obstacle") {
  World w = World::Create("highway", std::nullopt).value();
  w.Reset(5);
  std::vector<double> obs(kObservationSize);
  w.Observation(obs);
  auto count = [](const std::string& text, const std::string& what) {
    size_t n = 0;
    for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
    return n;
  };
  int present = 0;
  for (int i = 0; i < 10; ++i) present += obs[7 * (1 + i)] > 0.5;
  REQUIRE(present > 0);
  const std::string svg = RenderObservationSvg(obs);
  CHECK(svg.rfind("<svg xmlns=\"http://www.w3.org/2000/svg\"", 0) == 0);
  CHECK(count(svg, "<polygon") == static_cast<size_t>(1 + present));  // no obstacle on highway
  CHECK(count(svg, "#2f7de1") == 1);                                    // the ego, once
  obs[77] = 1;  // an obstacle 20 m ahead
  obs[78] = 20;
  CHECK(count(RenderObservationSvg(obs), "<polygon") == static_cast<size_t>(2 + present));
}

TEST_CASE("intersection regulation: the lower-priority vehicle yields, the ego never does") {
  const char* text = R"({"scenario": "intersection",
    "vehicles": [
      {"role": "ego", "lane": ["o2", "ir2", 0], "s": 0, "speed": 0, "target_speeds": [0, 4.5, 9]},
      {"role": "idm", "lane": ["o0", "ir0", 0], "s": 88, "speed": 8, "route": ["o0", "ir0", "il2", "o2"]},
      {"role": "idm", "lane": ["o1", "ir1", 0], "s": 88, "speed": 8, "route": ["o1", "ir1", "il3", "o3"]}],
    "actions": ["IDLE", "IDLE"]})";
  Scene scene;
  std::string error;
  REQUIRE(ParseScene(text, &scene, &error));
  bool vertical_yielded = false, horizontal_yielded = false;
  ReplayScene(&scene, true, [&](int, const World& w) {
    vertical_yielded |= w.road().vehicle(1).is_yielding;    // corner 0: priority 1
    horizontal_yielded |= w.road().vehicle(2).is_yielding;  // corner 1: priority 3
    CHECK_FALSE(w.road().vehicle(0).is_yielding);
  });
  CHECK(vertical_yielded);
  CHECK_FALSE(horizontal_yielded);
  CHECK(scene.world.road().vehicle(1).speed < 8.0);  // it brakes for the crossing traffic
}

namespace {

// u-turn road: a fast IDM 20 m behind a slow one in lane 0 of a -> b, lane 1 free; the ego far
// away on c -> d. `route` is spliced into the fast IDM's entry.
std::string UTurnOvertake(const std::string& route) {
  return std::string(R"({"scenario": "u_turn",
    "vehicles": [
      {"role": "ego", "lane": ["c", "d", 1], "s": 100, "speed": 5, "target_speeds": [0, 5, 10]},
      {"role": "idm", "lane": ["a", "b", 0], "s": 5, "speed": 25, "target_speed": 25)") +
         route + R"(},
      {"role": "idm", "lane": ["a", "b", 0], "s": 30, "speed": 10, "target_speed": 10,
       "enable_lane_change": false}],
    "actions": ["IDLE", "IDLE", "IDLE", "IDLE"]})";
}

// The fast IDM's lane id after each policy step.
std::vector<int> FastIdmLanes(const std::string& text, Scene* scene) {
  std::string error;
  REQUIRE(ParseScene(text, scene, &error));
  std::vector<int> lanes;
  ReplayScene(scene, false, [&](int, const World& w) {
    lanes.push_back(w.road().vehicle(1).lane_index.id);
  });
  return lanes;
}

}  // namespace

TEST_CASE("scene route: the first hop is the vehicle's own lane, so MOBIL keeps it in lane") {
  // Without a route MOBIL overtakes the slow vehicle through lane 1.
  Scene free_scene;
  const std::vector<int> free_lanes = FastIdmLanes(UTurnOvertake(""), &free_scene);
  CHECK(free_lanes.front() == 0);
  CHECK(free_scene.world.road().vehicle(1).target_lane_index.id == 1);
  CHECK(free_lanes.back() == 1);
  // With a route the first hop is ("a", "b", 0), as plan_route_to builds it: behavior.py's
  // "planned route for a specific lane" branch refuses the change and it brakes in lane 0.
  Scene routed;
  const std::vector<int> routed_lanes =
      FastIdmLanes(UTurnOvertake(R"(, "route": ["a", "b", "c", "d"])"), &routed);
  for (int id : routed_lanes) CHECK(id == 0);
  const Vehicle& v = routed.world.road().vehicle(1);
  CHECK(v.target_lane_index.id == 0);
  CHECK(v.speed < 20.0);
  REQUIRE(v.route.size() == 3);
  CHECK(v.route[0] == v.lane_index);
  CHECK(v.route[0].id == 0);
  CHECK(v.route[1].id == -1);
  CHECK(v.route[2].id == -1);
  // A route must start on the vehicle's own road.
  Scene bad;
  std::string error;
  CHECK_FALSE(ParseScene(UTurnOvertake(R"(, "route": ["b", "c", "d"])"), &bad, &error));
  CHECK(error == "$.vehicles[1].route: must start with the road of the vehicle's lane \"a\", "
                 "\"b\", got \"b\", \"c\"");
}

TEST_CASE("highway-fast-v0-like traffic does not collide with itself; the ego always checks") {
  World w(TaskId::kHighway, HighwayFastV0Config());
  w.Reset(1);
  for (size_t i = 0; i < w.road().vehicles().size(); ++i) {
    const Vehicle& v = w.road().vehicle(static_cast<int>(i));
    CHECK(v.check_collisions == (v.kind == VehicleKind::kEgo));
  }
  World v0(TaskId::kHighway, HighwayV0Config());
  v0.Reset(1);
  for (const Vehicle& v : v0.road().vehicles()) CHECK(v.check_collisions);
}

TEST_CASE("trace comparison: agreement within tolerance, the first difference otherwise") {
  Scene scene;
  std::string error;
  REQUIRE(ParseScene(kExample, &scene, &error));
  std::string csv = TraceHeader();
  ReplayScene(&scene, false, [&](int step, const World& w) { csv += TraceRows(scene, step, w); });
  CHECK(CompareTraces(csv, csv) == "");
  std::string shifted = csv;
  const size_t p = shifted.find("\n1,0,ego,20.000000,");
  REQUIRE(p != std::string::npos);
  shifted.replace(p + 9, 9, "20.005000");
  CHECK(CompareTraces(shifted, csv) == "");
  shifted.replace(p + 9, 9, "20.050000");
  CHECK(CompareTraces(shifted, csv) == "row 4 (step 1, index 0): x 20.000000 vs expected 20.050000");
  std::string relabeled = csv;
  const size_t q = relabeled.find(",0,1,1,0\n");
  relabeled.replace(q, 9, ",0,1,0,0\n");
  CHECK(CompareTraces(relabeled, csv).find("lane_id 1 vs expected 0") != std::string::npos);
  CHECK(CompareTraces(csv + "9,9,ego,0,0,0,0,0,1,0,0\n", csv).rfind("row count", 0) == 0);
}
