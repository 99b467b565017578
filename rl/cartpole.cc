#include "rl/cartpole.h"

#include <cmath>
#include <stdexcept>

namespace rbs::rl {

void CartPole::Reset(std::uint64_t seed, std::span<double> obs) {
  Rng rng(seed);
  for (double& v : state_) v = -0.05 + 0.1 * Uniform01(rng);
  steps_ = 0;
  done_ = false;
  for (int i = 0; i < 4; ++i) obs[i] = state_[i];
}

StepResult CartPole::Step(int action, std::span<double> obs) {
  if (done_) throw std::logic_error("CartPole::Step after the episode ended");
  if (action != 0 && action != 1) throw std::logic_error("CartPole::Step: action must be 0 or 1");
  auto& [x, x_dot, theta, theta_dot] = state_;
  const double force = action == 1 ? kForce : -kForce;
  const double total_mass = kCartMass + kPoleMass;
  const double pole_mass_length = kPoleMass * kHalfLength;
  const double cos_t = std::cos(theta), sin_t = std::sin(theta);
  const double temp = (force + pole_mass_length * theta_dot * theta_dot * sin_t) / total_mass;
  const double theta_acc =
      (kGravity * sin_t - cos_t * temp) /
      (kHalfLength * (4.0 / 3.0 - kPoleMass * cos_t * cos_t / total_mass));
  const double x_acc = temp - pole_mass_length * theta_acc * cos_t / total_mass;
  // Explicit Euler, positions first from the old velocities (gymnasium's "euler").
  x = x + kTau * x_dot;
  x_dot = x_dot + kTau * x_acc;
  theta = theta + kTau * theta_dot;
  theta_dot = theta_dot + kTau * theta_acc;
  ++steps_;
  StepResult r;
  r.reward = 1.0;
  r.terminated = x < -kXLimit || x > kXLimit || theta < -kThetaLimit || theta > kThetaLimit;
  r.truncated = !r.terminated && steps_ >= kMaxSteps;
  done_ = r.terminated || r.truncated;
  for (int i = 0; i < 4; ++i) obs[i] = state_[i];
  return r;
}

}  // namespace rbs::rl
