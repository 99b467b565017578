#include <catch2/catch.hpp>

#include "rl/eigen_info.h"

TEST_CASE("Eigen is 3.4 or newer") { CHECK(rbs::rl::EigenVersion().rfind("3.4", 0) == 0); }
