#include "sim/random.h"

#include <cmath>
#include <cstdlib>

namespace rbs::sim {

double Rng::Normal() {
  double u1 = Uniform01();
  while (u1 <= 0.0) u1 = Uniform01();
  const double u2 = Uniform01();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
}

int Rng::UniformInt(int n) {
  if (n <= 1) {
    if (n < 1) std::abort();  // programmer error: empty range
    return 0;
  }
  const std::uint64_t range = static_cast<std::uint64_t>(n);
  const std::uint64_t limit = UINT64_MAX - UINT64_MAX % range;
  std::uint64_t r = engine_();
  while (r >= limit) r = engine_();
  return static_cast<int>(r % range);
}

}  // namespace rbs::sim
