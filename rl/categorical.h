#pragma once
// The masked categorical distribution of MaskablePPO (sb3-contrib, MaskableCategorical):
// logits of disallowed actions are replaced by kMaskedLogit and the softmax renormalizes over
// the allowed ones (paper eq. 1: pi renormalized over the actions the shield allows). The
// entropy sums over allowed actions only. Masks are bit sets: bit a set = action a allowed.
#include <cstdint>
#include <span>

namespace rbs::rl {

inline constexpr double kMaskedLogit = -1e8;

// Writes log-probabilities of the masked distribution into `log_probs` (size = logits.size());
// disallowed actions get about kMaskedLogit. Precondition: `allowed` has a bit among the
// first logits.size() actions.
void MaskedLogSoftmax(std::span<const double> logits, std::uint32_t allowed,
                      std::span<double> log_probs);

// Entropy -sum p log p over allowed actions of a distribution given by its log-probs.
double MaskedEntropy(std::span<const double> log_probs, std::uint32_t allowed);

// Number of set bits among the first `action_count` actions.
int AllowedCount(std::uint32_t allowed, int action_count);

}  // namespace rbs::rl
