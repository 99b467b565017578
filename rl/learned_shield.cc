#include "rl/learned_shield.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "rl/text_util.h"

namespace rbs::rl {
namespace {

using detail::Str;

// log(1 + exp(x)) without overflow.
double Softplus(double x) { return x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x)); }
double Sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

}  // namespace

std::vector<std::string> LearnedShieldConfig::Validate() const {
  std::vector<std::string> bad;
  auto need = [&bad](bool ok, const std::string& msg) {
    if (!ok) bad.push_back(msg);
  };
  need(hidden.size() <= 16, "shield_hidden: " + Str(hidden.size()) + " layers (at most 16)");
  for (int w : hidden) need(w >= 1 && w <= 65536, "shield_hidden: width " + Str(w) + " not in [1, 65536]");
  need(learning_rate > 0 && learning_rate < 1,
       "shield_learning_rate: " + Str(learning_rate) + " is not in (0, 1)");
  need(batch_size >= 2 && batch_size <= 1000000,
       "shield_batch_size: " + Str(batch_size) + " is not in [2, 1000000]");
  need(update_every >= 1, "shield_update_every: " + Str(update_every) + " must be >= 1");
  need(update_steps >= 1 && update_steps <= 10000,
       "shield_update_steps: " + Str(update_steps) + " is not in [1, 10000]");
  need(threshold > 0 && threshold < 1, "shield_threshold: " + Str(threshold) + " is not in (0, 1)");
  need(safe_capacity >= 1, "shield_safe_capacity: " + Str(safe_capacity) + " must be >= 1");
  return bad;
}

// d/dz of -log sigmoid(z) is sigmoid(z) - 1; of -log(1 - sigmoid(z)) is sigmoid(z).
double BalancedBce(std::span<const double> safe_logits, std::span<const double> unsafe_logits,
                   std::span<double> d_safe, std::span<double> d_unsafe) {
  double loss = 0;
  const double ns = static_cast<double>(safe_logits.size());
  const double nu = static_cast<double>(unsafe_logits.size());
  for (size_t i = 0; i < safe_logits.size(); ++i) {
    const double z = safe_logits[i];
    loss += Softplus(-z) / ns;  // -log sigmoid(z)
    d_safe[i] = (Sigmoid(z) - 1.0) / ns;
  }
  for (size_t i = 0; i < unsafe_logits.size(); ++i) {
    const double z = unsafe_logits[i];
    loss += Softplus(z) / nu;  // -log(1 - sigmoid(z))
    d_unsafe[i] = Sigmoid(z) / nu;
  }
  return loss;
}

LearnedShield::LearnedShield(int observation_size, int action_count,
                             const LearnedShieldConfig& config)
    : obs_size_(observation_size),
      action_count_(action_count),
      config_(config),
      net_(observation_size + action_count, config.hidden, 1, Activation::kRelu),
      adam_(net_.ParameterCount(), {.epsilon = 1e-8}),
      rng_(MixSeed(config.seed, 0x5417)),
      normalizer_(observation_size) {
  if (auto bad = config.Validate(); !bad.empty()) {
    throw std::invalid_argument("LearnedShieldConfig: " + bad.front());
  }
  if (action_count < 1 || action_count > 32) throw std::invalid_argument("LearnedShield: actions");
  net_.InitOrthogonal(rng_, std::sqrt(2.0), 1.0);
}

void LearnedShield::Input(std::span<const double> obs, int action,
                          Eigen::Ref<Eigen::VectorXd> col) const {
  for (int i = 0; i < obs_size_; ++i) col(i) = obs[i];
  normalizer_.Apply(col.head(obs_size_));
  col.tail(action_count_).setZero();
  col(obs_size_ + action) = 1.0;
}

void LearnedShield::Safety(std::span<const double> obs, std::span<double> out) const {
  Eigen::MatrixXd x(obs_size_ + action_count_, action_count_), y;
  for (int a = 0; a < action_count_; ++a) Input(obs, a, x.col(a));
  net_.Forward(x, &y);
  for (int a = 0; a < action_count_; ++a) out[a] = Sigmoid(y(0, a));
}

std::uint32_t LearnedShield::Forbidden(std::span<const double> obs) {
  std::uint32_t out = 0;
  ForbiddenBatch(obs, 1, std::span<std::uint32_t>(&out, 1));
  return out;
}

void LearnedShield::ForbiddenBatch(std::span<const double> obs, int count,
                                   std::span<std::uint32_t> out) {
  for (int i = 0; i < count; ++i) out[i] = 0;
  if (unsafe_obs_.empty() || updates_ == 0) return;  // nothing learned yet: allow all
  const int in = obs_size_ + action_count_;
  batch_x_.resize(in, static_cast<Eigen::Index>(count) * action_count_);
  for (int i = 0; i < count; ++i) {
    for (int a = 0; a < action_count_; ++a) {
      Input(obs.subspan(static_cast<size_t>(i) * obs_size_, obs_size_), a,
            batch_x_.col(i * action_count_ + a));
    }
  }
  net_.Forward(batch_x_, &out_);
  // S > threshold  <=>  logit > log(threshold / (1 - threshold)).
  const double cut = std::log(config_.threshold / (1.0 - config_.threshold));
  for (int i = 0; i < count; ++i) {
    std::uint32_t m = 0;
    for (int a = 0; a < action_count_; ++a) {
      if (!(out_(0, i * action_count_ + a) > cut)) m |= 1u << a;
    }
    out[i] = m;
  }
}

void LearnedShield::OnEpisodeEnd(const Incident& t, bool catastrophe) {
  const int n = static_cast<int>(std::min(t.actions.size(), t.observations.size()));
  if (n == 0) return;
  Eigen::MatrixXd batch(obs_size_, n);
  for (int k = 0; k < n; ++k) {
    for (int i = 0; i < obs_size_; ++i) batch(i, k) = t.observations[k][i];
  }
  normalizer_.Update(batch);
  for (int k = 0; k < n; ++k) {
    AddTransition(t.observations[k], t.actions[k], !(catastrophe && k + 1 == n));
  }
}

void LearnedShield::AddTransition(std::span<const double> obs, int action, bool safe) {
  if (safe) {
    if (static_cast<int>(safe_obs_.size()) < config_.safe_capacity) {
      safe_obs_.emplace_back(obs.begin(), obs.end());
      safe_action_.push_back(action);
    } else {
      const size_t slot = static_cast<size_t>(safe_seen_ % config_.safe_capacity);
      safe_obs_[slot].assign(obs.begin(), obs.end());
      safe_action_[slot] = action;
    }
    ++safe_seen_;
  } else {
    unsafe_obs_.emplace_back(obs.begin(), obs.end());
    unsafe_action_.push_back(action);
  }
  if (++since_update_ >= config_.update_every && !unsafe_obs_.empty()) {
    since_update_ = 0;
    Train();
  }
}

double LearnedShield::Train() {
  if (unsafe_obs_.empty()) return 0.0;
  const int n_neg = std::min<int>(config_.batch_size / 2, static_cast<int>(unsafe_obs_.size()));
  const int n_pos = safe_obs_.empty() ? 0 : config_.batch_size - n_neg;
  const int in = obs_size_ + action_count_, n = n_pos + n_neg;
  Eigen::MatrixXd x(in, n), y, d(1, n);
  Eigen::VectorXd grad(net_.ParameterCount());
  Mlp::Cache cache;
  double total = 0;
  for (int step = 0; step < config_.update_steps; ++step) {
    for (int k = 0; k < n_pos; ++k) {
      const int j = UniformInt(rng_, static_cast<int>(safe_obs_.size()));
      Input(safe_obs_[j], safe_action_[j], x.col(k));
    }
    for (int k = 0; k < n_neg; ++k) {
      const int j = UniformInt(rng_, static_cast<int>(unsafe_obs_.size()));
      Input(unsafe_obs_[j], unsafe_action_[j], x.col(n_pos + k));
    }
    net_.Forward(x, &y, &cache);
    total += BalancedBce(std::span<const double>(y.data(), n_pos),
                         std::span<const double>(y.data() + n_pos, n_neg),
                         std::span<double>(d.data(), n_pos),
                         std::span<double>(d.data() + n_pos, n_neg));
    grad.setZero();
    net_.Backward(cache, d, &grad);
    adam_.Step(&net_.Parameters(), grad, config_.learning_rate);
  }
  ++updates_;
  return total / config_.update_steps;
}

}  // namespace rbs::rl
