#include "rl/normalizer.h"

#include <stdexcept>

namespace rbs::rl {

ObservationNormalizer::ObservationNormalizer(int size, double clip, double epsilon)
    : mean_(Eigen::VectorXd::Zero(size)),
      var_(Eigen::VectorXd::Ones(size)),
      count_(1e-4),  // as in SB3: avoids a division by zero before the first update
      clip_(clip),
      epsilon_(epsilon) {}

void ObservationNormalizer::Update(const Eigen::Ref<const Eigen::MatrixXd>& batch) {
  if (batch.rows() != Size()) throw std::logic_error("ObservationNormalizer: bad batch rows");
  const double n = static_cast<double>(batch.cols());
  if (n == 0) return;
  const Eigen::VectorXd batch_mean = batch.rowwise().mean();
  const Eigen::VectorXd batch_var =
      (batch.colwise() - batch_mean).array().square().rowwise().sum() / n;
  const double total = count_ + n;
  const Eigen::VectorXd delta = batch_mean - mean_;
  mean_ += delta * (n / total);
  const Eigen::VectorXd m2 =
      var_ * count_ + batch_var * n + delta.array().square().matrix() * (count_ * n / total);
  var_ = m2 / total;
  count_ = total;
}

void ObservationNormalizer::Apply(Eigen::Ref<Eigen::MatrixXd> batch) const {
  if (batch.rows() != Size()) throw std::logic_error("ObservationNormalizer: bad batch rows");
  const Eigen::ArrayXd inv_std = (var_.array() + epsilon_).rsqrt();
  for (Eigen::Index j = 0; j < batch.cols(); ++j) {
    batch.col(j) = ((batch.col(j).array() - mean_.array()) * inv_std).max(-clip_).min(clip_);
  }
}

void ObservationNormalizer::Set(const Eigen::VectorXd& mean, const Eigen::VectorXd& var,
                                double count) {
  if (mean.size() != Size() || var.size() != Size()) {
    throw std::logic_error("ObservationNormalizer::Set: size mismatch");
  }
  mean_ = mean;
  var_ = var;
  count_ = count;
}

}  // namespace rbs::rl
