// Neighbour-vehicle cases (after tests/road/test_neighbour_vehicles.py: same segment, none,
// only front, only rear, the closer vehicle, other lanes ignored) checked against a brute-force
// scan over all objects, which is what highway-env v1.5 does.
#include <catch2/catch.hpp>

#include "sim/random.h"
#include "sim/road.h"
#include "sim/world.h"

using namespace rbs::sim;

namespace {

Road Straight(int lanes) { return Road(MakeNetwork("straight", lanes), IdmParams{}, false); }
int Add(Road* r, double x, double y) {
  return r->AddVehicle(r->MakeVehicle(VehicleKind::kIdm, {x, y}, 0.0, 20.0));
}

// Road.neighbour_vehicles of highway-env v1.5, literally.
std::pair<int, int> BruteForce(const Road& r, int i, LaneIndex li) {
  const Lane& lane = r.network().GetLane(li);
  const double s = lane.LocalCoordinates(r.vehicle(i).position).s;
  int front = -1, rear = -1;
  double s_front = 0, s_rear = 0;
  const int n = static_cast<int>(r.vehicles().size() + r.objects().size());
  for (int k = 0; k < n; ++k) {
    if (k == i) continue;
    const LaneCoordinates c = lane.LocalCoordinates(r.Object(k).position);
    if (!lane.OnLane(c, 1.0)) continue;
    if (s <= c.s && (front < 0 || c.s <= s_front)) {
      s_front = c.s;
      front = k;
    }
    if (c.s < s && (rear < 0 || c.s > s_rear)) {
      s_rear = c.s;
      rear = k;
    }
  }
  return {front, rear};
}

}  // namespace

TEST_CASE("neighbours: front and rear on the same segment") {
  Road r = Straight(1);
  const int ego = Add(&r, 50, 0);
  const int front = Add(&r, 80, 0);
  const int rear = Add(&r, 20, 0);
  CHECK(r.NeighbourVehicles(ego, {}) == std::make_pair(front, rear));
}

TEST_CASE("neighbours: none, only front, only rear") {
  Road r = Straight(1);
  const int ego = Add(&r, 50, 0);
  CHECK(r.NeighbourVehicles(ego, {}) == std::make_pair(-1, -1));
  const int front = Add(&r, 60, 0);
  CHECK(r.NeighbourVehicles(ego, {}) == std::make_pair(front, -1));
  Road q = Straight(1);
  const int e2 = Add(&q, 50, 0);
  const int rear = Add(&q, 10, 0);
  CHECK(q.NeighbourVehicles(e2, {}) == std::make_pair(-1, rear));
}

TEST_CASE("neighbours: the closest vehicle wins; other lanes are ignored unless within margin") {
  Road r = Straight(3);
  const int ego = Add(&r, 50, 4);
  Add(&r, 100, 4);
  const int near_front = Add(&r, 70, 4);
  Add(&r, 55, 0);  // lane 0: not on lane 1
  Add(&r, 52, 8);  // lane 2
  const int straddling = Add(&r, 58, 6.9);  // |r| = 2.9 <= 2 + 1: counts on lane 1
  const auto [f, b] = r.NeighbourVehicles(ego, {});
  CHECK(f == straddling);
  CHECK(b == -1);
  r.vehicle(straddling).position = {58, 7.1};  // |r| = 3.1: no longer on lane 1
  CHECK(r.NeighbourVehicles(ego, {}).first == near_front);
}

TEST_CASE("neighbours: per-lane sorted lists agree with the all-pairs scan (random scenes)") {
  Rng rng(7);
  for (int scene = 0; scene < 30; ++scene) {
    Road r = Straight(4);
    const int n = 5 + rng.UniformInt(40);
    for (int k = 0; k < n; ++k) {
      // Some vehicles share x exactly to exercise ties.
      const double x = k % 7 == 0 ? 100.0 : rng.Uniform(0, 400);
      Add(&r, x, rng.Uniform(-2, 14));
    }
    if (scene % 3 == 0) r.AddObject(r.MakeObstacle({rng.Uniform(0, 400), 4}));
    const RoadNetwork& net = r.network();
    for (int i = 0; i < n; ++i) {
      for (int l = 0; l < 4; ++l) {
        const LaneIndex li = net.IndexOf(l);
        INFO("scene " << scene << " vehicle " << i << " lane " << l);
        CHECK(r.NeighbourVehicles(i, li) == BruteForce(r, i, li));
      }
    }
  }
}

TEST_CASE("neighbours: curved lanes (u-turn and intersection) agree with the all-pairs scan") {
  for (const char* task : {"u_turn", "intersection"}) {
    World w = World::Create(task, std::nullopt).value();
    for (std::uint64_t seed = 0; seed < 5; ++seed) {
      w.Reset(seed);
      for (int step = 0; step < 4; ++step) {
        Road r = w.road();
        const int n = static_cast<int>(r.vehicles().size());
        for (int i = 0; i < n; ++i) {
          for (int l = 0; l < r.network().LaneCount(); ++l) {
            const LaneIndex li = r.network().IndexOf(l);
            INFO(task << " seed " << seed << " vehicle " << i << " lane " << l);
            CHECK(r.NeighbourVehicles(i, li) == BruteForce(r, i, li));
          }
        }
        w.Step(Action::kIdle);
      }
    }
  }
}
