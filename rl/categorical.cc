#include "rl/categorical.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <stdexcept>

namespace rbs::rl {

void MaskedLogSoftmax(std::span<const double> logits, std::uint32_t allowed,
                      std::span<double> log_probs) {
  const int n = static_cast<int>(logits.size());
  double max_logit = -INFINITY;
  for (int a = 0; a < n; ++a) {
    if (allowed & (1u << a)) max_logit = std::max(max_logit, logits[a]);
  }
  if (max_logit == -INFINITY) throw std::logic_error("MaskedLogSoftmax: no allowed action");
  double sum = 0.0;
  for (int a = 0; a < n; ++a) {
    if (allowed & (1u << a)) sum += std::exp(logits[a] - max_logit);
  }
  const double log_z = max_logit + std::log(sum);
  for (int a = 0; a < n; ++a) {
    log_probs[a] = (allowed & (1u << a)) ? logits[a] - log_z : kMaskedLogit - log_z;
  }
}

double MaskedEntropy(std::span<const double> log_probs, std::uint32_t allowed) {
  double h = 0.0;
  for (int a = 0; a < static_cast<int>(log_probs.size()); ++a) {
    if (allowed & (1u << a)) h -= std::exp(log_probs[a]) * log_probs[a];
  }
  return h;
}

int AllowedCount(std::uint32_t allowed, int action_count) {
  const std::uint32_t all = action_count >= 32 ? ~0u : (1u << action_count) - 1u;
  return std::popcount(allowed & all);
}

}  // namespace rbs::rl
