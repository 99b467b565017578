// Road: construction, the frame loop, neighbour lists and collisions (highway_env/road/road.py,
// vehicle/objects.py and vehicle/kinematics.py at v1.5).
#include "sim/road.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "sim/collision.h"

namespace rbs::sim {

Road::Road(std::shared_ptr<const RoadNetwork> network, IdmParams idm, bool regulated)
    : network_(std::move(network)), idm_(idm), regulated_(regulated),
      gap_denominator_(GapDenominator(idm)) {
  lane_lists_.resize(network_->LaneCount());
  lane_stamp_.assign(network_->LaneCount(), 0);
}

void Road::UpdateLane(Vehicle* v) const {
  LaneCoordinates c;
  v->lane =
      network_->ClosestLane(v->position, v->heading, !v->is_obstacle(), v->lane, &c, &v->polar);
  v->lane_index = network_->IndexOf(v->lane);
  v->lane_s = c.s;
  v->lane_r = c.r;
}

Vehicle Road::MakeVehicle(VehicleKind kind, Vec2 position, double heading, double speed) const {
  Vehicle v;
  v.kind = kind;
  v.position = position;
  v.SetHeading(heading);
  v.speed = speed;
  UpdateLane(&v);
  v.target_lane_index = v.lane_index;
  v.target_speed = speed;
  if (kind == VehicleKind::kIdm) {
    // IDMVehicle.__init__: timer = (sum(position) * pi) % LANE_CHANGE_DELAY.
    v.timer = PyMod((position.x + position.y) * kPi, idm_.lane_change_delay);
  }
  return v;
}

Vehicle Road::MakeOnLane(VehicleKind kind, LaneIndex lane, double s, double speed) const {
  const Lane& l = network_->GetLane(lane);
  return MakeVehicle(kind, l.Position(s, 0.0), l.HeadingAt(s), speed);
}

Vehicle Road::MakeObstacle(Vec2 position) const {
  Vehicle v;
  v.kind = VehicleKind::kObstacle;
  v.length = v.width = Vehicle::kObstacleSize;
  v.position = position;
  UpdateLane(&v);
  v.target_lane_index = v.lane_index;
  return v;
}

void Road::InitMdp(Vehicle* v, const TargetSpeeds& speeds) const {
  v->kind = VehicleKind::kEgo;
  v->target_speeds = speeds;
  v->speed_index = speeds.count > 1 ? SpeedToIndex(speeds, v->target_speed) : 0;
  v->target_speed = speeds.values[v->speed_index];
}

void Road::PlanRouteTo(Vehicle* v, int destination) const {
  const std::vector<int> path = network_->ShortestPath(v->lane_index.to, destination);
  v->route.clear();
  v->route.push_back(v->lane_index);
  for (size_t i = 0; i + 1 < path.size(); ++i) v->route.push_back({path[i], path[i + 1], -1});
  v->has_route = true;
}

Vehicle Road::CreateRandom(VehicleKind kind, double speed, int lane_id, double spacing) {
  const int from = network_->IndexOf(0).from;
  const std::vector<int>& tos = network_->NextNodes(from);
  const int to = tos[tos.size() == 1 ? 0 : rng_.UniformInt(static_cast<int>(tos.size()))];
  const int n_lanes = network_->EdgeLaneCount(from, to);
  const int id = lane_id >= 0 ? lane_id : rng_.UniformInt(n_lanes);
  const Lane& lane = network_->GetLane({from, to, id});
  if (speed < 0.0) speed = rng_.Uniform(0.7 * lane.speed_limit(), 0.8 * lane.speed_limit());
  const double default_spacing = 12.0 + 1.0 * speed;
  const double offset = spacing * default_spacing * std::exp(-5.0 / 40.0 * n_lanes);
  double x0 = 3.0 * offset;
  if (!vehicles_.empty()) {
    x0 = lane.LocalCoordinates(vehicles_[0].position).s;
    for (const Vehicle& v : vehicles_) x0 = std::max(x0, lane.LocalCoordinates(v.position).s);
  }
  x0 += offset * rng_.Uniform(0.9, 1.1);
  return MakeVehicle(kind, lane.Position(x0, 0.0), lane.HeadingAt(x0), speed);
}

int Road::AddVehicle(const Vehicle& v) {
  vehicles_.push_back(v);
  vehicles_.back().label = next_label_++;
  Invalidate();
  SortOrder(true);
  return static_cast<int>(vehicles_.size()) - 1;
}

void Road::AddObject(const Vehicle& v) {
  objects_.push_back(v);
  objects_.back().label = next_label_++;
  Invalidate();
  SortOrder(true);
}

void Road::RemoveVehicle(int i) {
  vehicles_.erase(vehicles_.begin() + i);
  Invalidate();
  SortOrder(true);
}

void Road::Clear() {
  vehicles_.clear();
  objects_.clear();
  frames_ = 0;
  next_label_ = 0;
  Invalidate();
  SortOrder(true);
}

Vehicle& Road::Mut(int combined) {
  const int nv = static_cast<int>(vehicles_.size());
  return combined < nv ? vehicles_[combined] : objects_[combined - nv];
}

// order_: every object (combined index) by position.x; insertion sort keeps it cheap because
// positions change little between frames.
void Road::SortOrder(bool full) {
  const int n = Combined();
  if (static_cast<int>(free_cache_.size()) != n) free_cache_.assign(n, {FreeTerm{}, FreeTerm{}});
  if (full || static_cast<int>(order_.size()) != n) {
    order_.resize(n);
    for (int i = 0; i < n; ++i) order_[i] = i;
  }
  for (int i = 1; i < n; ++i) {
    const int cur = order_[i];
    const double x = Object(cur).position.x;
    int j = i - 1;
    while (j >= 0 && Object(order_[j]).position.x > x) {
      order_[j + 1] = order_[j];
      --j;
    }
    order_[j + 1] = cur;
  }
}

// After direct edits through vehicle(i): the lane stays (as in highway-env, it is updated by
// step), the derived coordinates and orders follow the new positions.
void Road::Refresh() {
  dirty_ = false;
  for (Vehicle& v : vehicles_) {
    if (v.lane < 0) continue;
    const LaneCoordinates c = network_->lane(v.lane).LocalCoordinates(v.position, &v.polar);
    v.lane_s = c.s;
    v.lane_r = c.r;
  }
  Invalidate();
  SortOrder(false);
}

// LaneList's slow path: refreshes the derived state if needed and rebuilds the list.
const std::vector<Road::Entry>& Road::BuildLaneList(int flat) {
  if (dirty_) Refresh();
  std::vector<Entry>& list = lane_lists_[flat];
  if (lane_stamp_[flat] == stamp_) return list;
  lane_stamp_[flat] = stamp_;
  list.clear();
  const Lane& lane = network_->lane(flat);
  const double max_r = lane.width() / 2.0 + 1.0;
  const bool circular = lane.kind() == LaneKind::kCircular;
  for (int idx : order_) {
    const Vehicle& o = Object(idx);
    if (circular && lane.AbsLateral(o.position, &o.polar) > max_r) continue;  // not on_lane
    const LaneCoordinates c = lane.LocalCoordinates(o.position, &o.polar);
    if (lane.OnLane(c, 1.0)) list.push_back({c.s, idx});
  }
  if (!lane.along_plus_x()) {
    std::sort(list.begin(), list.end(), [](const Entry& a, const Entry& b) { return a.s < b.s; });
  }
  return list;
}

// Road.neighbour_vehicles: front = smallest s_v >= s (ties: the later object in list order),
// rear = largest s_v < s (ties: the earlier object).
std::pair<int, int> Road::NeighbourVehicles(int i, LaneIndex lane_index) {
  if (!lane_index.valid()) lane_index = vehicles_[i].lane_index;
  const int flat = network_->Flat(lane_index);
  if (flat < 0) return {-1, -1};
  const std::vector<Entry>& list = LaneList(flat);
  if (dirty_) Refresh();
  const Vehicle& self = vehicles_[i];
  const double s =
      flat == self.lane ? self.lane_s
                        : network_->lane(flat).LocalCoordinates(self.position, &self.polar).s;
  const auto it = std::lower_bound(list.begin(), list.end(), s,
                                   [](const Entry& e, double v) { return e.s < v; });
  int front = -1;
  double s_front = 0.0;
  for (auto f = it; f != list.end(); ++f) {
    if (f->idx == i) continue;
    if (front >= 0 && f->s != s_front) break;
    if (front < 0 || f->idx > front) front = f->idx;
    s_front = f->s;
  }
  int rear = -1;
  double s_rear = 0.0;
  for (auto r = it; r != list.begin();) {
    --r;
    if (r->idx == i) continue;
    if (rear >= 0 && r->s != s_rear) break;
    if (rear < 0 || r->idx < rear) rear = r->idx;
    s_rear = r->s;
  }
  return {front, rear};
}

double Road::LaneDistance(const Vehicle& self, const Vehicle& other) const {
  const Lane& lane = network_->lane(self.lane);
  const double s_self = dirty_ ? lane.LocalCoordinates(self.position, &self.polar).s : self.lane_s;
  return lane.LocalCoordinates(other.position, &other.polar).s - s_self;
}

bool Road::OnRoad(const Vehicle& v) const { return network_->lane(v.lane).OnLane(v.position); }

// Vehicle.step (kinematics.py): explicit Euler kinematic bicycle, impact applied here.
void Road::Integrate(Vehicle* v, double dt) const {
  if (v->kind == VehicleKind::kIdm) v->timer += dt;
  if (v->crashed) {
    v->steering = 0.0;
    v->acceleration = -1.0 * v->speed;
  }
  if (v->speed > Vehicle::kMaxSpeed) {
    v->acceleration = std::min(v->acceleration, 1.0 * (Vehicle::kMaxSpeed - v->speed));
  } else if (v->speed < -Vehicle::kMaxSpeed) {
    v->acceleration = std::max(v->acceleration, 1.0 * (-Vehicle::kMaxSpeed - v->speed));
  }
  if (v->steering == 0.0) {
    // beta = atan(tan(0) / 2) = 0 exactly: same numbers without the trigonometry.
    v->position.x += v->speed * v->cos_h * dt;
    v->position.y += v->speed * v->sin_h * dt;
    if (v->has_impact) {
      v->position = v->position + v->impact;
      v->crashed = true;
      v->has_impact = false;
    }
  } else {
    const double beta = std::atan(1.0 / 2.0 * std::tan(v->steering));
    const double c = std::cos(v->heading + beta), s = std::sin(v->heading + beta);
    v->position.x += v->speed * c * dt;
    v->position.y += v->speed * s * dt;
    if (v->has_impact) {
      v->position = v->position + v->impact;
      v->crashed = true;
      v->has_impact = false;
    }
    v->SetHeading(v->heading + v->speed * std::sin(beta) / (v->length / 2.0) * dt);
  }
  v->speed += v->acceleration * dt;
  UpdateLane(v);
}

void Road::Step(double dt) {
  ++frames_;
  if (regulated_) {
    const int every = static_cast<int>(1.0 / dt / 2.0);
    if (every > 0 && frames_ % every == 0) EnforceRoadRules();
  }
  for (Vehicle& v : vehicles_) Integrate(&v, dt);
  dirty_ = false;
  Invalidate();
  SortOrder(false);
  HandleCollisions(dt);
}

// RoadObject.handle_collisions + _is_colliding for the pair (a, b), a before b in list order.
void Road::Collide(int a, int b, double dt) {
  Vehicle& self = Mut(a);
  Vehicle& other = Mut(b);
  if (!(self.check_collisions || other.check_collisions)) return;
  if (!(self.collidable && other.collidable)) return;
  if (Norm(other.position - self.position) >
      (diagonals_[a] + diagonals_[b]) / 2.0 + self.speed * dt) {
    return;
  }
  const SatResult r = PolygonsIntersect(
      RectangleCorners(self.position, self.length, self.width, self.cos_h, self.sin_h),
      RectangleCorners(other.position, other.length, other.width, other.cos_h, other.sin_h),
      self.velocity() * dt, other.velocity() * dt);
  if (r.will_intersect && self.solid && other.solid) {
    if (other.is_obstacle()) {
      self.impact = r.translation;
      self.has_impact = true;
    } else if (self.is_obstacle()) {
      other.impact = r.translation;
      other.has_impact = true;
    } else {
      self.impact = r.translation * 0.5;
      other.impact = r.translation * -0.5;
      self.has_impact = other.has_impact = true;
    }
  }
  if (r.intersecting) {
    if (self.solid && other.solid) self.crashed = other.crashed = true;
    if (!self.solid) self.hit = true;
    if (!other.solid) other.hit = true;
  }
}

// v.diagonal(), computed again only when the size differs from the last vehicle's.
double Road::Diagonal(const Vehicle& v) {
  if (v.length != diag_length_ || v.width != diag_width_) {
    diag_length_ = v.length;
    diag_width_ = v.width;
    diag_value_ = v.diagonal();
  }
  return diag_value_;
}

// Sort-and-sweep broad phase along x, then the exact test in highway-env's pair order.
void Road::HandleCollisions(double dt) {
  const int nv = static_cast<int>(vehicles_.size());
  const int n = Combined();
  double max_diag = 0.0, max_speed = 0.0;
  diagonals_.resize(n);
  for (int i = 0; i < n; ++i) {
    const Vehicle& v = Object(i);
    diagonals_[i] = Diagonal(v);
    max_diag = std::max(max_diag, diagonals_[i]);
    max_speed = std::max(max_speed, std::fabs(v.speed));
  }
  const double bound = max_diag + max_speed * std::fabs(dt) + 1e-9;
  pairs_.clear();
  for (int k = 0; k < n; ++k) {
    const int a = order_[k];
    const double xa = Object(a).position.x;
    for (int m = k + 1; m < n; ++m) {
      const int b = order_[m];
      if (Object(b).position.x - xa > bound) break;
      const int i = std::min(a, b), j = std::max(a, b);
      if (i >= nv) continue;  // obstacle pairs are never checked
      if (!Object(i).check_collisions && !Object(j).check_collisions) continue;
      pairs_.emplace_back(i, j);
    }
  }
  std::sort(pairs_.begin(), pairs_.end());
  for (const auto& [i, j] : pairs_) Collide(i, j, dt);
}

}  // namespace rbs::sim
