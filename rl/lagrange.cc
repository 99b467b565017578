#include "rl/lagrange.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace rbs::rl {
namespace {

std::string Num(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

}  // namespace

std::vector<std::string> LagrangeConfig::Validate() const {
  std::vector<std::string> bad;
  auto need = [&bad](bool ok, const std::string& msg) {
    if (!ok) bad.push_back(msg);
  };
  need(cost_limit >= 0, "cost_limit: " + Num(cost_limit) + " must be >= 0");
  need(penalty_init > 0, "penalty_init: " + Num(penalty_init) + " must be > 0");
  need(penalty_lr > 0 && penalty_lr < 10, "penalty_lr: " + Num(penalty_lr) + " is not in (0, 10)");
  need(pid_kp >= 0, "pid_kp: " + Num(pid_kp) + " must be >= 0");
  need(pid_ki >= 0, "pid_ki: " + Num(pid_ki) + " must be >= 0");
  need(pid_kd >= 0, "pid_kd: " + Num(pid_kd) + " must be >= 0");
  need(pid_d_delay >= 1 && pid_d_delay <= 1000,
       "pid_d_delay: " + Num(pid_d_delay) + " is not in [1, 1000]");
  need(pid_alpha >= 0 && pid_alpha < 1, "pid_alpha: " + Num(pid_alpha) + " is not in [0, 1)");
  return bad;
}

double Lagrange::Softplus(double zeta) {
  return zeta > 30 ? zeta : std::log1p(std::exp(zeta));
}

double Lagrange::InverseSoftplus(double lambda) {
  return lambda > 30 ? lambda : std::log(std::expm1(lambda));
}

// TensorFlow's Adam epsilon (1e-8), as safety-starter-agents' penalty optimizer.
Lagrange::Lagrange(const LagrangeConfig& config)
    : config_(config), adam_(1, {.epsilon = 1e-8}) {
  zeta_ = InverseSoftplus(config.penalty_init);
  lambda_ = config.pid ? config.penalty_init : Softplus(zeta_);
  integral_ = config.penalty_init;
}

double Lagrange::Update(double j_c) {
  const double error = j_c - config_.cost_limit;
  if (!config_.pid) {
    // d/dzeta of -zeta * (J_c - d).
    Eigen::VectorXd z(1), g(1);
    z(0) = zeta_;
    g(0) = -error;
    adam_.Step(&z, g, config_.penalty_lr);
    zeta_ = z(0);
    lambda_ = Softplus(zeta_);
    return lambda_;
  }
  const double a = config_.pid_alpha;
  integral_ = std::max(0.0, integral_ + config_.pid_ki * error);
  p_ema_ = a * p_ema_ + (1 - a) * error;
  d_ema_ = a * d_ema_ + (1 - a) * j_c;
  const double before = d_history_.empty() ? 0.0 : d_history_.front();
  const double derivative = std::max(0.0, d_ema_ - before);
  d_history_.push_back(d_ema_);
  if (static_cast<int>(d_history_.size()) > config_.pid_d_delay) d_history_.pop_front();
  lambda_ = std::max(0.0, config_.pid_kp * p_ema_ + integral_ + config_.pid_kd * derivative);
  return lambda_;
}

}  // namespace rbs::rl
