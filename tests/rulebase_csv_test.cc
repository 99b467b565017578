// Observation CSV files (rbs log import, rbs shield eval): good files and every kind of error.
#include <catch2/catch.hpp>

#include "rulebase/obs_csv.h"
#include "tests/rulebase_test_util.h"

using namespace rbs::rulebase;
using rbs::test::HighwaySchema;

namespace {
std::string ErrorOf(const std::string& text, bool require_action = true) {
  std::string error;
  CHECK_FALSE(ParseObservationCsv(text, "t.csv", HighwaySchema(), require_action, &error));
  return error;
}
}  // namespace

TEST_CASE("csv: columns in any order, missing features are 0, optional provenance") {
  std::string error;
  auto t = ParseObservationCsv(
      "vehicles.3.x, action ,ego.vx,task,episode,step\n-12.5,faster,20,merge,4,17\n\n"
      "1e1,idle,0,highway,0,0\n",
      "t.csv", HighwaySchema(), true, &error);
  INFO(error);
  REQUIRE(t);
  CHECK(t->rows == 2);
  CHECK(t->has_action);
  CHECK(t->actions == std::vector<int>{3, 1});
  CHECK(t->tasks == std::vector<std::string>{"merge", "highway"});
  CHECK(t->episodes[0] == 4);
  CHECK(t->steps[0] == 17);
  const std::size_t n = static_cast<std::size_t>(HighwaySchema().size());
  CHECK(t->observations[static_cast<std::size_t>(HighwaySchema().FlatIndex("vehicles.3.x"))] ==
        -12.5);
  CHECK(t->observations[n + static_cast<std::size_t>(HighwaySchema().FlatIndex("vehicles.3.x"))] ==
        10);
  CHECK(t->observations[static_cast<std::size_t>(HighwaySchema().FlatIndex("ego.x"))] == 0);
  // Without an action column, for shield eval.
  auto u = ParseObservationCsv("ego.vx\n3\n", "t.csv", HighwaySchema(), false, &error);
  REQUIRE(u);
  CHECK_FALSE(u->has_action);
  CHECK(u->actions == std::vector<int>{-1});
}

TEST_CASE("csv: errors name the line, the column, the value and what is allowed") {
  CHECK(ErrorOf("") == "t.csv:1: empty file: expected a header row naming the columns");
  CHECK(ErrorOf("action,ego.vz\nidle,1\n") ==
        "t.csv:1: unknown column 'ego.vz' (did you mean 'ego.vx'?): columns are the schema's "
        "feature names, action, task, episode, step");
  CHECK(ErrorOf("action,ego.vx,ego.vx\nidle,1,1\n") == "t.csv:1: column 'ego.vx' appears twice");
  CHECK(ErrorOf("ego.vx\n1\n") ==
        "t.csv:1: no 'action' column: every row needs the action taken, by name (lane_left idle "
        "lane_right faster slower)");
  CHECK(ErrorOf("action,ego.vx\nidle,1\njump,2\n") ==
        "t.csv:3: column 'action': 'jump' is not an action (lane_left, idle, lane_right, faster, "
        "slower)");
  CHECK(ErrorOf("action,ego.vx\nidle,fast\n") == "t.csv:2: column 'ego.vx': 'fast' is not a number");
  CHECK(ErrorOf("action,ego.vx\nidle,\n") == "t.csv:2: column 'ego.vx': '' is not a number");
  CHECK(ErrorOf("action,ego.vx\nidle,1,2\n") == "t.csv:2: expected 2 fields (as in the header), got 3");
  CHECK(ErrorOf("action,ego.vx\nidle,99\n") ==
        "t.csv:2: column 'ego.vx': 99 is outside the feature's range [-40, 40]");
  CHECK(ErrorOf("action,lane_left_exists\nidle,0.5\n") ==
        "t.csv:2: column 'lane_left_exists': 0.5 is not 0 or 1 (a bool feature)");
  CHECK(ErrorOf("action,step\nidle,-1\n") == "t.csv:2: column 'step': '-1' is not a non-negative "
                                            "integer");
}
