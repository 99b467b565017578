#pragma once
// Seeded randomness for rl/: a std::mt19937_64 and our own distribution functions, so that a
// run is bit-identical across standard libraries (std:: distributions are not specified
// exactly). No global state: every function takes the generator it draws from.
#include <cstdint>
#include <random>
#include <span>

namespace rbs::rl {

using Rng = std::mt19937_64;

// A double uniform in [0, 1) built from the top 53 bits of one draw.
double Uniform01(Rng& rng);

// An integer uniform in [0, n), unbiased (rejection sampling). Precondition: n >= 1.
int UniformInt(Rng& rng, int n);

// A standard normal variate (Box-Muller, one value per call; two draws).
double StandardNormal(Rng& rng);

// Fisher-Yates shuffle with UniformInt.
void Shuffle(std::span<int> values, Rng& rng);

// SplitMix64 finalizer: mixes `seed` with `stream` into an independent 64-bit seed. Used to
// derive per-environment and per-episode seeds from the run seed.
std::uint64_t MixSeed(std::uint64_t seed, std::uint64_t stream);

// Index drawn with probability proportional to `probs` (non-negative, sum > 0).
int SampleIndex(std::span<const double> probs, Rng& rng);

}  // namespace rbs::rl
