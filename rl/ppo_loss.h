#pragma once
// The PPO loss of one minibatch and its gradient w.r.t. the network outputs (CleanRL's ppo.py,
// safe-rl.md section 2.1 step 4; MaskablePPO's stored masks, section 2.3):
//   L = L_clip - ent_coef * H + vf_coef * L_V
//   L_clip = mean over policy-sampled steps of max(-A r, -A clip(r, 1 - eps, 1 + eps)),
//            r = exp(log pi(a|o, mask) - log pi_old), A normalized over the minibatch (norm_adv)
//   H      = mean entropy of the masked distributions (policy-sampled steps)
//   L_V    = mean of 0.5 (V - R)^2, or 0.5 max((V - R)^2, (V_clip - R)^2) with clip_vloss
// Steps chosen by the shield's default policy (policy_sampled == 0) only enter L_V.
#include <Eigen/Dense>
#include <span>

#include "rl/ppo_config.h"
#include "rl/rollout.h"

namespace rbs::rl {

struct PpoLosses {
  double policy_loss = 0, value_loss = 0, entropy = 0, approx_kl = 0, clip_fraction = 0;
  void Add(const PpoLosses& o);
  // L as above.
  double Total(const PpoConfig& c) const {
    return policy_loss - c.ent_coef * entropy + c.vf_coef * value_loss;
  }
};

// For the buffer steps `idx` (a minibatch) with the networks' current outputs `logits`
// (actions x n) and `values` (1 x n): returns the loss terms and writes dL/dlogits and
// dL/dvalues (same shapes) into *d_logits and *d_values.
PpoLosses PpoMinibatchGradients(const PpoConfig& c, const RolloutBuffer& b,
                                std::span<const int> idx, const Eigen::MatrixXd& logits,
                                const Eigen::MatrixXd& values, Eigen::MatrixXd* d_logits,
                                Eigen::MatrixXd* d_values);

}  // namespace rbs::rl
