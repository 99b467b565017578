#pragma once
// The road: network + vehicles + obstacles, and one simulation frame (highway_env/road/road.py,
// vehicle/{kinematics,controller,behavior}.py, road/regulation.py at v1.5).
//
// A frame is `Act()` (every vehicle computes its low-level controls from the current state)
// then `Step(dt)` (regulation when enabled, every vehicle integrates, then collision checks in
// list order). Neighbour queries use per-lane lists sorted by the lane coordinate, built lazily
// once per frame from an x-sorted order of all objects; the collision broad phase is a sweep over
// the same x order. Both give exactly the all-pairs results of highway-env.
#include <cmath>
#include <memory>
#include <utility>
#include <vector>

#include "sim/action.h"
#include "sim/random.h"
#include "sim/road_network.h"
#include "sim/vehicle.h"

namespace rbs::sim {

// IDM + MOBIL parameters (behavior.py class constants). Per road, never global: the
// intersection uses distance_wanted 7, comfort_acc_max 6, comfort_acc_min -3.
struct IdmParams {
  double acc_max = 6.0;
  double comfort_acc_max = 3.0;
  double comfort_acc_min = -5.0;
  double distance_wanted = 10.0;  // 5 + LENGTH, centre to centre
  double time_wanted = 1.5;
  double politeness = 0.0;
  double lane_change_min_acc_gain = 0.2;
  double lane_change_max_braking_imposed = 2.0;
  double lane_change_delay = 1.0;
};

class Road {
 public:
  Road() = default;
  Road(std::shared_ptr<const RoadNetwork> network, IdmParams idm, bool regulated);

  const RoadNetwork& network() const { return *network_; }
  const std::shared_ptr<const RoadNetwork>& network_ptr() const { return network_; }
  const IdmParams& idm() const { return idm_; }
  Rng& rng() { return rng_; }
  const Rng& rng() const { return rng_; }

  // Vehicles (ego and IDM, road.vehicles) and obstacles (road.objects), in list order.
  const std::vector<Vehicle>& vehicles() const { return vehicles_; }
  const std::vector<Vehicle>& objects() const { return objects_; }
  // Mutable access marks the derived caches (x order, lane lists) stale.
  Vehicle& vehicle(int i) {
    dirty_ = true;
    return vehicles_[i];
  }
  const Vehicle& vehicle(int i) const { return vehicles_[i]; }

  // Constructors of highway-env: a vehicle at a position (lane = closest lane with heading),
  // an IDM vehicle's default timer (sum(position) * pi) % 1. Not added to the road.
  Vehicle MakeVehicle(VehicleKind kind, Vec2 position, double heading, double speed) const;
  Vehicle MakeOnLane(VehicleKind kind, LaneIndex lane, double s, double speed) const;
  Vehicle MakeObstacle(Vec2 position) const;
  // MDPVehicle: sets target_speeds and speed_index from the current target speed.
  void InitMdp(Vehicle* v, const TargetSpeeds& speeds) const;
  // plan_route_to(destination node).
  void PlanRouteTo(Vehicle* v, int destination) const;
  // Vehicle.create_random (highway-env v1.5) on the road's first edge.
  Vehicle CreateRandom(VehicleKind kind, double speed, int lane_id, double spacing);

  int AddVehicle(const Vehicle& v);  // returns its index
  void AddObject(const Vehicle& v);
  void RemoveVehicle(int i);
  void Clear();

  // MDPVehicle.act(action) on vehicle i (the first frame of a policy step).
  void ActEgo(int i, Action action);
  // road.act(): every vehicle computes its controls.
  void Act();
  // road.step(dt): regulation (every int(1/dt/2) frames when regulated), integration, collisions.
  void Step(double dt);

  // neighbour_vehicles(vehicle i, lane): (front, rear) as combined indices (vehicles first, then
  // objects at vehicles().size() + k), -1 for none. lane default: the vehicle's lane.
  std::pair<int, int> NeighbourVehicles(int i, LaneIndex lane);
  // Object by combined index.
  const Vehicle& Object(int combined) const {
    const int nv = static_cast<int>(vehicles_.size());
    return combined < nv ? vehicles_[combined] : objects_[combined - nv];
  }

  // IDM acceleration of vehicle `ego` (combined index, -1: none) behind `front` (-1: none),
  // with the parameters and delta of vehicle `self`.
  double IdmAcceleration(int self, int ego, int front) const;
  double DesiredGap(int self, int ego, int front) const;
  // lane_distance_to: s(other) - s(self) along self's lane.
  double LaneDistance(const Vehicle& self, const Vehicle& other) const;
  bool OnRoad(const Vehicle& v) const;
  int frame_count() const { return frames_; }

 private:
  struct Entry {
    double s;
    int idx;
  };
  void UpdateLane(Vehicle* v) const;
  void FollowRoad(Vehicle* v);
  double SteeringControl(const Vehicle& v, LaneIndex target) const;
  void IdmAct(int i);
  void ChangeLanePolicy(int i);
  bool Mobil(int i, LaneIndex lane);
  void Integrate(Vehicle* v, double dt) const;
  void Collide(int a, int b, double dt);
  double Diagonal(const Vehicle& v);
  void HandleCollisions(double dt);
  void EnforceRoadRules();
  static constexpr int kPredictionSamples = 11;
  struct Prediction {
    Vec2 p[kPredictionSamples];
    double h[kPredictionSamples];
  };
  void PredictTrajectory(const Vehicle& v, Prediction* out) const;
  bool ConflictPossible(const Vehicle& a, const Prediction& pa, const Vehicle& b,
                        const Prediction& pb) const;
  void PositionHeadingAlongRoute(const Vehicle& v, double s, Vec2* p, double* h) const;
  // The objects on lane `flat` (on_lane with margin 1), sorted by their s on that lane.
  const std::vector<Entry>& LaneList(int flat) {
    if (!dirty_ && lane_stamp_[flat] == stamp_) return lane_lists_[flat];
    return BuildLaneList(flat);
  }
  const std::vector<Entry>& BuildLaneList(int flat);
  void Invalidate() { ++stamp_; }
  void Refresh();
  void SortOrder(bool full);
  int Combined() const { return static_cast<int>(vehicles_.size() + objects_.size()); }
  Vehicle& Mut(int combined);

  std::shared_ptr<const RoadNetwork> network_;
  IdmParams idm_;
  bool regulated_ = false;
  Rng rng_;
  std::vector<Vehicle> vehicles_;
  std::vector<Vehicle> objects_;
  int frames_ = 0;  // RegulatedRoad.steps
  // Caches (derived from positions; rebuilt when stamp_ changes).
  std::uint64_t stamp_ = 1;
  std::vector<int> order_;  // combined indices sorted by position.x
  std::vector<std::vector<Entry>> lane_lists_;
  std::vector<std::uint64_t> lane_stamp_;
  std::vector<std::pair<int, int>> pairs_;
  std::vector<double> diagonals_;  // per combined index, this frame's collision pass
  double diag_length_ = -1.0, diag_width_ = -1.0, diag_value_ = 0.0;  // last diagonal()
  // 2 sqrt(-comfort_acc_max comfort_acc_min), the desired gap's constant denominator.
  double gap_denominator_ = GapDenominator(IdmParams{});
  static double GapDenominator(const IdmParams& p) {
    const double ab = -p.comfort_acc_max * p.comfort_acc_min;
    return 2.0 * std::sqrt(ab);
  }
  int next_label_ = 0;
  bool dirty_ = false;
  struct FreeTerm {
    double speed = -1e300, target = 0, delta = 0, value = 0;
  };
  mutable std::vector<std::array<FreeTerm, 2>> free_cache_;
  std::vector<Prediction> predictions_;  // regulation scratch  // per combined index: IDM free-road term
};

}  // namespace rbs::sim
