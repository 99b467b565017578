// Domain invariants of a schema: declaration, JSON, and the test of an observation.
#include <catch2/catch.hpp>
#include <vector>

#include "rulebase/invariants.h"
#include "rulebase/schema_json.h"
#include "tests/rulebase_test_util.h"

using namespace rbs::rulebase;
using rbs::test::HighwaySchema;

namespace {

// A real-looking highway observation: the ego heading east at 25 m/s, one vehicle 20 m ahead.
std::vector<double> Street(const Schema& s) {
  std::vector<double> o(static_cast<std::size_t>(s.size()), 0.0);
  auto set = [&](const char* name, double v) {
    o[static_cast<std::size_t>(s.FlatIndex(name))] = v;
  };
  set("ego.present", 1);
  set("ego.x", 100);
  set("ego.vx", 25);
  set("ego.cos_h", 1);
  set("vehicles.0.present", 1);
  set("vehicles.0.x", 20);
  set("vehicles.0.cos_h", 0.6);
  set("vehicles.0.sin_h", 0.8);
  set("lane_left_exists", 1);
  set("task_highway", 1);
  return o;
}

}  // namespace

TEST_CASE("the highway schema declares the invariants of the observation builder") {
  const Schema& s = HighwaySchema();
  std::vector<std::string> kinds;
  for (const rbs::rulebase::Invariant& inv : s.invariants())
    kinds.push_back(InvariantKindName(inv.kind));
  CHECK(kinds == std::vector<std::string>{"always", "unit", "forward", "unit", "disc", "disc",
                                          "absent_zero", "absent_zero", "present_first",
                                          "one_hot"});
  CHECK(s.InvariantText(s.invariants()[2]) ==
        "ego: vx * cos_h + vy * sin_h >= 0 (it never moves backwards)");
  CHECK(s.InvariantText(s.invariants()[3]) ==
        "vehicles: cos_h^2 + sin_h^2 = 1 (within 1e-06) when present");
  CHECK(s.InvariantText(s.invariants()[1]) == "ego: cos_h^2 + sin_h^2 = 1 (within 1e-06)");
  CHECK_FALSE(CheckObservation(s, Street(s)));
}

TEST_CASE("an observation outside the domain is named with the broken fact") {
  const Schema& s = HighwaySchema();
  auto broken = [&](const char* name, double v) {
    std::vector<double> o = Street(s);
    o[static_cast<std::size_t>(s.FlatIndex(name))] = v;
    const auto why = CheckObservation(s, o);
    return why ? *why : std::string("(none)");
  };
  CHECK(broken("ego.present", 0) == "ego.present = 0, but it is always 1");
  CHECK(broken("ego.cos_h", 0) == "ego: cos_h^2 + sin_h^2 = 0, not 1 within 1e-06");
  CHECK(broken("vehicles.0.sin_h", 0.7) ==
        "vehicles.0: cos_h^2 + sin_h^2 = 0.85, not 1 within 1e-06");
  CHECK(broken("vehicles.3.x", 4) == "vehicles.3.x = 4 in an absent slot (absent slots are all 0)");
  CHECK(broken("task_merge", 1) ==
        "2 of task_highway, task_merge, task_ego_merge, task_intersection, task_two_way, "
        "task_u_turn are 1; exactly one must be");
  CHECK(broken("ego.vx", 41) == "ego.vx = 41 is outside its range [-40, 40]");
  CHECK(broken("ego.vx", -3) == "ego: vx * cos_h + vy * sin_h = -3, but it never moves backwards");
  CHECK(broken("lane_left_exists", 0.5) == "lane_left_exists = 0.5, but a bool feature is 0 or 1");
  CHECK(broken("vehicles.0.y", std::nan("")) == "vehicles.0.y = nan is not a finite number");
  CHECK(broken("vehicles.0.y", 199) == "vehicles.0: x^2 + y^2 = 40001, more than 200^2");
  std::vector<double> gap = Street(s);
  gap[static_cast<std::size_t>(s.FlatIndex("vehicles.2.present"))] = 1;
  gap[static_cast<std::size_t>(s.FlatIndex("vehicles.2.cos_h"))] = 1;
  CHECK(*CheckObservation(s, gap) == "vehicles.2 is present after an absent slot");
  // float32 storage of a heading stays within the tolerance.
  std::vector<double> f32 = Street(s);
  f32[static_cast<std::size_t>(s.FlatIndex("ego.cos_h"))] = static_cast<float>(std::cos(0.3));
  f32[static_cast<std::size_t>(s.FlatIndex("ego.sin_h"))] = static_cast<float>(std::sin(0.3));
  CHECK_FALSE(CheckObservation(s, f32));
}

TEST_CASE("invariants survive a JSON round trip") {
  std::string error;
  auto back = ParseSchemaJson(SchemaToJson(HighwaySchema()), "round-trip", &error);
  INFO(error);
  REQUIRE(back);
  REQUIRE(back->invariants().size() == HighwaySchema().invariants().size());
  for (std::size_t i = 0; i < back->invariants().size(); ++i) {
    CHECK(back->InvariantText(back->invariants()[i]) ==
          HighwaySchema().InvariantText(HighwaySchema().invariants()[i]));
  }
}

TEST_CASE("bad invariants are refused with a message naming the value") {
  const std::string head =
      R"({"name": "t", "actions": ["a"], "features": [
        {"name": "ego.x", "type": "real", "lo": 0, "hi": 1},
        {"name": "ego.c", "type": "real", "lo": -1, "hi": 1},
        {"name": "v.0.present", "type": "bool", "lo": 0, "hi": 1},
        {"name": "v.0.x", "type": "real", "lo": -1, "hi": 1},
        {"name": "flag", "type": "bool", "lo": 0, "hi": 1}], "invariants": [)";
  auto error_of = [&](const std::string& inv) {
    std::string error;
    CHECK_FALSE(ParseSchemaJson(head + inv + "]}", "t.json", &error));
    return error;
  };
  CHECK(
      error_of(R"({"kind": "circle"})") ==
      "t.json: invariants[0].kind must be one of \"always\", \"unit\", \"disc\", \"absent_zero\", "
      "\"present_first\", \"one_hot\", \"forward\", got \"circle\"");
  CHECK(error_of(R"({"kind": "unit", "row": "ego", "fields": ["x", "d"]})") ==
        "t.json: invariants[0]: invariant unit: row \"ego\" has no field \"d\"");
  CHECK(error_of(R"({"kind": "absent_zero", "row": "ego"})") ==
        "t.json: invariants[0]: invariant absent_zero: \"ego\" is a record, not a group");
  CHECK(error_of(R"({"kind": "one_hot", "features": ["flag", "ego.x"]})") ==
        "t.json: invariants[0]: invariant one_hot: feature \"ego.x\" is not bool");
  CHECK(error_of(R"({"kind": "disc", "row": "v", "fields": ["x", "x"], "radius": -1})") ==
        "t.json: invariants[0]: invariant disc: radius must be a positive number, got -1");
  CHECK(error_of(R"({"kind": "unit", "row": "ego", "fields": ["x", "c"], "tolerance": 2})") ==
        "t.json: invariants[0]: invariant unit: tolerance must be in [0, 0.5), got 2");
}
