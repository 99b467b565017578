// PpoTrainer::CpoUpdate: the policy step of Constrained Policy Optimization for a categorical
// policy, as safety-starter-agents' CPOAgent.update_pi (safe-rl.md section 3.3), then the
// reward and cost critics. The Fisher-vector product of the mean KL is exact for a softmax
// policy: H v = mean_i J_i' F_i J_i v + damping v, with J_i the Jacobian of step i's logits
// w.r.t. the actor's parameters (Mlp::ForwardTangent gives J v, Mlp::Backward J' u) and
// F_i = diag(p_i) - p_i p_i' over the allowed actions (the Hessian of KL(p_old || p) in the
// logits at p = p_old).
#include <algorithm>
#include <cmath>

#include "rl/categorical.h"
#include "rl/cpo_math.h"
#include "rl/ppo.h"

namespace rbs::rl {
namespace {

// Log-probabilities of every column of `logits` under the stored masks.
void LogProbs(const Eigen::MatrixXd& logits, const std::vector<std::uint32_t>& masks,
              Eigen::MatrixXd* lp) {
  const int na = static_cast<int>(logits.rows());
  lp->resize(na, logits.cols());
  for (Eigen::Index k = 0; k < logits.cols(); ++k) {
    MaskedLogSoftmax(std::span<const double>(logits.col(k).data(), na), masks[k],
                     std::span<double>(lp->col(k).data(), na));
  }
}

}  // namespace

void PpoTrainer::CpoUpdate() {
  const RolloutBuffer& b = buffer_;
  const int batch = b.Size(), na = action_count_;
  Mlp& actor = policy_->actor();
  std::vector<int> cols;
  for (int i = 0; i < batch; ++i) {
    if (b.policy_sampled[i]) cols.push_back(i);
  }
  const int n = static_cast<int>(cols.size());
  if (n >= 2) {
    Eigen::MatrixXd x(obs_size_, n), logits, lp_old;
    for (int k = 0; k < n; ++k) x.col(k) = b.observations.col(cols[k]);
    Mlp::Cache cache;
    actor.Forward(x, &logits, &cache);
    std::vector<std::uint32_t> masks(n);
    std::vector<int> actions(n);
    for (int k = 0; k < n; ++k) {
      masks[k] = b.masks[cols[k]];
      actions[k] = b.actions[cols[k]];
    }
    LogProbs(logits, masks, &lp_old);
    const Eigen::MatrixXd p_old = lp_old.array().exp();
    // Reward advantages standardized, cost advantages centred (safe_rl/pg/buffer.py::get).
    Eigen::VectorXd adv(n), cadv(n), old_logp(n);
    for (int k = 0; k < n; ++k) {
      adv(k) = b.advantages[cols[k]];
      cadv(k) = b.cost_advantages[cols[k]];
      old_logp(k) = lp_old(actions[k], k);
    }
    const double mean = adv.mean();
    const double sd = std::sqrt((adv.array() - mean).square().sum() / std::max(1, n - 1));
    adv = (adv.array() - mean) / (sd + 1e-8);
    cadv = cadv.array() - cadv.mean();
    // Gradients at theta_old (ratio 1): g of the loss -mean(r A), b of the cost surrogate
    // mean(r A_c); d log p(a) / dz = onehot(a) - p.
    Eigen::MatrixXd dg = Eigen::MatrixXd::Zero(na, n), db = Eigen::MatrixXd::Zero(na, n);
    for (int k = 0; k < n; ++k) {
      for (int a = 0; a < na; ++a) {
        if (!(masks[k] >> a & 1u)) continue;
        const double d = (a == actions[k] ? 1.0 : 0.0) - p_old(a, k);
        dg(a, k) = -adv(k) * d / n;
        db(a, k) = cadv(k) * d / n;
      }
    }
    Eigen::VectorXd g = Eigen::VectorXd::Zero(actor.ParameterCount());
    Eigen::VectorXd bc = Eigen::VectorXd::Zero(actor.ParameterCount());
    actor.Backward(cache, dg, &g);
    actor.Backward(cache, db, &bc);
    // The Fisher-vector products on every cpo_fvp_stride-th step (OpenAI baselines' TRPO uses
    // every 5th): the products dominate the update's cost.
    const int stride = config_.cpo_fvp_stride, ns = (n + stride - 1) / stride;
    Eigen::MatrixXd xs(obs_size_, ns), ps(na, ns), logits_s;
    for (int k = 0; k < ns; ++k) {
      xs.col(k) = x.col(k * stride);
      ps.col(k) = p_old.col(k * stride);
    }
    Mlp::Cache cache_s;
    actor.Forward(xs, &logits_s, &cache_s);
    auto fvp = [&](const Eigen::VectorXd& v) {
      Eigen::MatrixXd jv;
      actor.ForwardTangent(cache_s, v, &jv);
      Eigen::MatrixXd u(na, ns);
      for (int k = 0; k < ns; ++k) {
        const double pu = ps.col(k).dot(jv.col(k));
        u.col(k) = (ps.col(k).array() * (jv.col(k).array() - pu)).matrix() / ns;
      }
      Eigen::VectorXd out = Eigen::VectorXd::Zero(actor.ParameterCount());
      actor.Backward(cache_s, u, &out);
      return Eigen::VectorXd(out + config_.cpo_damping * v);
    };
    // The constraint offset: (J_c - d), per step when divided by the mean episode length.
    double c = last_mean_cost_ - config_.cost_limit;
    if (config_.cpo_per_step_offset) c /= (last_mean_length_ + 1e-8);
    const double delta = config_.cpo_target_kl;
    const Eigen::VectorXd v = ConjugateGradient(fvp, g, config_.cpo_cg_iters);
    const Eigen::VectorXd hv = fvp(v);
    const double q = v.dot(hv);
    const bool b_zero = bc.squaredNorm() <= 1e-8;
    Eigen::VectorXd w = Eigen::VectorXd::Zero(v.size());
    double r = 0, s = 0;
    if (!(b_zero && c < 0)) {
      w = ConjugateGradient(fvp, bc, config_.cpo_cg_iters);
      r = w.dot(hv);
      s = w.dot(fvp(w));
    }
    const CpoDual dual = SolveCpoDual(q, r, s, c, delta, b_zero);
    const Eigen::VectorXd step = CpoStep(dual, v, w);
    // Backtracking line search on the KL, the loss (cases > 1) and the cost surrogate.
    auto evaluate = [&](double* loss, double* cost_surr, double* kl) {
      Eigen::MatrixXd new_logits, lp;
      actor.Forward(x, &new_logits);
      LogProbs(new_logits, masks, &lp);
      double l = 0, cs = 0, k_sum = 0;
      for (int k = 0; k < n; ++k) {
        const double ratio = std::exp(lp(actions[k], k) - old_logp(k));
        l -= ratio * adv(k);
        cs += ratio * cadv(k);
        for (int a = 0; a < na; ++a) {
          if (masks[k] >> a & 1u) k_sum += p_old(a, k) * (lp_old(a, k) - lp(a, k));
        }
      }
      *loss = l / n;
      *cost_surr = cs / n;
      *kl = k_sum / n;
    };
    double loss_old = 0, cost_old = 0, kl = 0;
    evaluate(&loss_old, &cost_old, &kl);
    const Eigen::VectorXd theta_old = actor.Parameters();
    bool accepted = false;
    int tries = 0;
    for (double beta = 1.0; tries < config_.cpo_backtrack_iters && !accepted; ++tries) {
      actor.Parameters() = theta_old - beta * step;
      double loss_new = 0, cost_new = 0;
      evaluate(&loss_new, &cost_new, &kl);
      accepted = std::isfinite(kl) && kl <= delta &&
                 (static_cast<int>(dual.cpo_case) <= 1 || loss_new <= loss_old) &&
                 cost_new - cost_old <= std::max(-c, 0.0);
      if (accepted) stats_.policy_loss = loss_new;
      beta *= config_.cpo_backtrack_coeff;
    }
    if (!accepted) {
      actor.Parameters() = theta_old;
      ++stats_.cpo_rejected;
    }
    stats_.cpo_case = static_cast<int>(dual.cpo_case);
    stats_.cpo_accepted = accepted;
    stats_.approx_kl = accepted ? kl : 0.0;
  }
  UpdateCritics();
}

}  // namespace rbs::rl
