#pragma once
// The learned cost penalty of PPO-Lagrangian (safe-rl.md section 3.2).
//
// Default: safety-starter-agents' form (safe_rl/pg/algos.py::ppo_lagrangian with a learned
// penalty): lambda = softplus(zeta), zeta_0 = log(exp(penalty_init) - 1), and once per update,
// before the policy step, one Adam step on the loss -zeta * (J_c - cost_limit), where J_c is
// the mean undiscounted cost of the episodes that finished in the rollout. So zeta (and lambda)
// grows while J_c > cost_limit and shrinks while J_c < cost_limit; lambda >= 0 by construction.
//
// Option `pid`: the PID Lagrangian of Stooke et al. as OmniSafe writes it
// (omnisafe/common/pid_lagrange.py::pid_update): e = J_c - d; I <- max(0, I + ki e);
// P = EMA_alpha(e); D = max(0, EMA_alpha(J_c) - its value d_delay updates ago);
// lambda = max(0, kp P + I + kd D). I starts at penalty_init.
//
// In a highway episode a crash ends the episode with cost 1, so J_c is the crash probability
// per episode and cost_limit = 0.01 (the paper's C) reads "at most 1 crash in 100 episodes";
// the authors' code passed 1e-4 (safe-rl.md sections 1.7 and 3.4).
#include <deque>
#include <string>
#include <vector>

#include "rl/adam.h"

namespace rbs::rl {

struct LagrangeConfig {
  double cost_limit = 0.01;   // C, per episode (the paper's section 7); >= 0
  double penalty_init = 1.0;  // lambda_0 (safety-starter-agents' penalty_init); > 0
  double penalty_lr = 0.05;   // Adam step size on zeta (safety-starter-agents' penalty_lr)
  bool pid = false;           // the PID variant instead of the softplus/Adam update
  double pid_kp = 0.1, pid_ki = 0.01, pid_kd = 0.01;  // OmniSafe's CPPOPID.yaml
  int pid_d_delay = 10;       // updates between the two cost EMAs of the D term
  double pid_alpha = 0.95;    // EMA coefficient of P and D

  std::vector<std::string> Validate() const;
};

class Lagrange {
 public:
  explicit Lagrange(const LagrangeConfig& config);

  // One update from the mean episodic cost J_c of the last rollout; returns the new lambda.
  double Update(double mean_episode_cost);

  double lambda() const { return lambda_; }
  // softplus(zeta) = log(1 + exp(zeta)), computed without overflow.
  static double Softplus(double zeta);
  // Its inverse, log(exp(lambda) - 1), for lambda > 0.
  static double InverseSoftplus(double lambda);

 private:
  LagrangeConfig config_;
  double zeta_ = 0, lambda_ = 0;
  Adam adam_;
  // PID state.
  double integral_ = 0, p_ema_ = 0, d_ema_ = 0;
  std::deque<double> d_history_;
};

}  // namespace rbs::rl
