#include "rl/random.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace rbs::rl {

double Uniform01(Rng& rng) {
  return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);  // 2^-53
}

int UniformInt(Rng& rng, int n) {
  if (n < 1) throw std::logic_error("UniformInt: n must be >= 1");
  const std::uint64_t range = static_cast<std::uint64_t>(n);
  // Reject the top partial block so every residue is equally likely.
  const std::uint64_t limit = UINT64_MAX - (UINT64_MAX % range + 1) % range;
  std::uint64_t x = rng();
  while (x > limit) x = rng();
  return static_cast<int>(x % range);
}

double StandardNormal(Rng& rng) {
  double u1 = Uniform01(rng);
  while (u1 <= 0.0) u1 = Uniform01(rng);
  const double u2 = Uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

void Shuffle(std::span<int> values, Rng& rng) {
  for (int i = static_cast<int>(values.size()) - 1; i > 0; --i) {
    const int j = UniformInt(rng, i + 1);
    std::swap(values[i], values[j]);
  }
}

std::uint64_t MixSeed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

int SampleIndex(std::span<const double> probs, Rng& rng) {
  double total = 0.0;
  for (double p : probs) total += p;
  const double u = Uniform01(rng) * total;
  double acc = 0.0;
  int last_positive = -1;
  for (int i = 0; i < static_cast<int>(probs.size()); ++i) {
    if (probs[i] <= 0.0) continue;
    acc += probs[i];
    last_positive = i;
    if (u < acc) return i;
  }
  if (last_positive < 0) throw std::logic_error("SampleIndex: no positive probability");
  return last_positive;  // rounding: u landed at the very end
}

}  // namespace rbs::rl
