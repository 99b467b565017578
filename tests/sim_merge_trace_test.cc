// The deterministic merge trace of highway-env v1.5 (reference section 9): ego and merger
// positions, speeds and lanes at steps 1-12 and the rewards, within 0.01.
#include <catch2/catch.hpp>

#include "sim/world.h"

using namespace rbs::sim;

TEST_CASE("merge golden trace (v1.5 placement, IDLE, 15 Hz)") {
  Config c = DefaultConfig(TaskId::kMerge);
  c.randomize = false;  // v1.5: fixed traffic, DELTA = 4
  c.target_speeds = {20, 25, 30};
  World w(TaskId::kMerge, c);
  w.Reset(1);
  const Road& r = w.road();
  REQUIRE(r.vehicles().size() == 5);
  CHECK(r.vehicle(1).timer == Approx(0.7433).margin(1e-4));
  CHECK(r.vehicle(2).timer == Approx(0.4779).margin(1e-4));
  CHECK(r.vehicle(3).timer == Approx(0.7080).margin(1e-4));
  CHECK(r.vehicle(4).timer == Approx(0.1283).margin(1e-4));
  struct Row {
    int step;
    double ex, ey, ev, mx, my, mv;
    const char* lane;
    double reward;
  };
  const Row rows[] = {
      {1, 60, 4, 30, 131.08, 14.50, 22.26, "j,k,0", 1.0},
      {3, 120, 4, 30, 179.15, 12.64, 25.75, "k,b,0", 1.0},
      {5, 180, 4, 30, 232.62, 7.92, 26.97, "b,c,2", 0.9719},
      {7, 240, 4, 30, 274.95, 8.00, 14.97, "b,c,2", 0.8608},
      {9, 300, 4, 30, 294.83, 8.00, 5.51, "b,c,2", 0.7733},
      {11, 360, 4, 30, 300.32, 4.95, 4.47, "b,c,1", 1.0},
      {12, 390, 4, 30, 306.15, 4.36, 7.46, "b,c,1", 1.0},
  };
  int next = 0;
  for (int step = 1; step <= 12; ++step) {
    const StepResult res = w.Step(Action::kIdle);
    if (rows[next].step != step) {
      CHECK_FALSE(res.terminated);
      continue;
    }
    const Row& row = rows[next++];
    const Vehicle& ego = r.vehicle(0);
    const Vehicle& m = r.vehicle(4);
    INFO("step " << step);
    CHECK(ego.position.x == Approx(row.ex).margin(0.01));
    CHECK(ego.position.y == Approx(row.ey).margin(0.01));
    CHECK(ego.speed == Approx(row.ev).margin(0.01));
    CHECK(m.position.x == Approx(row.mx).margin(0.01));
    CHECK(m.position.y == Approx(row.my).margin(0.01));
    CHECK(m.speed == Approx(row.mv).margin(0.01));
    CHECK(r.network().Describe(m.lane_index) == row.lane);
    CHECK(res.reward == Approx(row.reward).margin(1e-4));
    CHECK_FALSE(res.crashed);
    CHECK(res.terminated == (step == 12));
  }
}
