#include <catch2/catch.hpp>

#include "sim/action.h"

using namespace rbs::sim;

TEST_CASE("actions have highway-env's indices and names, and both spellings parse") {
  CHECK(static_cast<int>(Action::kLaneLeft) == 0);
  CHECK(static_cast<int>(Action::kSlower) == 4);
  CHECK(ActionName(Action::kLaneRight) == "LANE_RIGHT");
  CHECK(ActionRuleName(Action::kFaster) == "faster");
  for (int i = 0; i < kActionCount; ++i) {
    const auto a = static_cast<Action>(i);
    CHECK(ParseAction(ActionName(a)) == a);
    CHECK(ParseAction(ActionRuleName(a)) == a);
  }
  CHECK_FALSE(ParseAction("Faster").has_value());
  CHECK_FALSE(ParseAction("").has_value());
}
