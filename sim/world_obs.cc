#include "sim/observation.h"
#include "sim/world.h"

namespace rbs::sim {

void World::Observation(std::span<double> out) const {
  WriteObservation(road_, ego_, static_cast<int>(task_), out);
}

}  // namespace rbs::sim
