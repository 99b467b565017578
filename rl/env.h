#pragma once
// The environment interface the learning code sees (rl.md, "Interfaces"). rl/ knows nothing of
// the simulator; cli/ adapts sim::World (and tests adapt CartPole) to this interface.
#include <cstdint>
#include <span>
#include <vector>

namespace rbs::rl {

// What one step returns. `cost` is 1 for a catastrophic transition (a collision), else 0.
struct StepResult {
  double reward = 0.0;
  double cost = 0.0;
  bool terminated = false;  // a terminal state of the MDP (crash, goal)
  bool truncated = false;   // the time limit
  int task = 0;             // task id of the current episode (0 for single-task environments)
};

class Env {
 public:
  virtual ~Env() = default;

  // Number of discrete actions and size of the observation vector; constant for the object.
  virtual int ActionCount() const = 0;
  virtual int ObservationSize() const = 0;

  // Starts an episode from `seed` and writes the first observation into `obs`
  // (size ObservationSize()). The same seed gives the same episode.
  virtual void Reset(std::uint64_t seed, std::span<double> obs) = 0;

  // Applies `action` and writes the next observation into `obs`.
  // Precondition: ValidActions() allows `action`; the episode has not ended.
  virtual StepResult Step(int action, std::span<double> obs) = 0;

  // Bit a (1 << a) is set when action a exists in the current state of the task
  // (the intersection has no lane changes). Default: all actions valid.
  virtual std::uint32_t ValidActions() const { return (1u << ActionCount()) - 1u; }
};

}  // namespace rbs::rl
