// Vehicle behaviour: the MDP ego controller (vehicle/controller.py), IDM + MOBIL
// (vehicle/behavior.py) and intersection regulation (road/regulation.py), highway-env v1.5.
#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "sim/collision.h"
#include "sim/road.h"

namespace rbs::sim {
namespace {

constexpr double kTauAcc = 0.6;
constexpr double kTauHeading = 0.2;
constexpr double kTauLateral = 0.6;
constexpr double kTauPursuit = 0.5 * kTauHeading;
constexpr double kKpA = 1.0 / kTauAcc;
constexpr double kKpHeading = 1.0 / kTauHeading;
constexpr double kKpLateral = 1.0 / kTauLateral;
constexpr double kMaxSteeringAngle = kPi / 3.0;
constexpr double kDeltaSpeed = 5.0;

int Sign(double x) { return (x > 0) - (x < 0); }


}  // namespace

void Road::FollowRoad(Vehicle* v) {
  const int flat = network_->Flat(v->target_lane_index);
  if (flat < 0) std::abort();  // programmer error: the target lane does not exist
  const Lane& lane = network_->lane(flat);
  const double s = flat == v->lane && !dirty_ ? v->lane_s
                                              : lane.LocalCoordinates(v->position, &v->polar).s;
  if (lane.AfterEnd(s)) {
    v->target_lane_index = network_->NextLane(v->target_lane_index,
                                              v->has_route ? &v->route : nullptr, v->position,
                                              [this](int n) { return rng_.UniformInt(n); });
  }
}

// ControlledVehicle.steering_control.
double Road::SteeringControl(const Vehicle& v, LaneIndex target) const {
  const int flat = network_->Flat(target);
  const Lane& lane = network_->lane(flat);
  const LaneCoordinates c = flat == v.lane && !dirty_ ? LaneCoordinates{v.lane_s, v.lane_r}
                                                      : lane.LocalCoordinates(v.position, &v.polar);
  const double s_next = c.s + v.speed * kTauPursuit;
  const double future_heading = lane.HeadingAt(s_next);
  // On the centre line with the lane's heading every term below is exactly zero.
  if (c.r == 0.0 && future_heading == v.heading) return 0.0;
  const double lateral_speed_command = -kKpLateral * c.r;
  const double heading_command =
      std::asin(Clip(lateral_speed_command / NotZero(v.speed), -1.0, 1.0));
  const double heading_ref = future_heading + Clip(heading_command, -kPi / 4.0, kPi / 4.0);
  const double heading_rate_command = kKpHeading * WrapToPi(heading_ref - v.heading);
  const double slip =
      std::asin(Clip(v.length / 2.0 / NotZero(v.speed) * heading_rate_command, -1.0, 1.0));
  const double steering = std::atan(2.0 * std::tan(slip));
  return Clip(steering, -kMaxSteeringAngle, kMaxSteeringAngle);
}

// MDPVehicle.act(action) then ControlledVehicle.act.
void Road::ActEgo(int i, Action action) {
  Vehicle& v = vehicles_[i];
  if (action == Action::kFaster || action == Action::kSlower) {
    int idx = SpeedToIndex(v.target_speeds, v.speed) + (action == Action::kFaster ? 1 : -1);
    idx = std::clamp(idx, 0, std::max(v.target_speeds.count - 1, 0));
    v.speed_index = idx;
    v.target_speed = v.target_speeds.values[idx];
    action = Action::kIdle;
  }
  FollowRoad(&v);
  if (action == Action::kLaneLeft || action == Action::kLaneRight) {
    LaneIndex t = v.target_lane_index;
    const int n = network_->EdgeLaneCount(t.from, t.to);
    t.id = std::clamp(t.id + (action == Action::kLaneRight ? 1 : -1), 0, n - 1);
    const Lane& lane = network_->GetLane(t);
    if (lane.IsReachableFrom(lane.LocalCoordinates(v.position, &v.polar))) v.target_lane_index = t;
  }
  v.steering = Clip(SteeringControl(v, v.target_lane_index), -kMaxSteeringAngle,
                    kMaxSteeringAngle);
  v.acceleration = kKpA * (v.target_speed - v.speed);
}

void Road::Act() {
  for (int i = 0; i < static_cast<int>(vehicles_.size()); ++i) {
    if (vehicles_[i].kind == VehicleKind::kEgo) {
      ActEgo(i, Action::kIdle);
    } else {
      IdmAct(i);
    }
  }
}

double Road::DesiredGap(int self, int ego, int front) const {
  const IdmParams& p = idm_;
  (void)self;
  const Vehicle& e = Object(ego);
  const Vehicle& f = Object(front);
  const double dv = Dot(e.velocity() - f.velocity(), e.direction());
  return p.distance_wanted + e.speed * p.time_wanted + e.speed * dv / gap_denominator_;
}

// IDMVehicle.acceleration with self's parameters and DELTA.
double Road::IdmAcceleration(int self, int ego, int front) const {
  if (ego < 0) return 0.0;
  const Vehicle& e = Object(ego);
  if (e.is_obstacle()) return 0.0;
  const double target = NotZero(e.target_speed);
  const double delta = vehicles_[self].delta;
  // The free-road term; pow is the costliest call here, so identical inputs reuse it (two
  // entries per vehicle: its own term and the one MOBIL evaluates with another's delta).
  double acc;
  if (ego < static_cast<int>(free_cache_.size())) {
    std::array<FreeTerm, 2>& slots = free_cache_[ego];
    int hit = -1;
    for (int k = 0; k < 2; ++k) {
      if (slots[k].speed == e.speed && slots[k].target == target && slots[k].delta == delta) hit = k;
    }
    if (hit >= 0) {
      acc = slots[hit].value;
    } else {
      acc = idm_.comfort_acc_max *
            (1.0 - std::pow(std::max(e.speed, 0.0) / std::fabs(target), delta));
      slots[1] = slots[0];
      slots[0] = {e.speed, target, delta, acc};
    }
  } else {
    acc = idm_.comfort_acc_max * (1.0 - std::pow(std::max(e.speed, 0.0) / std::fabs(target), delta));
  }
  if (front >= 0) {
    const double d = LaneDistance(e, Object(front));
    const double ratio = DesiredGap(self, ego, front) / NotZero(d);
    acc -= idm_.comfort_acc_max * (ratio * ratio);
  }
  return acc;
}

void Road::IdmAct(int i) {
  if (vehicles_[i].crashed) return;
  FollowRoad(&vehicles_[i]);
  if (vehicles_[i].enable_lane_change) ChangeLanePolicy(i);
  Vehicle& v = vehicles_[i];
  v.steering = Clip(SteeringControl(v, v.target_lane_index), -kMaxSteeringAngle,
                    kMaxSteeringAngle);
  const int front = NeighbourVehicles(i, v.lane_index).first;
  double acc = IdmAcceleration(i, i, front);
  if (!(v.lane_index == v.target_lane_index)) {
    const int front2 = NeighbourVehicles(i, v.target_lane_index).first;
    acc = std::min(acc, IdmAcceleration(i, i, front2));
  }
  v.acceleration = Clip(acc, -idm_.acc_max, idm_.acc_max);
}

void Road::ChangeLanePolicy(int i) {
  Vehicle& v = vehicles_[i];
  if (!(v.lane_index == v.target_lane_index)) {
    if (v.lane_index.SameRoad(v.target_lane_index)) {
      for (int k = 0; k < static_cast<int>(vehicles_.size()); ++k) {
        const Vehicle& u = vehicles_[k];
        if (k == i || u.lane_index == v.target_lane_index) continue;
        if (!(u.target_lane_index == v.target_lane_index)) continue;
        const double d = LaneDistance(v, u);
        const double d_star = DesiredGap(i, i, k);
        if (0 < d && d < d_star) {
          v.target_lane_index = v.lane_index;
          break;
        }
      }
    }
    return;
  }
  if (!(idm_.lane_change_delay < v.timer)) return;
  v.timer = 0.0;
  std::array<LaneIndex, 2> sides;
  const int n = network_->SideLanes(v.lane_index, &sides);
  for (int k = 0; k < n; ++k) {
    const Lane& side = network_->GetLane(sides[k]);
    const Vehicle& u = vehicles_[i];
    if (!side.IsReachableFrom(side.LocalCoordinates(u.position, &u.polar))) continue;
    if (std::fabs(vehicles_[i].speed) < 1) continue;
    if (Mobil(i, sides[k])) vehicles_[i].target_lane_index = sides[k];
  }
}

// MOBIL (behavior.py mobil). Values that cannot change the decision are not computed: the old
// lane's neighbours when the route decides, and with politeness 0 (every scenario) the other
// drivers' accelerations, since 0 * (finite accelerations) is +-0 and leaves `jerk < gain` as
// it is (IDM accelerations are finite for finite states).
bool Road::Mobil(int i, LaneIndex lane) {
  const auto [new_preceding, new_following] = NeighbourVehicles(i, lane);
  const double new_following_pred_a = IdmAcceleration(i, new_following, i);
  if (new_following_pred_a < -idm_.lane_change_max_braking_imposed) return false;
  const double self_pred_a = IdmAcceleration(i, i, new_preceding);
  const Vehicle& v = vehicles_[i];
  if (v.has_route && !v.route.empty() && v.route[0].id >= 0) {
    if (Sign(lane.id - v.target_lane_index.id) != Sign(v.route[0].id - v.target_lane_index.id)) {
      return false;
    }
    if (self_pred_a < -idm_.lane_change_max_braking_imposed) return false;
    return true;
  }
  const auto [old_preceding, old_following] = NeighbourVehicles(i, vehicles_[i].lane_index);
  const double self_a = IdmAcceleration(i, i, old_preceding);
  double jerk = self_pred_a - self_a;
  if (idm_.politeness != 0.0) {
    const double new_following_a = IdmAcceleration(i, new_following, new_preceding);
    const double old_following_a = IdmAcceleration(i, old_following, i);
    const double old_following_pred_a = IdmAcceleration(i, old_following, old_preceding);
    jerk = self_pred_a - self_a +
           idm_.politeness * (new_following_pred_a - new_following_a + old_following_pred_a -
                              old_following_a);
  }
  return !(jerk < idm_.lane_change_min_acc_gain);
}

// NetworkGraph.position_heading_along_route.
void Road::PositionHeadingAlongRoute(const Vehicle& v, double s, Vec2* p, double* h) const {
  size_t k = 0;
  const Route* route = &v.route;
  Route fallback;
  if (!v.has_route || v.route.empty()) {
    fallback.push_back(v.lane_index);
    route = &fallback;
  }
  while (route->size() - k > 1 && s > network_->GetLane((*route)[k]).length()) {
    s -= network_->GetLane((*route)[k]).length();
    ++k;
  }
  const Lane& lane = network_->GetLane((*route)[k]);
  *p = lane.Position(s, 0.0);
  *h = lane.HeadingAt(s);
}

// ControlledVehicle.predict_trajectory_constant_speed at t = 0.25 .. 2.75 s (11 samples).
void Road::PredictTrajectory(const Vehicle& v, Prediction* out) const {
  const double s0 = network_->lane(v.lane).LocalCoordinates(v.position).s;
  for (int k = 0; k < kPredictionSamples; ++k) {
    PositionHeadingAlongRoute(v, s0 + v.speed * (0.25 * (k + 1)), &out->p[k], &out->h[k]);
  }
}

// RegulatedRoad.is_conflict_possible on precomputed trajectories.
bool Road::ConflictPossible(const Vehicle& a, const Prediction& pa, const Vehicle& b,
                            const Prediction& pb) const {
  for (int k = 0; k < kPredictionSamples; ++k) {
    if (Norm(pb.p[k] - pa.p[k]) > a.length) continue;
    if (RotatedRectanglesIntersect(pa.p[k], 1.5 * a.length, 0.9 * a.width, pa.h[k], pb.p[k],
                                   1.5 * b.length, 0.9 * b.width, pb.h[k])) {
      return true;
    }
  }
  return false;
}

void Road::EnforceRoadRules() {
  constexpr double kYieldDuration = 0.0, kRegulationFrequency = 2.0;
  for (Vehicle& v : vehicles_) {
    if (!v.is_yielding) continue;
    if (v.yield_timer >= kYieldDuration * kRegulationFrequency) {
      v.target_speed = network_->lane(v.lane).speed_limit();
      v.is_yielding = false;
    } else {
      ++v.yield_timer;
    }
  }
  const int n = static_cast<int>(vehicles_.size());
  predictions_.resize(n);
  for (int i = 0; i < n; ++i) PredictTrajectory(vehicles_[i], &predictions_[i]);
  for (int i = 0; i + 1 < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      Vehicle& a = vehicles_[i];
      Vehicle& b = vehicles_[j];
      if (!ConflictPossible(a, predictions_[i], b, predictions_[j])) continue;
      Vehicle* yielding;
      const int pa = network_->lane(a.lane).priority(), pb = network_->lane(b.lane).priority();
      if (pa > pb) {
        yielding = &b;
      } else if (pa < pb) {
        yielding = &a;
      } else {
        const double fa = Dot(a.direction(), b.position - a.position);
        const double fb = Dot(b.direction(), a.position - b.position);
        yielding = fa > fb ? &a : &b;
      }
      if (yielding->kind == VehicleKind::kIdm) {
        yielding->target_speed = 0.0;
        yielding->is_yielding = true;
        yielding->yield_timer = 0;
      }
    }
  }
}

}  // namespace rbs::sim
