// The expert rule library examples/rules/highway.rules: each rule fires on a hand-built
// observation of its mistake and not on a hand-built safe one.
#include <catch2/catch.hpp>

#include <algorithm>
#include <set>

#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "tests/rulebase_test_util.h"

using namespace rbs::rulebase;
using rbs::test::HighwaySchema;

namespace {

// A highway observation built by hand: ego heading +x at `speed`, lanes on both sides.
class Scene {
 public:
  explicit Scene(double speed) : obs_(static_cast<std::size_t>(HighwaySchema().size()), 0.0) {
    Set("ego.present", 1);
    Set("ego.x", 100);
    Set("ego.y", 4);
    Set("ego.vx", speed);
    Set("ego.cos_h", 1);
    Set("lane_left_exists", 1);
    Set("lane_right_exists", 1);
    Set("task_highway", 1);
  }
  // A vehicle at (dx, dy) relative to the ego, absolute speed `speed` along +x (or -x when
  // `oncoming`).
  Scene& Vehicle(double dx, double dy, double speed, bool oncoming = false) {
    const std::string p = "vehicles." + std::to_string(next_++) + ".";
    Set(p + "present", 1);
    Set(p + "x", dx);
    Set(p + "y", dy);
    Set(p + "vx", (oncoming ? -speed : speed) - Get("ego.vx"));
    Set(p + "cos_h", oncoming ? -1 : 1);
    return *this;
  }
  // A vehicle at (dx, dy) heading (cos_h, sin_h) at absolute `speed` along that heading.
  Scene& Heading(double dx, double dy, double speed, double cos_h, double sin_h) {
    const std::string p = "vehicles." + std::to_string(next_++) + ".";
    Set(p + "present", 1);
    Set(p + "x", dx);
    Set(p + "y", dy);
    Set(p + "vx", speed * cos_h - Get("ego.vx"));
    Set(p + "vy", speed * sin_h - Get("ego.vy"));
    Set(p + "cos_h", cos_h);
    Set(p + "sin_h", sin_h);
    return *this;
  }
  Scene& Obstacle(double dx, double dy) {
    Set("obstacles.0.present", 1);
    Set("obstacles.0.x", dx);
    Set("obstacles.0.y", dy);
    return *this;
  }
  Scene& Set(const std::string& name, double v) {
    const int i = HighwaySchema().FlatIndex(name);
    REQUIRE(i >= 0);
    obs_[static_cast<std::size_t>(i)] = v;
    return *this;
  }
  double Get(const std::string& name) const {
    return obs_[static_cast<std::size_t>(HighwaySchema().FlatIndex(name))];
  }
  const std::vector<double>& obs() const { return obs_; }

 private:
  std::vector<double> obs_;
  int next_ = 0;
};

const std::vector<Rule>& Library() {
  static const std::vector<Rule> rules = rbs::test::MustParse(
      rbs::test::ReadSource("examples/rules/highway.rules"), HighwaySchema());
  return rules;
}

std::vector<std::string> Fired(const Scene& s) {
  std::vector<int> idx;
  ExactForbidden(Library(), HighwaySchema(), s.obs(), &idx);
  // The compiled shield agrees on these hand-built scenes.
  ShieldEvaluator eval(CompiledShield::Compile(HighwaySchema(), Library()));
  const ShieldResult r = eval.Evaluate(s.obs(), true);
  CHECK(r.fired == idx);
  std::vector<std::string> names;
  for (int i : idx) names.push_back(Library()[static_cast<std::size_t>(i)].name);
  return names;
}

bool Has(const std::vector<std::string>& v, const std::string& name) {
  return std::find(v.begin(), v.end(), name) != v.end();
}

}  // namespace

TEST_CASE("the expert library parses, every rule has a class and a doc") {
  REQUIRE(Library().size() == 24);
  static const std::set<std::string> kClasses = {"rear_end", "unsafe_lane_change", "no_lane",
                                                 "oncoming", "obstacle", "braking_rear_end",
                                                 "pushed"};
  for (const Rule& r : Library()) {
    INFO(r.name);
    CHECK(kClasses.count(r.mistake_class) == 1);
    CHECK_FALSE(r.doc.empty());
  }
}

TEST_CASE("a free road fires nothing") {
  CHECK(Fired(Scene(25)).empty());
  // Vehicles far away in every lane, at the same speed, do not either.
  CHECK(Fired(Scene(25).Vehicle(150, 0, 25).Vehicle(-150, 0, 25).Vehicle(120, -4, 25)
                  .Vehicle(-120, 4, 25)).empty());
}

// Each case: the rule, a scene of its mistake, a safe scene of the same kind.
TEST_CASE("each library rule fires on its mistake and not on a safe scene") {
  struct Case {
    const char* rule;
    Scene bad, good;
  };
  const std::vector<Case> cases = {
      // 25 m/s behind a 25 m/s leader: FASTER needs 30 + 90 > gap - 1 + 62.5, i.e. gap < 58.5.
      {"rear_end.faster", Scene(25).Vehicle(50, 0.5, 25), Scene(25).Vehicle(70, 0.5, 25)},
      // IDLE: 25 + 62.5 > gap - 1 + 62.5, i.e. gap < 26.
      {"rear_end.idle", Scene(25).Vehicle(28, -0.5, 25), Scene(25).Vehicle(35, -0.5, 25)},
      // SLOWER: 20 + 40 > gap - 1 + 62.5 fails for every gap >= 0 unless the leader is slower.
      {"rear_end.slower", Scene(25).Vehicle(20, 0, 10), Scene(25).Vehicle(20, 0, 25)},
      {"lane_change.left_ahead", Scene(25).Vehicle(20, -4, 20), Scene(25).Vehicle(60, -4, 25)},
      {"lane_change.left_ahead", Scene(25).Vehicle(3, -4, 30), Scene(25).Vehicle(40, -4, 30)},
      {"lane_change.left_behind", Scene(20).Vehicle(-20, -4, 30),
       Scene(20).Vehicle(-20, -4, 10)},
      {"lane_change.right_ahead", Scene(25).Vehicle(20, 4, 20), Scene(25).Vehicle(60, 4, 25)},
      {"lane_change.right_behind", Scene(20).Vehicle(-4, 4, 20), Scene(20).Vehicle(-30, 4, 15)},
      {"no_lane.left", Scene(20).Set("lane_left_exists", 0), Scene(20)},
      {"no_lane.right", Scene(20).Set("lane_right_exists", 0), Scene(20)},
      // HORIZON 2 s. IDLE at 10 m/s towards one at 10 m/s: unsafe when gap < 40 + 10 + 5.
      {"oncoming.ahead", Scene(10).Vehicle(50, 0, 10, true), Scene(10).Vehicle(80, 0, 10, true)},
      {"oncoming.ahead", Scene(10).Vehicle(50, 0.5, 10, true), Scene(10).Vehicle(50, -4, 10, true)},
      // FASTER (15 m/s): gap < 50 + 22.5 + 5; at 70 m IDLE is still allowed (below).
      {"oncoming.faster", Scene(10).Vehicle(70, 0, 10, true), Scene(10).Vehicle(100, 0, 10, true)},
      // SLOWER (5 m/s) does not help when gap < (5 + 10) * 2 + 5: only leaving the lane does.
      {"oncoming.slower", Scene(10).Vehicle(30, 0, 10, true), Scene(10).Vehicle(50, 0, 10, true)},
      // Entering the oncoming lane looks ENTRY_HORIZON = 4 s ahead: gap < 160 + 40 + 5.
      {"oncoming.left", Scene(20).Vehicle(100, -4, 20, true),
       Scene(20).Vehicle(100, -12, 20, true)},
      {"oncoming.right", Scene(20).Vehicle(60, 4, 10, true), Scene(20).Vehicle(-60, 4, 10, true)},
      // Crossing at 9 m/s (an intersection): a vehicle 18 m ahead, 12 m to the right, driving
      // left at 8 m/s reaches the ego's path at t = 1.5 s, when the ego is 4.5 m behind it.
      {"crossing.idle", Scene(9).Heading(18, 12, 8, 0, -1), Scene(9).Heading(18, 30, 8, 0, -1)},
      {"crossing.idle", Scene(9).Heading(18, 12, 8, 0, -1), Scene(9).Heading(18, 12, 8, 0, 1)},
      // 30 m ahead, crossing near t = 2 s: IDLE passes 12 m short of it, FASTER meets it.
      {"crossing.faster", Scene(9).Heading(30, 12.4, 6, 0, -1),
       Scene(9).Heading(30, 12.4, 6, 0, 1)},
      // A static obstacle: IDLE at 20 m/s needs 20 + 40 > gap - 1, i.e. gap < 61.
      {"obstacle.idle", Scene(20).Obstacle(50, 0), Scene(20).Obstacle(80, 0)},
      {"obstacle.faster", Scene(20).Obstacle(80, 1), Scene(20).Obstacle(100, 1)},
      // SLOWER (15 m/s) needs 15 + 22.5 > gap - 1: the ramp's end 30 m ahead, not 60 m.
      {"obstacle.slower", Scene(20).Obstacle(30, 0), Scene(20).Obstacle(60, 0)},
      {"obstacle.left", Scene(20).Obstacle(40, -4), Scene(20).Obstacle(40, -9)},
      {"obstacle.right", Scene(20).Obstacle(40, 4), Scene(20).Obstacle(-40, 4)},
      // Follower 5 m/s faster, 10 m behind the bumper: (5 + 5) + 10 + 1 > 10.
      {"braking_rear_end.slower", Scene(20).Vehicle(-15, 0, 25), Scene(20).Vehicle(-40, 0, 20)},
  };
  for (const Case& c : cases) {
    INFO(c.rule);
    CHECK(Has(Fired(c.bad), c.rule));
    CHECK_FALSE(Has(Fired(c.good), c.rule));
  }
}

TEST_CASE("the speed an action sets decides: crossing and oncoming traffic") {
  // The crossing case where FASTER meets the vehicle and IDLE passes in front of it.
  const auto crossing = Fired(Scene(9).Heading(30, 12.4, 6, 0, -1));
  CHECK(Has(crossing, "crossing.faster"));
  CHECK_FALSE(Has(crossing, "crossing.idle"));
  const auto oncoming = Fired(Scene(10).Vehicle(70, 0, 10, true));
  CHECK(Has(oncoming, "oncoming.faster"));
  CHECK_FALSE(Has(oncoming, "oncoming.ahead"));
  CHECK_FALSE(Has(oncoming, "oncoming.slower"));
  // 150 m from an oncoming vehicle: too close to enter its lane, far enough to stay in it.
  CHECK(Has(Fired(Scene(20).Vehicle(150, -4, 20, true)), "oncoming.left"));
  CHECK_FALSE(Has(Fired(Scene(20).Vehicle(150, 0, 20, true)), "oncoming.ahead"));
}

TEST_CASE("rear-end rules follow the ego's lane around a bend (the u-turn)") {
  // A slow vehicle (5 m/s) 20 m ahead, 5 m to the left, heading turned 30 degrees to the left:
  // on the bend it lies on the circle tangent to the ego (lat = lon tan 15 deg = 5.4 m).
  const double c = 0.8660254, s = -0.5;
  CHECK(Has(Fired(Scene(20).Heading(20, -5, 5, c, s)), "rear_end.idle"));
  // The same place with the ego's heading is the left lane of a straight road.
  CHECK_FALSE(Has(Fired(Scene(20).Heading(20, -5, 5, 1, 0)), "rear_end.idle"));
  // Turned the other way, the vehicle is not on the ego's bend.
  CHECK_FALSE(Has(Fired(Scene(20).Heading(20, -5, 5, c, -s)), "rear_end.idle"));
}

TEST_CASE("lane-change rules follow the neighbouring lane around a bend") {
  // A slow vehicle 20 m ahead, 9.5 m to the left, turned 30 degrees to the left: on the bend it
  // is in the lane left of the ego's, too close to change into.
  const double c = 0.8660254, s = -0.5;
  CHECK(Has(Fired(Scene(20).Heading(20, -9.5, 5, c, s)), "lane_change.left_ahead"));
  // The same place on a straight road is two lanes over.
  CHECK_FALSE(Has(Fired(Scene(20).Heading(20, -9.5, 5, 1, 0)), "lane_change.left_ahead"));
}

TEST_CASE("the junction rules hold the ego before a junction that oncoming traffic crosses") {
  // The ego 20 m before the junction's centre at 9 m/s (the stop line is 11 m from the centre);
  // an oncoming vehicle in the lane to its left, 10 m past the centre, at 9 m/s.
  auto at_junction = [](double dx) {
    return Scene(9).Set("ego.x", -20).Set("ego.y", 2).Set("task_highway", 0)
        .Set("task_intersection", 1).Vehicle(dx, -4, 9, true);
  };
  CHECK(Has(Fired(at_junction(30)), "junction.idle"));
  CHECK(Has(Fired(at_junction(30)), "junction.faster"));
  // It reaches the junction only after JUNCTION_T = 4 s: 10 + 11 + 36 m past the centre.
  CHECK_FALSE(Has(Fired(at_junction(80)), "junction.idle"));
  // Elsewhere than at the intersection the rule does not apply.
  CHECK_FALSE(Has(Fired(at_junction(30).Set("task_intersection", 0).Set("task_highway", 1)),
                  "junction.idle"));
  // Braking stays allowed: the ego waits at the stop line.
  CHECK_FALSE(Has(Fired(at_junction(30)), "rear_end.slower"));
}

TEST_CASE("rules use the ego's heading: a road along -x works the same") {
  // Ego heading -x at 25 m/s, leader 50 m ahead (at dx = -50) at 25 m/s.
  Scene s(0);
  s.Set("ego.vx", -25).Set("ego.cos_h", -1);
  s.Set("vehicles.0.present", 1).Set("vehicles.0.x", -50).Set("vehicles.0.vx", 0)
      .Set("vehicles.0.cos_h", -1);
  CHECK(Has(Fired(s), "rear_end.faster"));
  s.Set("vehicles.0.x", -70);
  CHECK_FALSE(Has(Fired(s), "rear_end.faster"));
}

TEST_CASE("the braking-distance form versus the paper's printed inequality (sign slip)") {
  // The printed form, (v_r + 5) - (v_r + 5)^2/10 < d + 6 - v_f^2/10, written as a rule.
  const auto slipped = rbs::test::MustParse(
      "rule printed: forbid faster when exists v in vehicles: abs(v.y) < 2 and v.x > 0 and "
      "(ego.vx + 5) - (ego.vx + 5)^2 / 10 < v.x + 6 - (ego.vx + v.vx)^2 / 10",
      HighwaySchema());
  // A leader 200 m ahead at the same speed is no danger: the library rule agrees, the slipped
  // form forbids accelerating anyway.
  const Scene far = Scene(25).Vehicle(200, 0, 25);
  CHECK_FALSE(Has(Fired(far), "rear_end.faster"));
  CHECK(EvaluateExact(slipped[0], HighwaySchema(), far.obs()));
  // 20 m behind a leader at the same speed is a danger for both.
  const Scene close = Scene(25).Vehicle(20, 0, 25);
  CHECK(Has(Fired(close), "rear_end.faster"));
  // RSS stopping distance golden value (ad-rss-lib PhysicsUnitTestsStoppingDistance): 100 km/h
  // at 6 m/s^2 stops in 64.3 m.
  const auto stop = rbs::test::MustParse(
      "def stop(u) = max(u, 0)^2 / (2 * 6)\nrule s: forbid idle when stop(ego.vx) > 64.30 and "
      "stop(ego.vx) < 64.31", HighwaySchema());
  CHECK(EvaluateExact(stop[0], HighwaySchema(), Scene(100 / 3.6).obs()));
}
