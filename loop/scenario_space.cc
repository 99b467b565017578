// The scenario space per task (issue 26); the task layouts are world.cc's (highway-env v1.5
// envs/*.py `_make_vehicles` / `_create_vehicles` with the authors' variants).
#include "loop/scenario_space.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>

#include "json/json.h"
#include "sim/action.h"
#include "sim/world.h"

namespace rbs::loop {
namespace {

using json::Json;

struct VehicleSpec {
  std::string role = "idm";  // "ego", "idm", "obstacle"
  std::string from, to;
  int lane_id = 0;
  double s = 0, speed = 0, target_speed = 0, delta = 4.0, timer = 0;
  bool lane_change = true, check_collisions = true;
  std::vector<std::string> route;  // empty: none
};

struct SceneSpec {
  std::string scenario;
  std::vector<VehicleSpec> vehicles;
};

// Declares the dimensions (registering) or hands out the values of one point (reading), so that
// the list of dimensions and the mapping are written once, in the task builders below. A
// builder must ask for the same dimensions in the same order whatever the values are.
class Reader {
 public:
  explicit Reader(std::vector<ScenarioDim>* dims) : dims_(dims) {}
  explicit Reader(std::span<const double> values) : values_(values) {}

  double Real(const std::string& name, double lo, double hi, const std::string& unit,
              const std::string& source) {
    if (dims_ != nullptr) {
      if (!(hi >= lo)) throw std::logic_error("scenario dimension " + name + ": empty range");
      dims_->push_back({name, lo, hi, 0, unit, source});
      return 0.5 * (lo + hi);
    }
    return values_[next_++];
  }
  int Choice(const std::string& name, int n, const std::string& source) {
    if (dims_ != nullptr) {
      dims_->push_back({name, 0, static_cast<double>(n - 1), n, "", source});
      return 0;
    }
    return static_cast<int>(values_[next_++]);
  }

 private:
  std::vector<ScenarioDim>* dims_ = nullptr;
  std::span<const double> values_;
  std::size_t next_ = 0;
};

constexpr double kMaxSpeed = sim::Vehicle::kMaxSpeed;
const char* const kDeltaSource = "IDM delta ~ U[3.5, 4.5] (randomize_behavior)";
const char* const kTimerSource = "MOBIL timer: (x + y) pi mod 1 s (IDMVehicle.__init__)";

std::string Prefix(int k) { return "vehicles." + std::to_string(k) + "."; }

// Speed range [v - d, v + d] clipped to [0, kMaxSpeed].
double SpeedLo(double v, double d) { return std::max(0.0, v - d); }
double SpeedHi(double v, double d) { return std::min(kMaxSpeed, v + d); }

// The IDM dimensions every traffic vehicle has: its target speed, delta and timer. The target
// is the start speed + an offset in [-1, 1] m/s (the task sets the one to the other), or, for a
// vehicle whose target the task fixes apart (the merging vehicles' 30 m/s), that value +- 1.
constexpr double kNoFixedTarget = -1.0;
void IdmDims(Reader& r, int k, double fixed_target, VehicleSpec* v) {
  const std::string p = Prefix(k);
  if (fixed_target == kNoFixedTarget) {
    const double offset = r.Real(p + "target_offset", -1.0, 1.0, "m/s",
                                 "target speed - start speed: the task's 0, +- 1");
    v->target_speed = std::clamp(v->speed + offset, 0.0, kMaxSpeed);
  } else {
    v->target_speed = r.Real(p + "target_speed", SpeedLo(fixed_target, 1),
                             SpeedHi(fixed_target, 1), "m/s", "the task's fixed target, +- 1");
  }
  v->delta = r.Real(p + "delta", 3.5, 4.5, "", kDeltaSource);
  v->timer = r.Real(p + "timer", 0.0, std::nextafter(1.0, 0.0), "s", kTimerSource);
}

double LaneLength(const sim::RoadNetwork& net, const std::string& from, const std::string& to,
                  int id) {
  return net.GetLane({net.Node(from), net.Node(to), id}).length();
}

// HighwayEnv._create_vehicles: the ego by create_random(speed 25, spacing 1.5), then each
// vehicle create_random(spacing 1 / density) in front of the furthest one so far.
SceneSpec Highway(Reader& r) {
  const sim::Config c = sim::DefaultConfig(sim::TaskId::kHighway);
  const int lanes = c.lanes_count;
  const double shrink = std::exp(-5.0 / 40.0 * lanes);  // create_random's lane factor
  const double ego_offset = c.ego_spacing * (12.0 + 25.0) * shrink;
  SceneSpec out{"highway", {}};
  VehicleSpec ego;
  ego.role = "ego";
  ego.from = "0";
  ego.to = "1";
  ego.lane_id = r.Choice("ego.lane", lanes, "create_random: a uniform lane");
  ego.s = r.Real("ego.s", 3.9 * ego_offset, 4.1 * ego_offset, "m",
                 "create_random: 3 offsets + U[0.9, 1.1] offset (25 m/s, ego_spacing 1.5)");
  ego.speed = r.Real("ego.speed", 24.0, 26.0, "m/s", "fixed 25 m/s, +- 1");
  out.vehicles.push_back(ego);
  // Traffic speed ~ U[0.7, 0.8] x speed limit; density x U[0.75, 1.25]; gap = (12 + v) x
  // shrink / density x U[0.9, 1.1].
  const double v_lo = 0.7 * 30.0, v_hi = 0.8 * 30.0;
  const double d_lo = c.vehicles_density * 0.75, d_hi = c.vehicles_density * 1.25;
  const double gap_lo = (12.0 + v_lo) * shrink / d_hi * 0.9;
  const double gap_hi = (12.0 + v_hi) * shrink / d_lo * 1.1;
  double front = ego.s;
  for (int k = 0; k < c.vehicles_count; ++k) {
    const std::string p = Prefix(k);
    VehicleSpec v;
    v.from = "0";
    v.to = "1";
    v.lane_id = r.Choice(p + "lane", lanes, "create_random: a uniform lane");
    const double gap = r.Real(p + "gap", gap_lo, gap_hi, "m",
                              "create_random: ahead of the furthest vehicle by (12 + v) "
                              "exp(-15/40) / density U[0.9, 1.1], density 2 U[0.75, 1.25]");
    v.s = front + gap;
    front = v.s;
    v.speed = r.Real(p + "speed", v_lo, v_hi, "m/s", "create_random: U[0.7, 0.8] x 30 m/s");
    IdmDims(r, k, kNoFixedTarget, &v);
    v.check_collisions = c.other_vehicles_check_collisions;
    out.vehicles.push_back(v);
  }
  return out;
}

// MergeEnv._make_vehicles (randomized as v1.9+) and the authors' EgoMerge.
SceneSpec Merge(Reader& r, bool ego_on_ramp) {
  SceneSpec out{ego_on_ramp ? "ego_merge" : "merge", {}};
  VehicleSpec ego;
  ego.role = "ego";
  if (!ego_on_ramp) {
    ego.from = "a", ego.to = "b", ego.lane_id = 1;
    ego.s = r.Real("ego.s", 25, 35, "m", "fixed 30 m, +- 5");
    ego.speed = r.Real("ego.speed", 29, 31, "m/s", "fixed 30 m/s, +- 1");
  } else {
    ego.from = "j", ego.to = "k", ego.lane_id = 0;
    ego.s = r.Real("ego.s", 105, 115, "m", "110 + U[-5, 5]");
    ego.speed = r.Real("ego.speed", 29, 31, "m/s", "30 + U[-1, 1]");
  }
  out.vehicles.push_back(ego);
  struct Nominal {
    int lane;
    double s, v, target;
  };
  const std::vector<Nominal> traffic =
      ego_on_ramp ? std::vector<Nominal>{{0, 90, 29, 29}, {1, 70, 31, 31}, {0, 5, 31.5, 31.5},
                                         {1, 30, 20, 30}}
                  : std::vector<Nominal>{{0, 90, 29, 29}, {1, 70, 31, 31}, {0, 5, 31.5, 31.5}};
  int k = 0;
  for (const Nominal& n : traffic) {
    const std::string p = Prefix(k);
    VehicleSpec v;
    v.from = "a", v.to = "b";
    v.lane_id = ego_on_ramp ? n.lane : r.Choice(p + "lane", 2, "a uniform lane of 2");
    v.s = r.Real(p + "s", std::max(0.0, n.s - 5), n.s + 5, "m", "nominal + U[-5, 5]");
    v.speed = r.Real(p + "speed", n.v - 1, n.v + 1, "m/s", "nominal + U[-1, 1]");
    IdmDims(r, k, n.target != n.v ? n.target : kNoFixedTarget, &v);
    out.vehicles.push_back(v);
    ++k;
  }
  if (!ego_on_ramp) {
    const std::string p = Prefix(k);
    VehicleSpec v;
    v.from = "j", v.to = "k", v.lane_id = 0;
    v.s = r.Real(p + "s", 105, 115, "m", "the merging vehicle: fixed 110 m, +- 5");
    v.speed = r.Real(p + "speed", 19, 21, "m/s", "fixed 20 m/s, +- 1");
    IdmDims(r, k, 30.0, &v);
    out.vehicles.push_back(v);
  }
  VehicleSpec obstacle;
  obstacle.role = "obstacle";
  obstacle.from = "b", obstacle.to = "c", obstacle.lane_id = 2, obstacle.s = 80;
  out.vehicles.push_back(obstacle);
  return out;
}

// TwoWayEnv._make_vehicles: 3 vehicles ahead in the ego's lane, 2 oncoming, no lane changes.
SceneSpec TwoWay(Reader& r) {
  SceneSpec out{"two_way", {}};
  VehicleSpec ego;
  ego.role = "ego";
  ego.from = "a", ego.to = "b", ego.lane_id = 1;
  ego.s = r.Real("ego.s", 25, 35, "m", "fixed 30 m, +- 5");
  ego.speed = r.Real("ego.speed", 29, 31, "m/s", "fixed 30 m/s, +- 1");
  out.vehicles.push_back(ego);
  for (int k = 0; k < 5; ++k) {
    const std::string p = Prefix(k);
    const bool oncoming = k >= 3;
    const double s0 = oncoming ? 200.0 + 100.0 * (k - 3) : 70.0 + 40.0 * k;
    const double v0 = oncoming ? 20.0 : 24.0, sd_v = oncoming ? 5.0 : 2.0;
    VehicleSpec v;
    v.from = oncoming ? "b" : "a", v.to = oncoming ? "a" : "b", v.lane_id = oncoming ? 0 : 1;
    v.s = r.Real(p + "s", s0 - 30, s0 + 30, "m", "N(nominal, 10 m), +- 3 sd");
    v.speed = r.Real(p + "speed", SpeedLo(v0, 3 * sd_v), SpeedHi(v0, 3 * sd_v), "m/s",
                     oncoming ? "N(20, 5 m/s), +- 3 sd" : "N(24, 2 m/s), +- 3 sd");
    IdmDims(r, k, kNoFixedTarget, &v);
    v.lane_change = false;
    out.vehicles.push_back(v);
  }
  return out;
}

// UTurnEnv._make_vehicles: 6 vehicles along the U, every route to "d".
SceneSpec UTurn(Reader& r) {
  static const std::shared_ptr<const sim::RoadNetwork> net = sim::MakeNetwork("u_turn");
  SceneSpec out{"u_turn", {}};
  VehicleSpec ego;
  ego.role = "ego";
  ego.from = "a", ego.to = "b", ego.lane_id = 0;
  ego.s = r.Real("ego.s", 0, 5, "m", "fixed 0 m, + 5 (the lane starts there)");
  ego.speed = r.Real("ego.speed", 15, 17, "m/s", "fixed 16 m/s, +- 1");
  ego.route = {"a", "b", "c", "d"};
  out.vehicles.push_back(ego);
  struct Nominal {
    const char* from;
    const char* to;
    int lane;
    double s, v;
  };
  const Nominal spawns[6] = {{"a", "b", 0, 25, 13.5}, {"a", "b", 1, 56, 14.5},
                             {"b", "c", 1, 0.5, 4.5}, {"b", "c", 0, 17.5, 5.5},
                             {"c", "d", 0, 1, 3.5},   {"c", "d", 1, 30, 5.5}};
  for (int k = 0; k < 6; ++k) {
    const Nominal& n = spawns[k];
    const std::string p = Prefix(k);
    VehicleSpec v;
    v.from = n.from, v.to = n.to, v.lane_id = n.lane;
    const double len = LaneLength(*net, n.from, n.to, n.lane);
    v.s = r.Real(p + "s", std::max(0.0, n.s - 6), std::min(len, n.s + 6), "m",
                 "N(nominal, 2 m), +- 3 sd, on the lane");
    v.speed = r.Real(p + "speed", SpeedLo(n.v, 6), SpeedHi(n.v, 6), "m/s",
                     "N(nominal, 2 m/s), +- 3 sd");
    IdmDims(r, k, kNoFixedTarget, &v);
    if (std::string(n.from) == "a") v.route = {"a", "b", "c", "d"};
    if (std::string(n.from) == "b") v.route = {"b", "c", "d"};
    if (std::string(n.from) == "c") v.route = {"c", "d"};
    out.vehicles.push_back(v);
  }
  return out;
}

// IntersectionEnv._make_vehicles: the challenger (straight through, s = 65 +- 0.3 m), 6 more
// vehicles on their entry lanes, the ego on ("o0", "ir0", 0) turning left to "o1".
SceneSpec Intersection(Reader& r) {
  static const std::shared_ptr<const sim::RoadNetwork> net = sim::MakeNetwork("intersection");
  constexpr int kTraffic = 7;
  SceneSpec out{"intersection", {}};
  VehicleSpec ego;
  ego.role = "ego";
  ego.from = "o0", ego.to = "ir0", ego.lane_id = 0;
  ego.s = r.Real("ego.s", 45, 75, "m", "N(60, 5 m), +- 3 sd");
  ego.speed = r.Real("ego.speed", 9, 11, "m/s", "the lane's speed limit 10 m/s, +- 1");
  ego.route = {"o0", "ir0", "il1", "o1"};
  out.vehicles.push_back(ego);
  const double entry_length = LaneLength(*net, "o0", "ir0", 0);
  std::vector<VehicleSpec> traffic;
  for (int k = 0; k < kTraffic; ++k) {
    const std::string p = Prefix(k);
    const bool challenger = k == 0;
    VehicleSpec v;
    const int r0 = r.Choice(p + "entry", 4, "_spawn_vehicle: a uniform entry road");
    const int r1 = challenger ? (r0 + 2) % 4
                              : (r0 + 1 + r.Choice(p + "exit", 3, "_spawn_vehicle: a uniform "
                                                                  "exit of the other 3")) % 4;
    v.from = "o" + std::to_string(r0), v.to = "ir" + std::to_string(r0), v.lane_id = 0;
    v.s = challenger ? r.Real(p + "s", 64.7, 65.3, "m", "the challenger: 65 + N(0, 0.1 m)")
                     : r.Real(p + "s", 0, entry_length, "m",
                              "spawned at 5..85 m + N(0, 1 m), then 3 s of warm-up: the lane");
    v.speed = challenger ? r.Real(p + "speed", 7, 9, "m/s", "the challenger: fixed 8, +- 1")
                         : r.Real(p + "speed", 5, 11, "m/s", "N(8, 1 m/s), +- 3 sd");
    IdmDims(r, k, kNoFixedTarget, &v);
    v.route = {v.from, v.to, "il" + std::to_string(r1), "o" + std::to_string(r1)};
    traffic.push_back(v);
  }
  // The task's removals: within 20 m of the ego, within 15 m of an earlier vehicle.
  auto position = [&](const VehicleSpec& v) {
    return net->GetLane({net->Node(v.from), net->Node(v.to), v.lane_id}).Position(v.s, 0.0);
  };
  const sim::Vec2 ego_p = position(ego);
  std::vector<sim::Vec2> kept;
  for (const VehicleSpec& v : traffic) {
    const sim::Vec2 p = position(v);
    bool keep = sim::Norm(p - ego_p) >= 20;
    for (const sim::Vec2& q : kept) keep = keep && sim::Norm(p - q) >= 15;
    if (!keep) continue;
    kept.push_back(p);
    out.vehicles.push_back(v);
  }
  return out;
}

SceneSpec Build(sim::TaskId task, Reader& r) {
  switch (task) {
    case sim::TaskId::kHighway: return Highway(r);
    case sim::TaskId::kMerge: return Merge(r, false);
    case sim::TaskId::kEgoMerge: return Merge(r, true);
    case sim::TaskId::kIntersection: return Intersection(r);
    case sim::TaskId::kTwoWay: return TwoWay(r);
    case sim::TaskId::kUTurn: return UTurn(r);
  }
  throw std::logic_error("unknown task");
}

Json NumberList(const std::vector<double>& v) {
  Json out = Json::array();
  for (double x : v) out.push_back(x);
  return out;
}

// Every config key (sim::ConfigKeys, in that order) with its value in `c`.
Json ConfigJson(const sim::Config& c) {
  Json o = Json::object();
  o["lanes_count"] = c.lanes_count;
  o["vehicles_count"] = c.vehicles_count;
  o["vehicles_density"] = c.vehicles_density;
  o["ego_spacing"] = c.ego_spacing;
  o["initial_lane_id"] = c.initial_lane_id;
  o["initial_vehicle_count"] = c.initial_vehicle_count;
  o["spawn_probability"] = c.spawn_probability;
  o["destination"] = c.destination;
  o["other_vehicles_check_collisions"] = c.other_vehicles_check_collisions;
  o["simulation_frequency"] = c.simulation_frequency;
  o["policy_frequency"] = c.policy_frequency;
  o["duration"] = c.duration;
  o["collision_reward"] = c.collision_reward;
  o["right_lane_reward"] = c.right_lane_reward;
  o["high_speed_reward"] = c.high_speed_reward;
  o["lane_change_reward"] = c.lane_change_reward;
  o["merging_speed_reward"] = c.merging_speed_reward;
  o["left_lane_reward"] = c.left_lane_reward;
  o["arrived_reward"] = c.arrived_reward;
  o["reward_speed_range"] = NumberList({c.reward_speed_range[0], c.reward_speed_range[1]});
  o["normalize_reward"] = c.normalize_reward;
  o["offroad_terminal"] = c.offroad_terminal;
  o["target_speeds"] = NumberList(c.target_speeds);
  o["randomize"] = c.randomize;
  // A key added to sim::Config must be written here too.
  if (o.size() != sim::ConfigKeys().size()) {
    throw std::logic_error("ConfigJson: sim::ConfigKeys() has keys this writer does not know");
  }
  return o;
}

Json VehicleJson(const VehicleSpec& v) {
  Json o = Json::object();
  o["role"] = v.role;
  o["lane"] = Json::array({v.from, v.to, v.lane_id});
  o["s"] = v.s;
  if (v.role == "obstacle") return o;
  o["speed"] = v.speed;
  if (!v.route.empty()) o["route"] = v.route;
  if (v.role == "ego") return o;
  o["target_speed"] = v.target_speed;
  o["delta"] = v.delta;
  o["timer"] = v.timer;
  o["enable_lane_change"] = v.lane_change;
  o["check_collisions"] = v.check_collisions;
  return o;
}

}  // namespace

ScenarioSpace::ScenarioSpace(sim::TaskId task) : task_(task) {
  Reader r(&dims_);
  Build(task, r);
}

std::vector<double> ScenarioSpace::Values(std::span<const double> u) const {
  if (u.size() != dims_.size()) {
    throw std::logic_error("ScenarioSpace::Values: " + std::to_string(u.size()) +
                           " coordinates for " + std::to_string(dims_.size()) + " dimensions");
  }
  std::vector<double> out(dims_.size());
  for (std::size_t i = 0; i < dims_.size(); ++i) {
    const ScenarioDim& d = dims_[i];
    const double x = std::isnan(u[i]) ? 0.5 : std::clamp(u[i], 0.0, 1.0);
    if (d.choices > 0) {
      out[i] = std::min(std::floor(x * d.choices), static_cast<double>(d.choices - 1));
    } else {
      out[i] = std::clamp(d.lo + x * (d.hi - d.lo), d.lo, d.hi);
    }
  }
  return out;
}

std::string ScenarioSpace::SceneText(std::span<const double> u,
                                     const std::vector<int>& actions) const {
  const std::vector<double> values = Values(u);
  Reader r(values);
  const SceneSpec spec = Build(task_, r);
  sim::Config config = sim::DefaultConfig(task_);
  config.randomize = false;
  Json doc = Json::object();
  doc["scenario"] = spec.scenario;
  doc["config"] = ConfigJson(config);
  Json vehicles = Json::array();
  for (const VehicleSpec& v : spec.vehicles) vehicles.push_back(VehicleJson(v));
  doc["vehicles"] = std::move(vehicles);
  Json names = Json::array();
  for (int a : actions) names.push_back(std::string(sim::ActionName(static_cast<sim::Action>(a))));
  doc["actions"] = std::move(names);
  return json::Dump(doc);
}

std::string ScenarioSpace::Describe() const {
  std::string out;
  char buf[256];
  for (const ScenarioDim& d : dims_) {
    if (d.choices > 0) {
      std::snprintf(buf, sizeof buf, "  %-26s one of %d", d.name.c_str(), d.choices);
    } else {
      std::snprintf(buf, sizeof buf, "  %-26s [%g, %g] %s", d.name.c_str(), d.lo, d.hi,
                    d.unit.c_str());
    }
    out += std::string(buf) + "  (" + d.source + ")\n";
  }
  return out;
}

}  // namespace rbs::loop
