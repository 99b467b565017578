#pragma once
#include <string>

namespace rbs::rl {

// The version of the Eigen headers rl/ was compiled with ("3.4.0").
std::string EigenVersion();

}  // namespace rbs::rl
