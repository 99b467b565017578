// The compiled shield fails safe on observations outside the schema's domain (issue 13): a
// non-finite or out-of-range feature is reported (which one, which value) and answered with
// every action forbidden, on every evaluation path.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "rulebase/compiled.h"
#include "tests/rulebase_test_util.h"

using namespace rbs::rulebase;
using rbs::test::HighwaySchema;
using rbs::test::MustParse;
using rbs::test::ToySchema;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

const char* kRules = R"(
rule ahead: forbid faster when exists v in vehicles: v.x > 0 and v.x < 20 and abs(v.y) < 2
rule fast: forbid slower when not (ego.vx < 40)
)";

int Index(const std::string& name) { return HighwaySchema().FlatIndex(name); }

// The ego at 25 m/s with a vehicle 10 m ahead in its lane.
std::vector<double> VehicleAheadObs() {
  std::vector<double> obs(static_cast<std::size_t>(HighwaySchema().size()), 0.0);
  auto set = [&](const std::string& name, double v) {
    obs[static_cast<std::size_t>(Index(name))] = v;
  };
  set("ego.present", 1);
  set("ego.vx", 25);
  set("ego.cos_h", 1);
  set("vehicles.0.present", 1);
  set("vehicles.0.x", 10);
  set("vehicles.0.cos_h", 1);
  return obs;
}

std::shared_ptr<const CompiledShield> Shield() {
  return CompiledShield::Compile(HighwaySchema(), MustParse(kRules, HighwaySchema()));
}

std::uint32_t Bit(const std::string& action) {
  return 1u << HighwaySchema().ActionIndex(action);
}

}  // namespace

TEST_CASE("bad input: the issue's cases, NaN in a vehicle's x or in ego.vx, forbid everything") {
  ShieldEvaluator eval(Shield());
  const std::uint32_t all = AllForbidden(HighwaySchema());
  CHECK(all == 0x1fu);
  std::vector<double> obs = VehicleAheadObs();
  CHECK(eval.Forbidden(obs) == Bit("faster"));
  CHECK(eval.refused() == 0);
  CHECK(eval.last_refused().valid());
  // The vehicle's x is NaN: every comparison with it is false, so `ahead` would not fire.
  obs[static_cast<std::size_t>(Index("vehicles.0.x"))] = kNaN;
  CHECK(eval.Forbidden(obs) == all);
  CHECK(eval.refused() == 1);
  CHECK(eval.last_refused().feature == Index("vehicles.0.x"));
  CHECK(std::isnan(eval.last_refused().value));
  CHECK(eval.last_refused().Describe(HighwaySchema()) ==
        "feature 'vehicles.0.x' is nan, outside its range [-200, 200]");
  // A NaN ego.vx makes `not (ego.vx < 40)` true: refused too, and no rule counts as fired.
  obs = VehicleAheadObs();
  obs[static_cast<std::size_t>(Index("ego.vx"))] = kNaN;
  for (bool all_rules : {false, true}) {
    const ShieldResult r = eval.Evaluate(obs, all_rules);
    CHECK(r.forbidden == all);
    CHECK(r.fired.empty());
    CHECK(r.bad_input.feature == Index("ego.vx"));
    CHECK(r.bad_input.Describe(HighwaySchema()) ==
          "feature 'ego.vx' is nan, outside its range [-40, 40]");
  }
  CHECK(eval.refused() == 3);
  // A valid observation afterwards is evaluated normally and clears the result's report.
  ShieldResult reused;
  eval.Evaluate(obs, false, &reused);
  REQUIRE_FALSE(reused.bad_input.valid());
  eval.Evaluate(VehicleAheadObs(), false, &reused);
  CHECK(reused.bad_input.valid());
  CHECK(reused.forbidden == Bit("faster"));
  CHECK(reused.fired.size() == 1);
  CHECK(reused.bad_input.Describe(HighwaySchema()) == "");
  CHECK(eval.refused() == 4);
}

TEST_CASE("bad input: the schema's ranges are inclusive; beyond them and infinities are refused") {
  ShieldEvaluator eval(Shield());
  const std::size_t vx = static_cast<std::size_t>(Index("ego.vx"));
  std::vector<double> obs = VehicleAheadObs();
  obs[vx] = 40;  // the range's end: fine, and `fast` fires
  CHECK(eval.Forbidden(obs) == (Bit("faster") | Bit("slower")));
  obs[vx] = -40;
  CHECK(eval.Forbidden(obs) == Bit("faster"));
  CHECK(eval.refused() == 0);
  for (double bad : {40.000000000000007, -40.5, kInf, -kInf, 1e300}) {
    obs[vx] = bad;
    CHECK(eval.Forbidden(obs) == 0x1fu);
    CHECK(eval.last_refused().feature == static_cast<int>(vx));
    CHECK(eval.last_refused().value == bad);
  }
  obs = VehicleAheadObs();
  obs[static_cast<std::size_t>(Index("vehicles.0.y"))] = -kInf;
  CHECK(eval.Forbidden(obs) == 0x1fu);
  CHECK(eval.last_refused().Describe(HighwaySchema()) ==
        "feature 'vehicles.0.y' is -inf, outside its range [-200, 200]");
  // Every feature is checked, also of an absent slot and a bool, and the first one is named.
  obs = VehicleAheadObs();
  obs[static_cast<std::size_t>(Index("vehicles.9.vx"))] = kNaN;
  obs[static_cast<std::size_t>(Index("task_u_turn"))] = 2;
  CHECK(eval.Forbidden(obs) == 0x1fu);
  CHECK(eval.last_refused().feature == Index("vehicles.9.vx"));
  obs[static_cast<std::size_t>(Index("vehicles.9.vx"))] = 0;
  CHECK(eval.Forbidden(obs) == 0x1fu);
  CHECK(eval.last_refused().Describe(HighwaySchema()) ==
        "feature 'task_u_turn' is 2, outside its range [0, 1]");
  CHECK(eval.refused() == 8);
  // The wrong number of values stays a programmer error.
  CHECK_THROWS_WITH(eval.Forbidden(std::vector<double>(3, kNaN)),
                    "ShieldEvaluator: observation has 3 values, the schema has 88");
}

TEST_CASE("bad input: a batch answers refused rows with every action forbidden and lists them") {
  ShieldEvaluator eval(Shield());
  std::vector<double> batch;
  for (int row = 0; row < 4; ++row) {
    std::vector<double> obs = VehicleAheadObs();
    if (row == 1) obs[static_cast<std::size_t>(Index("vehicles.0.x"))] = kNaN;
    if (row == 2) obs[static_cast<std::size_t>(Index("vehicles.0.x"))] = 30;  // nothing fires
    if (row == 3) obs[static_cast<std::size_t>(Index("ego.y"))] = 5000;
    batch.insert(batch.end(), obs.begin(), obs.end());
  }
  std::vector<std::uint32_t> out(4, 0);
  std::vector<BadRow> bad = {BadRow{}};  // cleared first
  eval.ForbiddenBatch(batch, 4, out, &bad);
  CHECK(out == std::vector<std::uint32_t>{Bit("faster"), 0x1fu, 0u, 0x1fu});
  REQUIRE(bad.size() == 2);
  CHECK(bad[0].row == 1);
  CHECK(bad[0].feature.feature == Index("vehicles.0.x"));
  CHECK(bad[1].row == 3);
  CHECK(bad[1].feature.Describe(HighwaySchema()) ==
        "feature 'ego.y' is 5000, outside its range [-1000, 1000]");
  CHECK(eval.refused() == 2);
  // Without the list the masks are the same; the count goes on, also across Reset().
  std::fill(out.begin(), out.end(), 0u);
  eval.ForbiddenBatch(batch, 4, out);
  CHECK(out == std::vector<std::uint32_t>{Bit("faster"), 0x1fu, 0u, 0x1fu});
  eval.Reset(CompiledShield::Compile(HighwaySchema(), {}));
  eval.ForbiddenBatch(batch, 4, out, &bad);
  CHECK(out == std::vector<std::uint32_t>{0u, 0x1fu, 0u, 0x1fu});  // no rules: only refusals
  CHECK(bad.size() == 2);
  CHECK(eval.refused() == 6);
}

TEST_CASE("bad input: the safe mask has one bit per action of the schema") {
  CHECK(AllForbidden(ToySchema()) == 0x7u);
  ShieldEvaluator eval(CompiledShield::Compile(
      ToySchema(), MustParse("rule r: forbid go when me.speed > 10\n", ToySchema())));
  std::vector<double> obs(static_cast<std::size_t>(ToySchema().size()), 0.0);
  CHECK(eval.Forbidden(obs) == 0u);
  obs[static_cast<std::size_t>(ToySchema().FlatIndex("me.speed"))] = -1;  // range [0, 50]
  CHECK(eval.Forbidden(obs) == 0x7u);
  CHECK(eval.last_refused().Describe(ToySchema()) ==
        "feature 'me.speed' is -1, outside its range [0, 50]");
}

TEST_CASE("an evaluator that checks invariants refuses an observation that breaks one") {
  std::vector<double> obs = VehicleAheadObs();
  obs[static_cast<std::size_t>(Index("task_highway"))] = 1;
  ShieldEvaluator eval(Shield());
  eval.set_check_invariants(true);
  const std::uint32_t faster = 1u << HighwaySchema().ActionIndex("faster");
  CHECK(eval.Forbidden(obs) == faster);  // valid: the rule `ahead` fires
  CHECK(eval.refused() == 0);
  // In range, but the vehicle's heading is not a unit vector.
  obs[static_cast<std::size_t>(Index("vehicles.0.cos_h"))] = 0.5;
  CHECK(eval.Forbidden(obs) == AllForbidden(HighwaySchema()));
  CHECK(eval.refused() == 1);
  CHECK(eval.last_refused().feature == -1);
  CHECK_FALSE(eval.last_refused().valid());
  CHECK(eval.last_refused().Describe(HighwaySchema()) ==
        "domain invariant broken: vehicles.0: cos_h^2 + sin_h^2 = 0.25, not 1 within 1e-06");
  const ShieldResult r = eval.Evaluate(obs, true);
  CHECK(r.fired.empty());
  CHECK(r.bad_input.Describe(HighwaySchema()).rfind("domain invariant broken: ", 0) == 0);
  // Off (the default), only the ranges are checked.
  ShieldEvaluator ranges_only(Shield());
  CHECK(ranges_only.Forbidden(obs) == faster);
  CHECK(ranges_only.refused() == 0);
}
