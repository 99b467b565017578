// World: episodes, policy steps, rewards and termination (highway_env/envs/*.py at v1.5 with
// the paper authors' task variants).
#include "sim/world.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace rbs::sim {
namespace {

std::string_view Scenario(TaskId t) { return TaskName(t); }

}  // namespace

std::optional<World> World::Create(std::string_view task, const std::optional<Config>& config,
                                   std::string* error) {
  auto fail = [&](const std::string& msg) -> std::optional<World> {
    if (error != nullptr) *error = msg;
    return std::nullopt;
  };
  if (task == "multi_task") {
    World w;
    w.multi_ = true;
    for (int t = 0; t < kTaskCount; ++t) {
      const TaskId id = static_cast<TaskId>(t);
      w.configs_[t] = DefaultConfig(id);
      w.networks_[t] = MakeNetwork(Scenario(id), w.configs_[t].lanes_count);
    }
    w.task_ = TaskId::kHighway;
    w.road_ = Road(w.networks_[0], ScenarioIdm("highway"), false);
    return w;
  }
  const std::optional<TaskId> id = ParseTask(task);
  if (!id) {
    return fail("unknown task \"" + std::string(task) +
                "\" (known: highway, merge, ego_merge, intersection, two_way, u_turn, "
                "multi_task)");
  }
  const Config c = config.value_or(DefaultConfig(*id));
  const std::vector<std::string> problems = c.Validate();
  if (!problems.empty()) {
    std::string all;
    for (const std::string& p : problems) all += (all.empty() ? "" : "; ") + p;
    return fail(all);
  }
  return World(*id, c);
}

World::World(TaskId task, const Config& config) : task_(task) {
  const int t = static_cast<int>(task);
  for (int k = 0; k < kTaskCount; ++k) configs_[k] = DefaultConfig(static_cast<TaskId>(k));
  configs_[t] = config;
  networks_[t] = MakeNetwork(Scenario(task), config.lanes_count);
  road_ = Road(networks_[t], ScenarioIdm(Scenario(task)), task == TaskId::kIntersection);
}

TargetSpeeds World::EgoSpeeds(const Config& c) const {
  TargetSpeeds ts;
  ts.count = static_cast<int>(c.target_speeds.size());
  for (int i = 0; i < ts.count; ++i) ts.values[i] = c.target_speeds[i];
  return ts;
}

void World::Reset(std::uint64_t seed) {
  Rng rng(seed);
  if (multi_) task_ = static_cast<TaskId>(rng.UniformInt(kTaskCount));
  Build(task_, &rng);
  steps_ = 0;
  pending_spawn_ = false;
  scene_ = false;
}

void World::Build(TaskId task, Rng* rng) {
  const int t = static_cast<int>(task);
  const Config& c = configs_[t];
  road_ = Road(networks_[t], ScenarioIdm(Scenario(task)), task == TaskId::kIntersection);
  road_.rng() = *rng;
  switch (task) {
    case TaskId::kHighway: MakeHighway(c); break;
    case TaskId::kMerge: MakeMerge(c, false); break;
    case TaskId::kEgoMerge: MakeMerge(c, true); break;
    case TaskId::kIntersection: MakeIntersection(c); break;
    case TaskId::kTwoWay: MakeTwoWay(c); break;
    case TaskId::kUTurn: MakeUTurn(c); break;
  }
  FindEgo();
}

void World::FindEgo() {
  ego_ = 0;
  for (int i = 0; i < static_cast<int>(road_.vehicles().size()); ++i) {
    if (road_.vehicle(i).kind == VehicleKind::kEgo) ego_ = i;
  }
}

void World::LoadScene(Road road) {
  road_ = std::move(road);
  steps_ = 0;
  pending_spawn_ = false;
  scene_ = true;
  FindEgo();
}

// HighwayEnv._create_vehicles (v1.5).
void World::MakeHighway(const Config& c) {
  Rng& rng = road_.rng();
  Vehicle ego = road_.CreateRandom(VehicleKind::kEgo, 25.0, c.initial_lane_id, c.ego_spacing);
  road_.InitMdp(&ego, EgoSpeeds(c));
  road_.AddVehicle(ego);
  double density = c.vehicles_density;
  if (c.randomize) density *= rng.Uniform(0.75, 1.25);
  for (int k = 0; k < c.vehicles_count; ++k) {
    Vehicle v = road_.CreateRandom(VehicleKind::kIdm, -1.0, -1, 1.0 / density);
    v.delta = rng.Uniform(3.5, 4.5);  // randomize_behavior
    v.check_collisions = c.other_vehicles_check_collisions;
    road_.AddVehicle(v);
  }
}

// MergeEnv._make_vehicles (v1.5; randomized as v1.9+) and the authors' EgoMerge variant.
void World::MakeMerge(const Config& c, bool ego_on_ramp) {
  Rng& rng = road_.rng();
  const RoadNetwork& net = road_.network();
  const int a = net.Node("a"), b = net.Node("b"), j = net.Node("j"), k = net.Node("k");
  auto jitter_s = [&](double s) { return c.randomize ? s + rng.Uniform(-5, 5) : s; };
  auto jitter_v = [&](double v) { return c.randomize ? v + rng.Uniform(-1, 1) : v; };
  auto add_idm = [&](LaneIndex lane, double s, double v, double target) {
    Vehicle x = road_.MakeVehicle(VehicleKind::kIdm, net.GetLane(lane).Position(s, 0), 0.0, v);
    if (target > 0) x.target_speed = target;
    if (c.randomize) x.delta = rng.Uniform(3.5, 4.5);
    road_.AddVehicle(x);
  };
  if (!ego_on_ramp) {
    Vehicle ego =
        road_.MakeVehicle(VehicleKind::kEgo, net.GetLane({a, b, 1}).Position(30, 0), 0.0, 30.0);
    road_.InitMdp(&ego, EgoSpeeds(c));
    road_.AddVehicle(ego);
    const double traffic[3][2] = {{90, 29}, {70, 31}, {5, 31.5}};
    const int fixed_lane[3] = {0, 1, 0};
    for (int i = 0; i < 3; ++i) {
      const int lane = c.randomize ? rng.UniformInt(2) : fixed_lane[i];
      const double s = jitter_s(traffic[i][0]);
      add_idm({a, b, lane}, s, jitter_v(traffic[i][1]), -1);
    }
    add_idm({j, k, 0}, 110, 20, 30);
  } else {
    const double s_ego = jitter_s(110), v_ego = jitter_v(30);
    Vehicle ego = road_.MakeVehicle(VehicleKind::kEgo, net.GetLane({j, k, 0}).Position(s_ego, 0),
                                    0.0, v_ego);
    road_.InitMdp(&ego, EgoSpeeds(c));
    road_.AddVehicle(ego);
    const double traffic[4][3] = {{0, 90, 29}, {1, 70, 31}, {0, 5, 31.5}, {1, 30, 20}};
    for (int i = 0; i < 4; ++i) {
      const double s = jitter_s(traffic[i][1]);
      add_idm({a, b, static_cast<int>(traffic[i][0])}, s, jitter_v(traffic[i][2]),
              i == 3 ? 30.0 : -1.0);
    }
  }
  road_.AddObject(road_.MakeObstacle(net.GetLane({b, net.Node("c"), 2}).Position(80, 0)));
}

// TwoWayEnv._make_vehicles (v1.5).
void World::MakeTwoWay(const Config& c) {
  Rng& rng = road_.rng();
  const RoadNetwork& net = road_.network();
  const int a = net.Node("a"), b = net.Node("b");
  Vehicle ego =
      road_.MakeVehicle(VehicleKind::kEgo, net.GetLane({a, b, 1}).Position(30, 0), 0.0, 30.0);
  road_.InitMdp(&ego, EgoSpeeds(c));
  road_.AddVehicle(ego);
  for (int i = 0; i < 3; ++i) {
    const Lane& lane = net.GetLane({a, b, 1});
    const double s = 70 + 40 * i + 10 * rng.Normal();
    const double v = 24 + 2 * rng.Normal();
    Vehicle x = road_.MakeVehicle(VehicleKind::kIdm, lane.Position(s, 0),
                                  lane.HeadingAt(70 + 40 * i), v);
    x.enable_lane_change = false;
    if (c.randomize) x.delta = rng.Uniform(3.5, 4.5);
    road_.AddVehicle(x);
  }
  for (int i = 0; i < 2; ++i) {
    const Lane& lane = net.GetLane({b, a, 0});
    const double s = 200 + 100 * i + 10 * rng.Normal();
    const double v = 20 + 5 * rng.Normal();
    Vehicle x = road_.MakeVehicle(VehicleKind::kIdm, lane.Position(s, 0),
                                  lane.HeadingAt(200 + 100 * i), v);
    x.enable_lane_change = false;
    x.target_lane_index = {b, a, 0};
    if (c.randomize) x.delta = rng.Uniform(3.5, 4.5);
    road_.AddVehicle(x);
  }
}

// UTurnEnv._make_vehicles (v1.5).
void World::MakeUTurn(const Config& c) {
  Rng& rng = road_.rng();
  const RoadNetwork& net = road_.network();
  const int a = net.Node("a"), b = net.Node("b"), cc = net.Node("c"), d = net.Node("d");
  Vehicle ego =
      road_.MakeVehicle(VehicleKind::kEgo, net.GetLane({a, b, 0}).Position(0, 0), 0.0, 16.0);
  road_.PlanRouteTo(&ego, d);
  road_.InitMdp(&ego, EgoSpeeds(c));
  road_.AddVehicle(ego);
  struct Spawn {
    LaneIndex lane;
    double s, v;
  };
  const Spawn spawns[6] = {{{a, b, 0}, 25, 13.5}, {{a, b, 1}, 56, 14.5}, {{b, cc, 1}, 0.5, 4.5},
                           {{b, cc, 0}, 17.5, 5.5}, {{cc, d, 0}, 1, 3.5}, {{cc, d, 1}, 30, 5.5}};
  for (int i = 0; i < 6; ++i) {
    const double s = spawns[i].s + rng.Normal() * 2;
    const double v = spawns[i].v + rng.Normal() * 2;
    Vehicle x = road_.MakeOnLane(VehicleKind::kIdm, spawns[i].lane, s, v);
    road_.PlanRouteTo(&x, d);
    if (i == 0 || c.randomize) x.delta = rng.Uniform(3.5, 4.5);
    road_.AddVehicle(x);
  }
}

}  // namespace rbs::sim
