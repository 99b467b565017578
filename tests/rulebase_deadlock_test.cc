// The deadlock semantics of a rule base (rulebase/deadlock.h): the least severe actions, and
// among them the least violated one, on hand-built deadlocks; ViolationDepth's sign against
// exact evaluation on the expert library.
#include <cmath>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "rulebase/deadlock.h"
#include "rulebase/eval_exact.h"
#include "tests/rulebase_test_util.h"

namespace {

using namespace rbs::rulebase;

// Toy schema (tests/rulebase_test_util.h): me.x, me.speed, cars[3] (present, x, v, fast), wet,
// limit; actions go (0), stop (1), turn (2).
std::vector<double> ToyObs(double speed, bool wet) {
  const Schema& s = rbs::test::ToySchema();
  std::vector<double> obs(static_cast<std::size_t>(s.size()), 0.0);
  obs[static_cast<std::size_t>(s.FlatIndex("me.speed"))] = speed;
  obs[static_cast<std::size_t>(s.FlatIndex("wet"))] = wet ? 1 : 0;
  return obs;
}

std::vector<int> Fired(const std::vector<Rule>& rules, const std::vector<double>& obs) {
  std::vector<int> fired;
  (void)ExactForbidden(rules, rbs::test::ToySchema(), obs, &fired);
  return fired;
}

}  // namespace

TEST_CASE("a hand-built deadlock: the least severe actions, then the least violated one") {
  const Schema& s = rbs::test::ToySchema();
  const std::vector<Rule> rules = rbs::test::MustParse(R"(
rule fast: forbid go when me.speed > 20
rule faster: forbid stop when me.speed > 30
rule slippery: forbid turn when wet severity 5
)", s);
  const std::vector<double> obs = ToyObs(35, true);
  const std::vector<int> fired = Fired(rules, obs);
  REQUIRE(fired.size() == 3);  // every action forbidden

  const DeadlockChoice c = ChooseInDeadlock(rules, fired, 0b111);
  CHECK(c.allowed == 0b011);  // go and stop (severity 1), never turn (5)
  CHECK(c.severity == 1);
  CHECK(c.resolved());

  // Depths as fractions of each comparison's range (me.speed in [0, 50]): fast 15/50,
  // faster 5/50; the bool feature scores +inf.
  CHECK(ViolationDepth(rules[0], s, obs) == Approx(0.3));
  CHECK(ViolationDepth(rules[1], s, obs) == Approx(0.1));
  CHECK(std::isinf(ViolationDepth(rules[2], s, obs)));

  double depth = 0;
  CHECK(LeastViolated(rules, fired, s, obs, c.allowed, -1, &depth) == 1);  // stop: 0.1 < 0.3
  CHECK(depth == Approx(0.1));
  // Only among the actions given: the severity choice comes first.
  CHECK(LeastViolated(rules, fired, s, obs, 0b101) == 0);
  CHECK(LeastViolated(rules, fired, s, obs, 0) == -1);
}

TEST_CASE("least violated: ties go to the preferred action, then to the lowest index") {
  const Schema& s = rbs::test::ToySchema();
  const std::vector<Rule> rules = rbs::test::MustParse(R"(
rule a: forbid go when me.speed > 20
rule b: forbid stop when me.speed > 20
rule c: forbid turn when me.speed > 20
)", s);
  const std::vector<double> obs = ToyObs(40, false);
  const std::vector<int> fired = Fired(rules, obs);
  CHECK(LeastViolated(rules, fired, s, obs, 0b111, 1) == 1);
  CHECK(LeastViolated(rules, fired, s, obs, 0b111, 2) == 2);
  CHECK(LeastViolated(rules, fired, s, obs, 0b111, -1) == 0);
  CHECK(LeastViolated(rules, fired, s, obs, 0b101, 1) == 0);  // the preferred one not among them
  // An action no fired rule forbids is the least violated (-inf).
  double depth = 0;
  CHECK(LeastViolated(rules, {fired.data(), 2}, s, obs, 0b111, 0, &depth) == 2);
  CHECK(depth == -std::numeric_limits<double>::infinity());
}

TEST_CASE("violation depth: exists takes the deepest slot, and conditions compose by min/max") {
  const Schema& s = rbs::test::ToySchema();
  const std::vector<Rule> rules = rbs::test::MustParse(R"(
rule near: forbid go when exists c in cars: c.x > me.x and c.x < me.x + 10
rule either: forbid stop when me.speed > 40 or me.speed < 10
rule never: forbid turn when not (me.speed >= 0)
)", s);
  std::vector<double> obs = ToyObs(25, false);
  auto set = [&](const std::string& name, double v) {
    obs[static_cast<std::size_t>(s.FlatIndex(name))] = v;
  };
  set("cars.0.present", 1);
  set("cars.0.x", 8);  // 8 ahead: margins 8 and 2 (of widths 400 and 400): min 2/400
  set("cars.1.present", 1);
  set("cars.1.x", 5);  // margins 5 and 5: 5/400, the deepest slot
  set("cars.2.x", 4);  // not present: ignored
  CHECK(ViolationDepth(rules[0], s, obs) == Approx(5.0 / 400));
  CHECK(EvaluateExact(rules[0], s, obs));
  // speed 25: 40 - 25 = 15 short of the first, 25 - 10 = 15 short of the second: -15/50.
  CHECK(ViolationDepth(rules[1], s, obs) == Approx(-0.3));
  CHECK(ViolationDepth(rules[2], s, obs) == Approx(-0.5));
  set("cars.1.present", 0);
  set("cars.0.present", 0);
  CHECK(ViolationDepth(rules[0], s, obs) == -std::numeric_limits<double>::infinity());
  std::vector<double> short_obs(3, 0.0);
  CHECK_THROWS_AS(ViolationDepth(rules[0], s, short_obs), std::invalid_argument);
}

TEST_CASE("violation depth is positive where a library rule fires and negative where it does not") {
  const Schema& s = rbs::test::HighwaySchema();
  const std::vector<Rule> rules =
      rbs::test::MustParse(rbs::test::ReadSource("examples/rules/highway.rules"), s);
  std::mt19937_64 rng(7);
  int fired = 0, checked = 0;
  for (int n = 0; n < 3000; ++n) {
    std::vector<double> obs(static_cast<std::size_t>(s.size()));
    for (int i = 0; i < s.size(); ++i) {
      const FlatFeature& f = s.flat()[static_cast<std::size_t>(i)];
      // Near the ego (a quarter of each range around its middle), so that rules fire.
      const double mid = (f.lo + f.hi) / 2, half = (f.hi - f.lo) / 8;
      obs[static_cast<std::size_t>(i)] =
          f.type == FeatureType::kBool
              ? static_cast<double>(rng() % 2)
              : std::uniform_real_distribution<double>(mid - half, mid + half)(rng);
    }
    for (const Rule& r : rules) {
      const double d = ViolationDepth(r, s, obs);
      if (std::fabs(d) < 1e-12) continue;  // on a boundary: either answer
      const bool fires = EvaluateExact(r, s, obs);
      INFO(r.name << " depth " << d);
      CHECK(fires == (d > 0));
      fired += fires ? 1 : 0;
      ++checked;
    }
  }
  CHECK(fired > 100);  // the sample reaches the rules' firing regions
  CHECK(checked > 50000);
}
