// PpoTrainer::Update: the PPO optimization phase (CleanRL's ppo.py, safe-rl.md section 2.1
// step 4) with MaskablePPO's stored masks (section 2.3). The gradients of the clipped
// surrogate, the entropy bonus and the (clipped) value loss are written out by hand and
// back-propagated through the two MLPs.
#include <cmath>
#include <numeric>

#include "rl/ppo.h"
#include "rl/ppo_loss.h"

namespace rbs::rl {

void PpoTrainer::Update() {
  const RolloutBuffer& b = buffer_;
  const int batch = b.Size(), mb = config_.MinibatchSize();
  std::vector<int> order(batch);
  std::iota(order.begin(), order.end(), 0);
  Eigen::MatrixXd x(obs_size_, mb), logits, values, d_logits(action_count_, mb), d_values(1, mb);
  Eigen::VectorXd g_actor(policy_->actor().ParameterCount());
  Eigen::VectorXd g_critic(policy_->critic().ParameterCount());
  Mlp::Cache actor_cache, critic_cache;
  PpoLosses sum;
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
          PpoMinibatchGradients(config_, b, idx, logits, values, &d_logits, &d_values);
      g_actor.setZero();
      g_critic.setZero();
      policy_->actor().Backward(actor_cache, d_logits, &g_actor);
      policy_->critic().Backward(critic_cache, d_values, &g_critic);
      ClipGradNorm(&g_actor, &g_critic, config_.max_grad_norm);
      actor_adam_.Step(&policy_->actor().Parameters(), g_actor, stats_.learning_rate);
      critic_adam_.Step(&policy_->critic().Parameters(), g_critic, stats_.learning_rate);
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
}

}  // namespace rbs::rl
