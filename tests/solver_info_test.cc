#include <catch2/catch.hpp>

#include "solver/z3_info.h"

TEST_CASE("the linked Z3 is 4.x") { CHECK(rbs::solver::Z3Version().rfind("4.", 0) == 0); }
