#pragma once
// CartPole-v1 (gymnasium/envs/classic_control/cartpole.py; constants and the explicit-Euler
// update in ../shared/reference/safe-rl.md section 2.4), used to validate the PPO core against
// CleanRL's published 490 +- 6. Actions: 0 push left, 1 push right (10 N). Observation:
// [x (m), x_dot (m/s), theta (rad), theta_dot (rad/s)]. Reward +1 per step, including the
// terminating one; terminated when |x| > 2.4 or |theta| > 12 degrees; truncated at 500 steps.
// Cost is always 0 (no catastrophes).
#include <array>

#include "rl/env.h"
#include "rl/random.h"

namespace rbs::rl {

class CartPole : public Env {
 public:
  static constexpr double kGravity = 9.8, kCartMass = 1.0, kPoleMass = 0.1;
  static constexpr double kHalfLength = 0.5, kForce = 10.0, kTau = 0.02;
  static constexpr double kXLimit = 2.4;
  static constexpr double kThetaLimit = 12.0 * 2.0 * 3.14159265358979323846 / 360.0;
  static constexpr int kMaxSteps = 500;

  int ActionCount() const override { return 2; }
  int ObservationSize() const override { return 4; }
  void Reset(std::uint64_t seed, std::span<double> obs) override;
  StepResult Step(int action, std::span<double> obs) override;

  const std::array<double, 4>& state() const { return state_; }
  int steps() const { return steps_; }

 private:
  std::array<double, 4> state_{};
  int steps_ = 0;
  bool done_ = true;
};

}  // namespace rbs::rl
