#pragma once
#include <string>

namespace rbs::solver {

// The version of the Z3 library linked at run time ("4.8.12.0").
std::string Z3Version();

}  // namespace rbs::solver
