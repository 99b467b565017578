// PpoTrainer::Update: the PPO optimization phase (CleanRL's ppo.py, safe-rl.md section 2.1
// step 4) with MaskablePPO's stored masks (section 2.3). The gradients of the clipped
// surrogate, the entropy bonus and the (clipped) value loss are written out by hand and
// back-propagated through the two MLPs. ppo-lag (section 3.2) updates the penalty first,
// feeds the penalized advantage to the same loss and fits the cost critic alongside.
#include <cmath>
#include <numeric>
#include <optional>

#include "rl/lagrange.h"
#include "rl/ppo.h"
#include "rl/ppo_loss.h"

namespace rbs::rl {
namespace {

// (A_norm - lambda A_c_centred) / (1 + lambda) over the policy-sampled steps of the batch.
void PenalizeAdvantages(double lambda, RolloutBuffer* b) {
  double n = 0, sum = 0, csum = 0;
  for (int i = 0; i < b->Size(); ++i) {
    if (!b->policy_sampled[i]) continue;
    ++n;
    sum += b->advantages[i];
    csum += b->cost_advantages[i];
  }
  if (n < 1) return;
  const double mean = sum / n, cmean = csum / n;
  double sq = 0;
  for (int i = 0; i < b->Size(); ++i) {
    if (b->policy_sampled[i]) sq += (b->advantages[i] - mean) * (b->advantages[i] - mean);
  }
  const double sd = n > 1 ? std::sqrt(sq / (n - 1)) : 0.0;
  for (int i = 0; i < b->Size(); ++i) {
    const double a = (b->advantages[i] - mean) / (sd + 1e-8);
    b->advantages[i] = (a - lambda * (b->cost_advantages[i] - cmean)) / (1.0 + lambda);
  }
}

// One Adam step of the cost critic on 0.5 (V_c - R_c)^2 over the minibatch `idx`.
double CostCriticStep(Mlp* critic, Adam* adam, const RolloutBuffer& b, std::span<const int> idx,
                      const Eigen::MatrixXd& x, double vf_coef, double max_grad_norm, double lr) {
  const int mb = static_cast<int>(idx.size());
  Eigen::MatrixXd v, d(1, mb);
  Mlp::Cache cache;
  critic->Forward(x, &v, &cache);
  double loss = 0;
  for (int k = 0; k < mb; ++k) {
    const double dv = v(0, k) - b.cost_returns[idx[k]];
    loss += 0.5 * dv * dv / mb;
    d(0, k) = vf_coef * dv / mb;
  }
  Eigen::VectorXd g = Eigen::VectorXd::Zero(critic->ParameterCount()), none;
  critic->Backward(cache, d, &g);
  ClipGradNorm(&g, &none, max_grad_norm);
  adam->Step(&critic->Parameters(), g, lr);
  return loss;
}

}  // namespace

void PpoTrainer::Update() {
  if (config_.cost_method == CostMethod::kCpo) {
    CpoUpdate();
    return;
  }
  std::optional<RolloutBuffer> penalized;
  PpoConfig loss_config = config_;
  if (lagrange_ != nullptr) {
    if (rollout_episodes_ > 0) lagrange_->Update(last_mean_cost_);
    stats_.lagrange_multiplier = lagrange_->lambda();
    penalized.emplace(buffer_);
    PenalizeAdvantages(lagrange_->lambda(), &*penalized);
    loss_config.norm_adv = false;  // normalized over the batch above
  }
  const RolloutBuffer& b = penalized ? *penalized : buffer_;
  const int batch = b.Size(), mb = config_.MinibatchSize();
  std::vector<int> order(batch);
  std::iota(order.begin(), order.end(), 0);
  Eigen::MatrixXd x(obs_size_, mb), logits, values, d_logits(action_count_, mb), d_values(1, mb);
  Eigen::VectorXd g_actor(policy_->actor().ParameterCount());
  Eigen::VectorXd g_critic(policy_->critic().ParameterCount());
  Mlp::Cache actor_cache, critic_cache;
  PpoLosses sum;
  double cost_loss = 0;
  int minibatches = 0;
  for (int epoch = 0; epoch < config_.update_epochs; ++epoch) {
    Shuffle(order, rng_);
    double last_kl = 0.0;
    for (int start = 0; start < batch; start += mb) {
      const std::span<const int> idx(order.data() + start, mb);
      for (int k = 0; k < mb; ++k) x.col(k) = b.observations.col(idx[k]);
      policy_->actor().Forward(x, &logits, &actor_cache);
      policy_->critic().Forward(x, &values, &critic_cache);
      const PpoLosses l =
          PpoMinibatchGradients(loss_config, b, idx, logits, values, &d_logits, &d_values);
      g_actor.setZero();
      g_critic.setZero();
      policy_->actor().Backward(actor_cache, d_logits, &g_actor);
      policy_->critic().Backward(critic_cache, d_values, &g_critic);
      ClipGradNorm(&g_actor, &g_critic, config_.max_grad_norm);
      actor_adam_.Step(&policy_->actor().Parameters(), g_actor, stats_.learning_rate);
      critic_adam_.Step(&policy_->critic().Parameters(), g_critic, stats_.learning_rate);
      if (cost_critic_ != nullptr) {
        cost_loss += CostCriticStep(cost_critic_.get(), cost_adam_.get(), b, idx, x,
                                    config_.vf_coef, config_.max_grad_norm, stats_.learning_rate);
      }
      sum.Add(l);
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
  stats_.cost_value_loss = cost_loss / minibatches;
}

// CPO's critics: config.update_epochs epochs of minibatch Adam steps on 0.5 (V - R)^2 for the
// reward critic and the cost critic (no value clipping).
void PpoTrainer::UpdateCritics() {
  const RolloutBuffer& b = buffer_;
  const int batch = b.Size(), mb = config_.MinibatchSize();
  std::vector<int> order(batch);
  std::iota(order.begin(), order.end(), 0);
  Eigen::MatrixXd x(obs_size_, mb), values, d(1, mb);
  Eigen::VectorXd g(policy_->critic().ParameterCount()), none;
  Mlp::Cache cache;
  double loss = 0, cost_loss = 0;
  int minibatches = 0;
  for (int epoch = 0; epoch < config_.update_epochs; ++epoch) {
    Shuffle(order, rng_);
    for (int start = 0; start < batch; start += mb) {
      const std::span<const int> idx(order.data() + start, mb);
      for (int k = 0; k < mb; ++k) x.col(k) = b.observations.col(idx[k]);
      policy_->critic().Forward(x, &values, &cache);
      for (int k = 0; k < mb; ++k) {
        const double dv = values(0, k) - b.returns[idx[k]];
        loss += 0.5 * dv * dv / mb;
        d(0, k) = config_.vf_coef * dv / mb;
      }
      g.setZero();
      policy_->critic().Backward(cache, d, &g);
      ClipGradNorm(&g, &none, config_.max_grad_norm);
      critic_adam_.Step(&policy_->critic().Parameters(), g, stats_.learning_rate);
      cost_loss += CostCriticStep(cost_critic_.get(), cost_adam_.get(), b, idx, x, config_.vf_coef,
                                  config_.max_grad_norm, stats_.learning_rate);
      ++minibatches;
    }
  }
  stats_.value_loss = loss / minibatches;
  stats_.cost_value_loss = cost_loss / minibatches;
}

}  // namespace rbs::rl
