// The PPO minibatch loss and its gradient (rl/ppo_loss.h), written out by hand.
#include "rl/ppo_loss.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "rl/categorical.h"

namespace rbs::rl {
namespace {


// Mean and (unbiased, as torch's std()) standard deviation of the advantages of the
// policy-sampled steps of a minibatch; *count is their number.
void AdvantageMoments(const RolloutBuffer& b, std::span<const int> idx, double* mean, double* sd,
                      int* count) {
  double sum = 0, sq = 0;
  int n = 0;
  for (int i : idx) {
    if (!b.policy_sampled[i]) continue;
    ++n;
    sum += b.advantages[i];
  }
  *mean = n > 0 ? sum / n : 0.0;
  for (int i : idx) {
    if (b.policy_sampled[i]) sq += (b.advantages[i] - *mean) * (b.advantages[i] - *mean);
  }
  *sd = n > 1 ? std::sqrt(sq / (n - 1)) : 0.0;
  *count = n;
}

// Value loss 0.5 (V - R)^2, or with clip_vloss 0.5 max((V - R)^2, (V_clip - R)^2) with
// V_clip = V_old + clip(V - V_old, -eps, eps). Returns the loss; *grad = dLoss/dV.
double ValueLoss(const PpoConfig& c, double v, double ret, double v_old, double* grad) {
  const double dv = v - ret;
  *grad = dv;
  if (!c.clip_vloss) return 0.5 * dv * dv;
  const double diff = v - v_old;
  const double vc = v_old + std::clamp(diff, -c.clip_coef, c.clip_coef), dvc = vc - ret;
  if (dvc * dvc <= dv * dv) return 0.5 * dv * dv;
  *grad = std::abs(diff) < c.clip_coef ? dvc : 0.0;  // the clipped branch is flat outside
  return 0.5 * dvc * dvc;
}

// Clipped surrogate and entropy bonus of one policy-sampled step, scaled by 1/n (the number
// of policy-sampled steps of the minibatch). Writes dLoss/dlogits into `d_logits`.
PpoLosses PolicyTerm(const PpoConfig& c, const RolloutBuffer& b, int i, double adv,
                  std::span<const double> lp, double n, Eigen::Ref<Eigen::VectorXd> d_logits) {
  PpoLosses l;
  const double log_ratio = lp[b.actions[i]] - b.log_probs[i];
  const double ratio = std::exp(log_ratio);
  const double clipped = std::clamp(ratio, 1.0 - c.clip_coef, 1.0 + c.clip_coef);
  const double unclipped_loss = -adv * ratio, clipped_loss = -adv * clipped;
  l.policy_loss = std::max(unclipped_loss, clipped_loss) / n;
  const double d_logp = unclipped_loss >= clipped_loss ? -adv * ratio / n : 0.0;
  const double h = MaskedEntropy(lp, b.masks[i]);
  l.entropy = h / n;
  l.approx_kl = ((ratio - 1.0) - log_ratio) / n;
  l.clip_fraction = (std::abs(ratio - 1.0) > c.clip_coef ? 1.0 : 0.0) / n;
  for (int a = 0; a < static_cast<int>(lp.size()); ++a) {
    if (!(b.masks[i] >> a & 1u)) continue;  // a masked logit is a constant
    const double p = std::exp(lp[a]);
    const double d_lp = (a == b.actions[i] ? 1.0 : 0.0) - p;  // dlog p(action)/dz_a
    const double d_h = -p * (lp[a] + h);                       // dH/dz_a
    d_logits(a) = d_logp * d_lp - c.ent_coef * d_h / n;
  }
  return l;
}

}  // namespace

void PpoLosses::Add(const PpoLosses& o) {
  policy_loss += o.policy_loss;
  value_loss += o.value_loss;
  entropy += o.entropy;
  approx_kl += o.approx_kl;
  clip_fraction += o.clip_fraction;
}

// Loss gradients of one minibatch w.r.t. the logits and the values.
PpoLosses PpoMinibatchGradients(const PpoConfig& c, const RolloutBuffer& b,
                                std::span<const int> idx, const Eigen::MatrixXd& logits,
                                const Eigen::MatrixXd& values, Eigen::MatrixXd* d_logits,
                                Eigen::MatrixXd* d_values) {
  const int mb = static_cast<int>(idx.size()), na = static_cast<int>(logits.rows());
  double mean = 0, sd = 0;
  int n_pg = 0;
  AdvantageMoments(b, idx, &mean, &sd, &n_pg);
  std::vector<double> lp(na);
  PpoLosses total;
  d_logits->setZero();
  for (int k = 0; k < mb; ++k) {
    const int i = idx[k];
    double dv = 0;
    total.value_loss += ValueLoss(c, values(0, k), b.returns[i], b.values[i], &dv) / mb;
    (*d_values)(0, k) = c.vf_coef * dv / mb;
    if (!b.policy_sampled[i]) continue;  // chosen by the shield's default policy
    MaskedLogSoftmax(std::span<const double>(logits.col(k).data(), na), b.masks[i], lp);
    const double adv = c.norm_adv ? (b.advantages[i] - mean) / (sd + 1e-8) : b.advantages[i];
    const PpoLosses l = PolicyTerm(c, b, i, adv, lp, n_pg, d_logits->col(k));
    total.policy_loss += l.policy_loss;
    total.entropy += l.entropy;
    total.approx_kl += l.approx_kl;
    total.clip_fraction += l.clip_fraction;
  }
  return total;
}


}  // namespace rbs::rl
