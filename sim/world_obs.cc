#include <cstdlib>

#include "sim/observation.h"
#include "sim/world.h"

namespace rbs::sim {

void World::Observation(std::span<double> out) const {
  if (road_.vehicles().empty()) std::abort();  // programmer error: Reset() was not called
  WriteObservation(road_, ego_, static_cast<int>(task_), out);
}

}  // namespace rbs::sim
