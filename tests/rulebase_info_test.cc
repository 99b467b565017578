#include <catch2/catch.hpp>

#include "rulebase/store_info.h"

TEST_CASE("the linked SQLite is 3.x") {
  CHECK(rbs::rulebase::SqliteVersion().rfind("3.", 0) == 0);
}
