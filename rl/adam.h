#pragma once
// Adam (Kingma & Ba; torch.optim.Adam's update with bias correction) over a flat parameter
// vector, and global gradient-norm clipping (torch.nn.utils.clip_grad_norm_).
#include <Eigen/Dense>
#include <cstdint>

namespace rbs::rl {

struct AdamConfig {
  double beta1 = 0.9;
  double beta2 = 0.999;
  double epsilon = 1e-5;  // CleanRL and SB3 use 1e-5 (torch's default is 1e-8)
};

class Adam {
 public:
  Adam(int parameter_count, AdamConfig config = {});

  // One update: params -= lr * m_hat / (sqrt(v_hat) + epsilon). Sizes must match.
  void Step(Eigen::VectorXd* params, const Eigen::VectorXd& grad, double learning_rate);

  std::int64_t StepCount() const { return t_; }

 private:
  AdamConfig config_;
  Eigen::VectorXd m_, v_;
  std::int64_t t_ = 0;
};

// Global L2 norm over several gradient vectors.
double GradNorm(const Eigen::VectorXd& a, const Eigen::VectorXd& b);

// Scales both gradients by max_norm / (norm + 1e-6) when their joint norm exceeds max_norm
// (torch's formula). Returns the norm before clipping. max_norm <= 0 disables clipping.
double ClipGradNorm(Eigen::VectorXd* a, Eigen::VectorXd* b, double max_norm);

}  // namespace rbs::rl
