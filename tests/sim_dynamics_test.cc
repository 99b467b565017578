// highway-env's own unit tests (tests/vehicle/test_dynamics.py, test_control.py,
// test_behavior.py, tests/test_utils.py; reference section 7) with their numbers.
#include <catch2/catch.hpp>

#include <cmath>

#include "sim/collision.h"
#include "sim/road.h"
#include "sim/world.h"

using namespace rbs::sim;

namespace {

constexpr int kFps = 15;
constexpr double kDt = 1.0 / kFps;

Road StraightRoad(int lanes) { return Road(MakeNetwork("straight", lanes), IdmParams{}, false); }

int AddEgo(Road* r, double speed) {
  Vehicle v = r->MakeVehicle(VehicleKind::kEgo, {0, 0}, 0.0, speed);
  TargetSpeeds ts;
  ts.count = 3;
  ts.values[0] = 20;
  ts.values[1] = 25;
  ts.values[2] = 30;
  r->InitMdp(&v, ts);
  return r->AddVehicle(v);
}

}  // namespace

TEST_CASE("dynamics: a vehicle at 20 m/s goes straight 40 m in 2 s") {
  Road r = StraightRoad(1);
  Vehicle v = r.MakeVehicle(VehicleKind::kIdm, {0, 0}, 0.0, 20.0);
  r.AddVehicle(v);
  for (int i = 0; i < 2 * kFps; ++i) r.Step(kDt);
  CHECK(r.vehicle(0).position.x == Approx(40.0));
  CHECK(r.vehicle(0).position.y == Approx(0.0).margin(1e-12));
  CHECK(r.vehicle(0).speed == Approx(20.0));
  CHECK(r.vehicle(0).heading == Approx(0.0).margin(1e-12));
}

TEST_CASE("dynamics: acceleration 1 for 1 s gives 21 m/s; steering 0.5 turns right") {
  Road r = StraightRoad(1);
  r.AddVehicle(r.MakeVehicle(VehicleKind::kIdm, {0, 0}, 0.0, 20.0));
  r.vehicle(0).acceleration = 1.0;
  for (int i = 0; i < kFps; ++i) r.Step(kDt);
  CHECK(r.vehicle(0).speed == Approx(21.0));
  r.vehicle(0).acceleration = 0.0;
  r.vehicle(0).steering = 0.5;
  for (int i = 0; i < kFps; ++i) r.Step(kDt);
  CHECK(r.vehicle(0).position.y > 0.0);
}

TEST_CASE("dynamics: braking with clip(-v, -6, 6) stops within 10 s") {
  Road r = StraightRoad(1);
  r.AddVehicle(r.MakeVehicle(VehicleKind::kIdm, {0, 0}, 0.0, 20.0));
  for (int i = 0; i < 10 * kFps; ++i) {
    r.vehicle(0).acceleration = Clip(-r.vehicle(0).speed, -6, 6);
    r.Step(kDt);
  }
  CHECK(r.vehicle(0).speed == Approx(0.0).margin(0.01));
}

TEST_CASE("dynamics: lane_distance_to is +-10 for vehicles 10 m apart") {
  Road r = StraightRoad(1);
  const Vehicle a = r.MakeVehicle(VehicleKind::kIdm, {0, 0}, 0.0, 20.0);
  const Vehicle b = r.MakeVehicle(VehicleKind::kIdm, {10, 0}, 0.0, 20.0);
  CHECK(r.LaneDistance(a, b) == Approx(10.0));
  CHECK(r.LaneDistance(b, a) == Approx(-10.0));
}

TEST_CASE("collisions: vehicles 4 m apart crash; an obstacle 3 m away crashes; a landmark is hit") {
  Road r = StraightRoad(1);
  r.AddVehicle(r.MakeVehicle(VehicleKind::kIdm, {0, 0}, 0.0, 10.0));
  r.AddVehicle(r.MakeVehicle(VehicleKind::kIdm, {4, 0}, 0.0, 20.0));
  r.AddVehicle(r.MakeVehicle(VehicleKind::kIdm, {20, 0}, 0.0, 10.0));
  r.AddObject(r.MakeObstacle({23, 0}));
  r.AddVehicle(r.MakeVehicle(VehicleKind::kIdm, {40, 0}, 0.0, 10.0));
  Vehicle landmark = r.MakeObstacle({43, 0});
  landmark.solid = false;
  r.AddObject(landmark);
  r.Step(kDt);
  CHECK(r.vehicle(0).crashed);
  CHECK(r.vehicle(1).crashed);
  CHECK(r.vehicle(2).crashed);
  CHECK(r.objects()[0].crashed);
  CHECK_FALSE(r.vehicle(3).crashed);
  CHECK(r.objects()[1].hit);
}

TEST_CASE("collisions: a crash is flagged one frame before overlap (impact look-ahead)") {
  Road r = StraightRoad(1);
  // Gap 0.2 m between bumpers, closing at 10 m/s: overlap would happen within the frame.
  r.AddVehicle(r.MakeVehicle(VehicleKind::kIdm, {0, 0}, 0.0, 20.0));
  r.AddVehicle(r.MakeVehicle(VehicleKind::kIdm, {5.2 + 10.0 * kDt, 0}, 0.0, 10.0));
  r.Step(kDt);
  CHECK_FALSE(r.vehicle(0).crashed);
  CHECK(r.vehicle(0).has_impact);
  r.Step(kDt);
  CHECK(r.vehicle(0).crashed);
  CHECK(r.vehicle(1).crashed);
}

TEST_CASE("crashed vehicles brake exponentially: 20 m/s falls to about 7.1 m/s in 1 s") {
  Road r = StraightRoad(1);
  r.AddVehicle(r.MakeVehicle(VehicleKind::kIdm, {0, 0}, 0.0, 20.0));
  r.vehicle(0).crashed = true;
  for (int i = 0; i < kFps; ++i) {
    r.Act();
    r.Step(kDt);
  }
  CHECK(r.vehicle(0).speed == Approx(20.0 * std::pow(1.0 - kDt, kFps)).epsilon(1e-12));
  CHECK(r.vehicle(0).speed == Approx(7.1).margin(0.05));
}

TEST_CASE("control: a controlled vehicle keeps going straight at 20 m/s") {
  Road r = StraightRoad(1);
  AddEgo(&r, 20.0);
  for (int i = 0; i < 2 * kFps; ++i) {
    r.Act();
    r.Step(kDt);
  }
  CHECK(r.vehicle(0).position.x == Approx(40.0));
  CHECK(r.vehicle(0).position.y == Approx(0.0).margin(1e-9));
  CHECK(r.vehicle(0).speed == Approx(20.0));
}

TEST_CASE("control: LANE_RIGHT reaches y = 4 within 3 s (golden trajectory)") {
  Road r = StraightRoad(2);
  AddEgo(&r, 20.0);
  r.ActEgo(0, Action::kLaneRight);
  CHECK(r.vehicle(0).steering == Approx(0.41007).margin(1e-5));
  double max_heading = 0.0, first_close = -1.0;
  for (int f = 1; f <= 4 * kFps; ++f) {
    r.Act();
    r.Step(kDt);
    const Vehicle& v = r.vehicle(0);
    max_heading = std::max(max_heading, v.heading);
    if (first_close < 0 && std::fabs(v.position.y - 4.0) < 0.1) first_close = f * kDt;
    if (f == 15) {
      CHECK(v.position.x == Approx(19.676).margin(1e-3));
      CHECK(v.position.y == Approx(3.3823).margin(1e-4));
      CHECK(v.heading == Approx(0.0837).margin(1e-4));
    }
    if (f == 30) {
      CHECK(v.position.x == Approx(39.665).margin(1e-3));
      CHECK(v.position.y == Approx(3.9357).margin(1e-4));
    }
    if (f == 45) {
      CHECK(v.position.y == Approx(3.9935).margin(1e-4));
      CHECK(v.position.y == Approx(4.0).margin(1.0));
      CHECK(v.target_lane_index.id == 1);
      CHECK(v.lane_index.id == 1);
      CHECK(v.speed == Approx(20.0));
    }
    if (f == 60) CHECK(v.position.y == Approx(3.9993).margin(1e-4));
  }
  CHECK(max_heading == Approx(0.2308).margin(1e-4));
  CHECK(first_close == Approx(1.867).margin(1e-3));
}

TEST_CASE("control: FASTER from 20 m/s reaches 25 within 3 TAU_ACC") {
  Road r = StraightRoad(1);
  AddEgo(&r, 20.0);
  r.ActEgo(0, Action::kFaster);
  const double expected[4][2] = {{9, 23.268}, {18, 24.400}, {27, 24.792}, {45, 24.975}};
  int k = 0;
  for (int f = 1; f <= 45; ++f) {
    r.Act();
    r.Step(kDt);
    if (k < 4 && f == expected[k][0]) {
      CHECK(r.vehicle(0).speed == Approx(expected[k][1]).margin(1e-3));
      ++k;
    }
  }
  CHECK(r.vehicle(0).lane_index.id == 0);
  CHECK(r.vehicle(0).speed == Approx(25.0).margin(0.5));
}

TEST_CASE("behaviour: an IDM vehicle stops before an obstacle at x = 80") {
  Road r = StraightRoad(1);
  r.AddVehicle(r.MakeVehicle(VehicleKind::kIdm, {0, 0}, 0.0, 20.0));
  r.AddObject(r.MakeObstacle({80, 0}));
  for (int i = 0; i < 10 * kFps; ++i) {
    r.Act();
    r.Step(kDt);
  }
  const Vehicle& v = r.vehicle(0);
  CHECK_FALSE(v.crashed);
  CHECK(v.position.x == Approx(80 - 10.0).margin(1.0));
  CHECK(v.position.x == Approx(70.298).margin(1e-3));
  CHECK(v.speed == Approx(-0.318).margin(1e-3));
  CHECK(v.position.y == Approx(0.0).margin(1e-9));
  CHECK(v.heading == Approx(0.0).margin(1e-9));
}

TEST_CASE("rotated rectangles: highway-env's utils cases") {
  CHECK(RotatedRectanglesIntersect({0, 0}, 2, 1, 0, {0, 1}, 2, 1, 0));
  CHECK_FALSE(RotatedRectanglesIntersect({0, 0}, 2, 1, 0, {0, 2.1}, 2, 1, 0));
  CHECK(RotatedRectanglesIntersect({0, 0}, 2, 1, 0, {1, 1.1}, 2, 1, kPi / 4));
  CHECK_FALSE(RotatedRectanglesIntersect({0, 0}, 2, 1, 0, {3.1, 0}, 2, 1, 0));
}

TEST_CASE("separating axes: overlap, look-ahead and the translation vector") {
  const auto a = RectangleCorners({0, 0}, 5, 2, 0);
  const auto b = RectangleCorners({4, 0}, 5, 2, 0);
  const SatResult r = PolygonsIntersect(a, b, {0, 0}, {0, 0});
  CHECK(r.intersecting);
  CHECK(r.will_intersect);
  CHECK(r.translation.x == Approx(-1.0));  // pushes a away from b
  CHECK(r.translation.y == Approx(0.0).margin(1e-12));
  const auto c = RectangleCorners({5.5, 0}, 5, 2, 0);
  const SatResult s = PolygonsIntersect(a, c, {1.0, 0}, {0, 0});
  CHECK_FALSE(s.intersecting);
  CHECK(s.will_intersect);
  const SatResult t = PolygonsIntersect(a, c, {0.2, 0}, {0, 0});
  CHECK_FALSE(t.will_intersect);
}
