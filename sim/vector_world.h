#pragma once
// N worlds stepped together, each with its own seed, optionally on K threads (a persistent
// pool; the calling thread takes part). Worlds that finish an episode are reset automatically
// with the next seed of their own stream (seed_i, seed_i + N, seed_i + 2N, ...), so the whole
// batch is deterministic for a given (base seed, N) regardless of the thread count.
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <span>
#include <thread>
#include <vector>

#include "sim/world.h"

namespace rbs::sim {

class VectorWorld {
 public:
  // `prototype` is copied N times; world i starts with seed base_seed + i. threads >= 1.
  VectorWorld(const World& prototype, int n, std::uint64_t base_seed, int threads = 1);
  ~VectorWorld();
  VectorWorld(const VectorWorld&) = delete;
  VectorWorld& operator=(const VectorWorld&) = delete;

  int size() const { return static_cast<int>(worlds_.size()); }
  World& world(int i) { return worlds_[i]; }

  // Resets every world (seeds base_seed + i) and writes the N observations (N x 88, row-major).
  void Reset(std::span<double> observations);
  // Steps world i with actions[i], writes results[i] and its next observation (after an
  // automatic reset when the episode ended; results[i] describes the step that ended it).
  void Step(std::span<const Action> actions, std::span<StepResult> results,
            std::span<double> observations);

 private:
  void RunParallel(const std::function<void(int)>& body);
  void WorkerLoop(int worker);

  std::vector<World> worlds_;
  std::vector<std::uint64_t> next_seed_;
  std::uint64_t base_seed_;
  int threads_;
  std::vector<std::thread> pool_;
  std::mutex mu_;
  std::condition_variable cv_start_, cv_done_;
  const std::function<void(int)>* job_ = nullptr;
  std::uint64_t generation_ = 0;
  int pending_ = 0;
  bool stop_ = false;
};

}  // namespace rbs::sim
