// World: the intersection scene, policy steps, rewards, termination and the state digest.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "sim/world.h"

namespace rbs::sim {
namespace {

bool StartsWith(const std::string& s, std::string_view p) { return s.rfind(p, 0) == 0; }

class Hasher {
 public:
  void Bytes(const void* p, size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (size_t i = 0; i < n; ++i) {
      h_ ^= b[i];
      h_ *= 0x100000001b3ull;
    }
  }
  void Double(double d) {
    if (d == 0.0) d = 0.0;  // +0 and -0 hash alike
    std::uint64_t u;
    std::memcpy(&u, &d, sizeof u);
    Bytes(&u, sizeof u);
  }
  void Int(std::int64_t i) { Bytes(&i, sizeof i); }
  std::uint64_t value() const { return h_; }

 private:
  std::uint64_t h_ = 0xcbf29ce484222325ull;
};

}  // namespace

// IntersectionEnv._spawn_vehicle (v1.5).
void World::SpawnIntersectionVehicle(double s, double position_dev, double speed_dev,
                                     double probability, bool go_straight) {
  Rng& rng = road_.rng();
  if (rng.Uniform01() > probability) return;
  const int r0 = rng.UniformInt(4);
  int r1 = rng.UniformInt(3);
  if (r1 >= r0) ++r1;
  if (go_straight) r1 = (r0 + 2) % 4;
  const RoadNetwork& net = road_.network();
  const char o[3] = {'o', static_cast<char>('0' + r0), 0};
  const char ir[4] = {'i', 'r', static_cast<char>('0' + r0), 0};
  const char dest[3] = {'o', static_cast<char>('0' + r1), 0};
  const double s_spawn = s + 5 + rng.Normal() * position_dev;
  const double v_spawn = 8 + rng.Normal() * speed_dev;
  Vehicle v = road_.MakeOnLane(VehicleKind::kIdm, {net.Node(o), net.Node(ir), 0}, s_spawn, v_spawn);
  for (const Vehicle& u : road_.vehicles()) {
    if (Norm(u.position - v.position) < 15) return;
  }
  road_.PlanRouteTo(&v, net.Node(dest));
  v.delta = rng.Uniform(3.5, 4.5);
  road_.AddVehicle(v);
}

// IntersectionEnv._make_vehicles (v1.5): spawns, 3 s of warm-up, the challenger, the ego.
void World::MakeIntersection(const Config& c) {
  const int n = c.initial_vehicle_count;
  for (int t = 0; t + 1 < n; ++t) {
    const double s = n > 1 ? 80.0 * t / (n - 1) : 0.0;
    SpawnIntersectionVehicle(s, 1.0, 1.0, c.spawn_probability, false);
  }
  const double dt = 1.0 / c.simulation_frequency;
  for (int f = 0; f < 3 * c.simulation_frequency; ++f) {
    road_.Act();
    road_.Step(dt);
  }
  SpawnIntersectionVehicle(60, 0.1, 0, 1.0, true);
  const RoadNetwork& net = road_.network();
  const LaneIndex ego_lane{net.Node("o0"), net.Node("ir0"), 0};
  const Lane& lane = net.GetLane(ego_lane);
  const double s = 60 + 5 * road_.rng().Normal();
  Vehicle ego = road_.MakeVehicle(VehicleKind::kEgo, lane.Position(s, 0), lane.HeadingAt(60),
                                  lane.speed_limit());
  road_.PlanRouteTo(&ego, net.Node(c.destination));
  road_.InitMdp(&ego, EgoSpeeds(c));
  const int ego_index = road_.AddVehicle(ego);
  // "for v in road.vehicles: ... remove(v)" removes while iterating, which skips the element
  // after each removed one; reproduced on purpose.
  const Vec2 p = road_.vehicle(ego_index).position;
  for (int i = 0; i < static_cast<int>(road_.vehicles().size()); ++i) {
    const Vehicle& v = road_.vehicle(i);
    if (v.kind != VehicleKind::kEgo && Norm(v.position - p) < 20) road_.RemoveVehicle(i);
  }
}

// IntersectionEnv._clear_vehicles: traffic leaving on an exit lane or without a route.
void World::ClearIntersectionVehicles() {
  const RoadNetwork& net = road_.network();
  for (int i = static_cast<int>(road_.vehicles().size()) - 1; i >= 0; --i) {
    const Vehicle& v = road_.vehicle(i);
    if (v.kind == VehicleKind::kEgo) continue;
    const Lane& lane = net.lane(v.lane);
    const bool leaving = StartsWith(net.NodeName(v.lane_index.from), "il") &&
                         StartsWith(net.NodeName(v.lane_index.to), "o") &&
                         lane.LocalCoordinates(v.position).s >= lane.length() - 4 * v.length;
    if (leaving || !v.has_route) road_.RemoveVehicle(i);
  }
}

bool World::ego_arrived() const {
  if (task_ != TaskId::kIntersection) return false;
  const RoadNetwork& net = road_.network();
  const Vehicle& e = ego();
  return StartsWith(net.NodeName(e.lane_index.from), "il") &&
         StartsWith(net.NodeName(e.lane_index.to), "o") &&
         net.lane(e.lane).LocalCoordinates(e.position).s >= 25;
}

StepResult World::Step(Action action) {
  return StepWithFrames(action, [](int) {});
}

void World::BeginStep() {
  if (road_.vehicles().empty()) std::abort();  // programmer error: Reset() was not called
  if (pending_spawn_) {
    ClearIntersectionVehicles();
    SpawnIntersectionVehicle(0, 1.0, 1.0, config().spawn_probability, false);
    FindEgo();
    pending_spawn_ = false;
  }
  ++steps_;
}

StepResult World::EndStep(Action action) {
  const Config& c = config();
  StepResult r;
  r.crashed = ego().crashed;
  r.reward = Reward(action);
  r.terminated = Terminal();
  r.truncated = !r.terminated && steps_ >= c.duration * c.policy_frequency - 1e-9;
  if (task_ == TaskId::kIntersection && !scene_) pending_spawn_ = true;
  return r;
}

double World::Reward(Action action) const {
  const Config& c = config();
  const Vehicle& e = ego();
  const RoadNetwork& net = road_.network();
  const double crashed = e.crashed ? 1.0 : 0.0;
  const int n_speeds = e.target_speeds.count;
  const double speed_frac = n_speeds > 1 ? double(e.speed_index) / (n_speeds - 1) : 0.0;
  const int n_side = net.EdgeLaneCount(e.lane_index.from, e.lane_index.to);
  const bool on_road = road_.OnRoad(e);
  switch (task_) {
    case TaskId::kHighway:
    case TaskId::kUTurn: {
      const double lane = e.target_lane_index.id;
      const double lo = c.reward_speed_range[0], hi = c.reward_speed_range[1];
      // highway (v1.5, issue #268): forward speed; u_turn: speed.
      const double v = task_ == TaskId::kHighway ? e.speed * std::cos(e.heading) : e.speed;
      const double lane_w = task_ == TaskId::kHighway ? c.right_lane_reward : c.left_lane_reward;
      double r = c.collision_reward * crashed + lane_w * lane / std::max(n_side - 1, 1) +
                 c.high_speed_reward * Clip(Lmap(v, lo, hi, 0, 1), 0, 1);
      if (c.normalize_reward) {
        r = Lmap(r, c.collision_reward, c.high_speed_reward + lane_w, 0, 1);
      }
      return on_road ? r : 0.0;
    }
    case TaskId::kMerge:
    case TaskId::kEgoMerge: {
      const bool lane_change = action == Action::kLaneLeft || action == Action::kLaneRight;
      double r = c.collision_reward * crashed + c.right_lane_reward * e.lane_index.id / 1.0 +
                 c.high_speed_reward * speed_frac;
      const LaneIndex ramp{net.Node("b"), net.Node("c"), 2};
      for (const Vehicle& v : road_.vehicles()) {
        if (v.lane_index == ramp && v.target_speed != 0.0) {
          r += c.merging_speed_reward * (v.target_speed - v.speed) / v.target_speed;
        }
      }
      r += lane_change ? c.lane_change_reward : 0.0;
      if (!c.normalize_reward) return r;
      return Lmap(r, c.collision_reward + c.merging_speed_reward,
                  c.high_speed_reward + c.right_lane_reward, 0, 1);
    }
    case TaskId::kIntersection: {
      double r = c.collision_reward * crashed +
                 c.high_speed_reward *
                     Clip(Lmap(e.speed, c.reward_speed_range[0], c.reward_speed_range[1], 0, 1),
                          0, 1);
      if (ego_arrived()) r = c.arrived_reward;
      r *= on_road ? 1.0 : 0.0;
      if (c.normalize_reward) r = Lmap(r, c.collision_reward, c.arrived_reward, 0, 1);
      return r;
    }
    case TaskId::kTwoWay: {
      // The authors' variant: 0 when the ego's road has one lane (upstream divides by zero).
      if (n_side <= 1) return 0.0;
      return c.high_speed_reward * speed_frac +
             c.left_lane_reward * (n_side - 1 - e.target_lane_index.id) / double(n_side - 1);
    }
  }
  return 0.0;
}

bool World::Terminal() const {
  const Vehicle& e = ego();
  if (e.crashed) return true;
  if (config().offroad_terminal && !road_.OnRoad(e)) return true;
  switch (task_) {
    case TaskId::kMerge:
    case TaskId::kEgoMerge: return e.position.x > 370;
    case TaskId::kIntersection: return ego_arrived();
    default: return false;
  }
}

std::uint32_t World::ValidActions() const {
  if (task_ == TaskId::kIntersection) {
    return (1u << static_cast<int>(Action::kIdle)) | (1u << static_cast<int>(Action::kFaster)) |
           (1u << static_cast<int>(Action::kSlower));
  }
  return (1u << kActionCount) - 1u;
}

std::uint64_t World::Digest() const {
  Hasher h;
  h.Int(static_cast<int>(task_));
  h.Int(steps_);
  h.Int(pending_spawn_);
  h.Int(road_.frame_count());
  auto hash_vehicle = [&](const Vehicle& v) {
    h.Int(static_cast<int>(v.kind));
    h.Int(v.label);
    h.Double(v.position.x);
    h.Double(v.position.y);
    h.Double(v.heading);
    h.Double(v.speed);
    h.Double(v.steering);
    h.Double(v.acceleration);
    h.Int(v.lane);
    h.Int(v.target_lane_index.from * 1000000 + v.target_lane_index.to * 1000 +
          v.target_lane_index.id);
    h.Double(v.target_speed);
    h.Double(v.timer);
    h.Double(v.delta);
    h.Int(v.speed_index);
    h.Int(v.crashed * 4 + v.has_impact * 2 + v.is_yielding);
    h.Double(v.impact.x);
    h.Double(v.impact.y);
    for (const LaneIndex& l : v.route) h.Int(l.from * 1000000 + l.to * 1000 + l.id);
  };
  h.Int(static_cast<std::int64_t>(road_.vehicles().size()));
  for (const Vehicle& v : road_.vehicles()) hash_vehicle(v);
  h.Int(static_cast<std::int64_t>(road_.objects().size()));
  for (const Vehicle& v : road_.objects()) hash_vehicle(v);
  std::mt19937_64 engine = road_.rng().engine();
  for (int i = 0; i < 4; ++i) h.Int(static_cast<std::int64_t>(engine()));
  return h.value();
}

}  // namespace rbs::sim
