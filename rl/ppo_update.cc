// PpoTrainer::Update: the PPO optimization phase (CleanRL's ppo.py, safe-rl.md section 2.1
// step 4) with MaskablePPO's stored masks (section 2.3). The gradients of the clipped
// surrogate, the entropy bonus and the (clipped) value loss are written out by hand and
// back-propagated through the two MLPs.
#include <cmath>
#include <numeric>

#include "rl/categorical.h"
#include "rl/ppo.h"

namespace rbs::rl {
namespace {

struct MinibatchLosses {
  double policy_loss = 0, value_loss = 0, entropy = 0, approx_kl = 0, clip_fraction = 0;
};

}  // namespace

void PpoTrainer::Update() {
  const RolloutBuffer& b = buffer_;
  const int batch = b.Size(), mb = config_.MinibatchSize(), na = action_count_;
  std::vector<int> order(batch);
  std::iota(order.begin(), order.end(), 0);
  Eigen::MatrixXd x(obs_size_, mb), logits, values, d_logits(na, mb), d_values(1, mb);
  Eigen::VectorXd g_actor(policy_->actor().ParameterCount());
  Eigen::VectorXd g_critic(policy_->critic().ParameterCount());
  Mlp::Cache actor_cache, critic_cache;
  std::vector<double> adv(mb), lp_all(static_cast<size_t>(na) * mb);
  MinibatchLosses sum;
  int minibatches = 0;
  for (int epoch = 0; epoch < config_.update_epochs; ++epoch) {
    Shuffle(order, rng_);
    double last_kl = 0.0;
    for (int start = 0; start < batch; start += mb) {
      for (int k = 0; k < mb; ++k) x.col(k) = b.observations.col(order[start + k]);
      policy_->actor().Forward(x, &logits, &actor_cache);
      policy_->critic().Forward(x, &values, &critic_cache);
      // Advantages of the policy-sampled steps, normalized over the minibatch.
      int n_pg = 0;
      double mean = 0, sq = 0;
      for (int k = 0; k < mb; ++k) {
        const int i = order[start + k];
        adv[k] = b.advantages[i];
        if (b.policy_sampled[i]) {
          ++n_pg;
          mean += adv[k];
        }
      }
      if (n_pg > 0) mean /= n_pg;
      for (int k = 0; k < mb; ++k) {
        if (b.policy_sampled[order[start + k]]) sq += (adv[k] - mean) * (adv[k] - mean);
      }
      // torch's std() is the unbiased estimate.
      const double sd = n_pg > 1 ? std::sqrt(sq / (n_pg - 1)) : 0.0;
      MinibatchLosses l;
      for (int k = 0; k < mb; ++k) {
        const int i = order[start + k];
        std::span<double> lp(lp_all.data() + static_cast<size_t>(k) * na, na);
        MaskedLogSoftmax(std::span<const double>(logits.col(k).data(), na), b.masks[i], lp);
        // Value loss (optionally clipped around the old value), all steps.
        const double v = values(0, k), ret = b.returns[i], v_old = b.values[i];
        double dv = v - ret, lv = 0.5 * dv * dv;
        if (config_.clip_vloss) {
          const double diff = v - v_old;
          const double clipped_diff = std::clamp(diff, -config_.clip_coef, config_.clip_coef);
          const double vc = v_old + clipped_diff, dvc = vc - ret;
          if (dvc * dvc > dv * dv) {
            lv = 0.5 * dvc * dvc;
            dv = std::abs(diff) < config_.clip_coef ? dvc : 0.0;
          }
        }
        l.value_loss += lv / mb;
        d_values(0, k) = config_.vf_coef * dv / mb;
        d_logits.col(k).setZero();
        if (!b.policy_sampled[i]) continue;
        // Clipped surrogate and entropy, policy-sampled steps only.
        const double a_k = config_.norm_adv ? (adv[k] - mean) / (sd + 1e-8) : adv[k];
        const double log_ratio = lp[b.actions[i]] - b.log_probs[i];
        const double ratio = std::exp(log_ratio);
        const double clipped = std::clamp(ratio, 1.0 - config_.clip_coef, 1.0 + config_.clip_coef);
        const double unclipped_loss = -a_k * ratio, clipped_loss = -a_k * clipped;
        l.policy_loss += std::max(unclipped_loss, clipped_loss) / n_pg;
        const double d_logp = unclipped_loss >= clipped_loss ? -a_k * ratio / n_pg : 0.0;
        const double h = MaskedEntropy(lp, b.masks[i]);
        l.entropy += h / n_pg;
        l.approx_kl += ((ratio - 1.0) - log_ratio) / n_pg;
        l.clip_fraction += (std::abs(ratio - 1.0) > config_.clip_coef ? 1.0 : 0.0) / n_pg;
        for (int a = 0; a < na; ++a) {
          if (!(b.masks[i] >> a & 1u)) continue;  // a masked logit is a constant
          const double p = std::exp(lp[a]);
          const double d_lp = (a == b.actions[i] ? 1.0 : 0.0) - p;
          const double d_h = -p * (lp[a] + h);  // dH/dz_a
          d_logits(a, k) = d_logp * d_lp - config_.ent_coef * d_h / n_pg;
        }
      }
      g_actor.setZero();
      g_critic.setZero();
      policy_->actor().Backward(actor_cache, d_logits, &g_actor);
      policy_->critic().Backward(critic_cache, d_values, &g_critic);
      ClipGradNorm(&g_actor, &g_critic, config_.max_grad_norm);
      actor_adam_.Step(&policy_->actor().Parameters(), g_actor, stats_.learning_rate);
      critic_adam_.Step(&policy_->critic().Parameters(), g_critic, stats_.learning_rate);
      sum.policy_loss += l.policy_loss;
      sum.value_loss += l.value_loss;
      sum.entropy += l.entropy;
      sum.approx_kl += l.approx_kl;
      sum.clip_fraction += l.clip_fraction;
      last_kl = l.approx_kl;
      ++minibatches;
    }
    if (config_.target_kl > 0.0 && last_kl > config_.target_kl) break;
  }
  stats_.policy_loss = sum.policy_loss / minibatches;
  stats_.value_loss = sum.value_loss / minibatches;
  stats_.entropy = sum.entropy / minibatches;
  stats_.approx_kl = sum.approx_kl / minibatches;
  stats_.clip_fraction = sum.clip_fraction / minibatches;
}

}  // namespace rbs::rl
