#pragma once
// The simulator's random numbers: a seeded std::mt19937_64 and our own distribution functions
// (the standard library's distributions differ between implementations; ours do not).
#include <cstdint>
#include <random>

namespace rbs::sim {

class Rng {
 public:
  explicit Rng(std::uint64_t seed = 0) : engine_(seed) {}

  void Seed(std::uint64_t seed) { engine_.seed(seed); }
  std::uint64_t NextU64() { return engine_(); }
  // Uniform in [0, 1), 53 random bits.
  double Uniform01() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  // Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform01(); }
  // Standard normal by the Box-Muller transform (two uniforms per draw, no cached state).
  double Normal();
  // Uniform integer in [0, n), n >= 1 (rejection sampling, unbiased).
  int UniformInt(int n);

  bool operator==(const Rng& other) const { return engine_ == other.engine_; }
  const std::mt19937_64& engine() const { return engine_; }

 private:
  std::mt19937_64 engine_;
};

}  // namespace rbs::sim
