#pragma once
// One road user: the controlled ego (highway-env's MDPVehicle), an IDM + MOBIL vehicle
// (IDMVehicle) or a static obstacle (Obstacle, 2 m x 2 m). Plain data; the behaviour lives in
// Road (sim/road.h). Units: m, rad, m/s, m/s^2; world frame x forward, y to the right of a +x lane.
#include <array>
#include <cstdint>

#include "sim/geometry.h"
#include "sim/road_network.h"

namespace rbs::sim {

enum class VehicleKind : std::uint8_t { kEgo = 0, kIdm = 1, kObstacle = 2 };

// Target speeds of an MDP vehicle (m/s), uniform grid, at most kMaxTargetSpeeds values.
struct TargetSpeeds {
  static constexpr int kMaxTargetSpeeds = 16;
  std::array<double, kMaxTargetSpeeds> values{};
  int count = 0;
  double front() const { return values[0]; }
  double back() const { return values[count - 1]; }
};

// MDPVehicle.speed_to_index: the nearest grid index of `speed`, rounding half to even like
// np.round (std::nearbyint in the default rounding mode), clipped to the grid.
inline int SpeedToIndex(const TargetSpeeds& ts, double speed) {
  if (ts.count < 2) return 0;
  const double x = (speed - ts.front()) / (ts.back() - ts.front());
  const double idx = std::nearbyint(x * (ts.count - 1));
  return static_cast<int>(idx < 0 ? 0 : (idx > ts.count - 1 ? ts.count - 1 : idx));
}

struct Vehicle {
  static constexpr double kLength = 5.0;
  static constexpr double kWidth = 2.0;
  static constexpr double kObstacleSize = 2.0;
  static constexpr double kMaxSpeed = 40.0;

  VehicleKind kind = VehicleKind::kIdm;
  int label = 0;  // stable id for traces and rendering (scene order, or creation order)
  double length = kLength;
  double width = kWidth;
  Vec2 position;
  double heading = 0.0;  // never wrapped (a U-turn ends near -pi); set with SetHeading
  double cos_h = 1.0;    // cos(heading), sin(heading): derived, kept by SetHeading
  double sin_h = 0.0;
  double speed = 0.0;
  double steering = 0.0;      // last low-level command (rad)
  double acceleration = 0.0;  // last low-level command (m/s^2)

  int lane = -1;  // flat lane number of lane_index (closest lane)
  double lane_s = 0.0;  // LocalCoordinates(position) on `lane`: derived, kept by Road
  double lane_r = 0.0;
  // atan2/norm of position - the centre of the circular lane last queried (derived; a hit
  // gives the computed values, so it changes no result). Mutable: const queries fill it.
  mutable PolarCache polar;
  LaneIndex lane_index;
  LaneIndex target_lane_index;
  double target_speed = 0.0;
  Route route;
  bool has_route = false;  // route is not None

  // IDM + MOBIL.
  double delta = 4.0;  // IDM acceleration exponent
  double timer = 0.0;  // MOBIL decision timer (s)
  bool enable_lane_change = true;
  bool is_yielding = false;  // intersection regulation
  int yield_timer = 0;

  // MDP ego.
  TargetSpeeds target_speeds;
  int speed_index = 0;

  // Collisions.
  bool check_collisions = true;
  bool collidable = true;
  bool solid = true;
  bool crashed = false;
  bool hit = false;
  bool has_impact = false;
  Vec2 impact;

  bool is_obstacle() const { return kind == VehicleKind::kObstacle; }
  bool is_controlled() const { return kind != VehicleKind::kObstacle; }
  void SetHeading(double h) {
    heading = h;
    cos_h = std::cos(h);
    sin_h = std::sin(h);
  }
  Vec2 direction() const { return {cos_h, sin_h}; }
  Vec2 velocity() const { return speed * direction(); }
  double diagonal() const { return std::sqrt(length * length + width * width); }
};

}  // namespace rbs::sim
