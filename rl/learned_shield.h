#pragma once
// The learned shield of parametric ShieldPPO (the authors' ppo.py::Shield, ShieldBuffer and
// ShieldPPO, safe-rl.md section 1.6). S(o, a) = sigmoid(MLP([normalized o, onehot(a)])) is the
// estimated probability that action a is safe in observation o; a is allowed iff
// S(o, a) > threshold. It implements rl::Shield, so the trainer masks with it exactly where it
// masks with the rule shield.
//
// Data: at the end of every episode each (observation, action) of the trajectory goes to the
// safe buffer, except the last one of an episode that ended in a catastrophe, which goes to the
// unsafe buffer. The safe buffer is a ring of `safe_capacity` pairs (the oldest is overwritten;
// the authors' is unbounded, which grows to gigabytes over 1e6 steps); the unsafe buffer keeps
// every pair. Observations are normalized by running statistics of the observations added.
//
// Training: every `update_every` added transitions, once at least one unsafe pair exists,
// `update_steps` Adam steps, each on a fresh batch of n_neg = min(batch_size / 2, |unsafe|)
// unsafe and batch_size - n_neg safe pairs drawn uniformly with replacement, on the balanced
// binary cross-entropy
//   L = mean_safe[-log S] + mean_unsafe[-log(1 - S)]
// (the sum of the two class-wise means, so the class ratio does not matter; the authors' loss).
// Deterministic for `seed`.
//
// Defaults: the authors' except the network (64-64 ReLU instead of 256-256-256 ReLU) and the
// batch (256 instead of 1024), which keep a run above 3,000 steps/s on one core;
// `rbs train --preset authors` restores 256-256-256 and 1024.
#include <cstdint>
#include <string>
#include <vector>

#include "rl/adam.h"
#include "rl/mlp.h"
#include "rl/normalizer.h"
#include "rl/random.h"
#include "rl/shield.h"

namespace rbs::rl {

struct LearnedShieldConfig {
  std::vector<int> hidden = {64, 64};  // ReLU layers (authors: 256, 256, 256)
  double learning_rate = 5e-4;         // Adam (authors)
  int batch_size = 256;                // pairs per gradient step (authors: 1024)
  int update_every = 500;              // transitions between updates (authors: max_ep_len)
  int update_steps = 10;               // gradient steps per update (authors: K_epochs)
  double threshold = 0.5;              // allowed iff S > threshold (authors)
  int safe_capacity = 100000;          // safe pairs kept (ring)
  std::uint64_t seed = 1;

  std::vector<std::string> Validate() const;
};

// The balanced BCE above for network outputs (logits) of safe and unsafe pairs; writes
// dL/dlogit into the two spans (same sizes as the inputs). Either set may be empty (its term
// is then 0).
double BalancedBce(std::span<const double> safe_logits, std::span<const double> unsafe_logits,
                   std::span<double> d_safe, std::span<double> d_unsafe);

class LearnedShield : public Shield {
 public:
  LearnedShield(int observation_size, int action_count, const LearnedShieldConfig& config);

  // S(o, a) for every action of one raw observation, into `out` (size action_count).
  void Safety(std::span<const double> obs, std::span<double> out) const;

  std::uint32_t Forbidden(std::span<const double> obs) override;
  void ForbiddenBatch(std::span<const double> obs, int count,
                      std::span<std::uint32_t> out) override;
  void OnEpisodeEnd(const Incident& trajectory, bool catastrophe) override;
  // The number of unsafe pairs learned from (the shield's "constraints").
  int ActiveRuleCount() const override { return static_cast<int>(unsafe_obs_.size()); }

  // Adds one labelled pair (the buffers above); trains when the schedule says so.
  void AddTransition(std::span<const double> obs, int action, bool safe);
  // One update of `update_steps` gradient steps now (no-op without unsafe pairs); returns the
  // mean loss.
  double Train();

  int updates() const { return updates_; }
  std::int64_t safe_count() const { return safe_seen_; }

 private:
  void Input(std::span<const double> obs, int action, Eigen::Ref<Eigen::VectorXd> col) const;

  int obs_size_, action_count_;
  LearnedShieldConfig config_;
  Mlp net_;
  Adam adam_;
  Rng rng_;
  ObservationNormalizer normalizer_;
  std::vector<std::vector<double>> safe_obs_, unsafe_obs_;
  std::vector<int> safe_action_, unsafe_action_;
  std::int64_t safe_seen_ = 0;
  int since_update_ = 0, updates_ = 0;
  Eigen::MatrixXd batch_x_, out_;
};

}  // namespace rbs::rl
