#include "rl/adam.h"

#include <cmath>
#include <stdexcept>

namespace rbs::rl {

Adam::Adam(int parameter_count, AdamConfig config)
    : config_(config),
      m_(Eigen::VectorXd::Zero(parameter_count)),
      v_(Eigen::VectorXd::Zero(parameter_count)) {}

void Adam::Step(Eigen::VectorXd* params, const Eigen::VectorXd& grad, double learning_rate) {
  if (params->size() != m_.size() || grad.size() != m_.size()) {
    throw std::logic_error("Adam::Step: size mismatch");
  }
  ++t_;
  const double b1 = config_.beta1, b2 = config_.beta2;
  m_ = b1 * m_ + (1.0 - b1) * grad;
  v_ = b2 * v_ + (1.0 - b2) * grad.cwiseProduct(grad);
  const double bc1 = 1.0 - std::pow(b1, static_cast<double>(t_));
  const double bc2 = 1.0 - std::pow(b2, static_cast<double>(t_));
  const double step = learning_rate / bc1;
  const double sqrt_bc2 = std::sqrt(bc2);
  params->array() -= step * m_.array() / (v_.array().sqrt() / sqrt_bc2 + config_.epsilon);
}

double GradNorm(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return std::sqrt(a.squaredNorm() + b.squaredNorm());
}

double ClipGradNorm(Eigen::VectorXd* a, Eigen::VectorXd* b, double max_norm) {
  const double norm = GradNorm(*a, *b);
  if (max_norm > 0.0 && norm > max_norm) {
    const double scale = max_norm / (norm + 1e-6);
    *a *= scale;
    *b *= scale;
  }
  return norm;
}

}  // namespace rbs::rl
