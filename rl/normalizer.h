#pragma once
// Running mean and variance of observations (SB3 VecNormalize's RunningMeanStd, parallel
// update of Chan et al.), used to feed the networks (o - mean) / sqrt(var + eps), clipped to
// [-clip, clip]. The highway observation is in raw units (metres, m/s), so this matters there;
// CartPole validation runs without it (CleanRL's defaults).
#include <Eigen/Dense>

namespace rbs::rl {

class ObservationNormalizer {
 public:
  explicit ObservationNormalizer(int size = 0, double clip = 10.0, double epsilon = 1e-8);

  int Size() const { return static_cast<int>(mean_.size()); }
  // Adds a batch (Size() x n) to the statistics.
  void Update(const Eigen::Ref<const Eigen::MatrixXd>& batch);
  // Normalizes a batch in place.
  void Apply(Eigen::Ref<Eigen::MatrixXd> batch) const;

  const Eigen::VectorXd& mean() const { return mean_; }
  const Eigen::VectorXd& var() const { return var_; }
  double count() const { return count_; }
  double clip() const { return clip_; }
  // Restores saved statistics (checkpoint load). Sizes must match Size().
  void Set(const Eigen::VectorXd& mean, const Eigen::VectorXd& var, double count);

 private:
  Eigen::VectorXd mean_, var_;
  double count_;
  double clip_, epsilon_;
};

}  // namespace rbs::rl
