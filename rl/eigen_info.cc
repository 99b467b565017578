#include "rl/eigen_info.h"

#include <Eigen/Core>

namespace rbs::rl {

std::string EigenVersion() {
  return std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) + "." +
         std::to_string(EIGEN_MINOR_VERSION);
}

}  // namespace rbs::rl
