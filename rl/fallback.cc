#include "rl/fallback.h"

#include <bit>

namespace rbs::rl {

namespace {

int FixedIn(int fallback_action, std::uint32_t set) {
  const bool in = fallback_action >= 0 && fallback_action < 32 && (set >> fallback_action & 1u);
  return in ? fallback_action : std::countr_zero(set);
}

}  // namespace

FallbackChoice ResolveFallback(ShieldFallback mode, int fallback_action, std::uint32_t valid,
                               Shield* shield, std::span<const double> obs) {
  FallbackChoice c;
  c.allowed = valid;
  switch (mode) {
    case ShieldFallback::kPolicyValid:
      c.policy_sampled = true;
      return c;
    case ShieldFallback::kUniformValid:
      return c;
    case ShieldFallback::kFixedAction:
      c.action = FixedIn(fallback_action, valid);
      return c;
    case ShieldFallback::kDeclared:
    case ShieldFallback::kLeastViolated: {
      const std::uint32_t d = shield != nullptr ? shield->DeadlockChoice(obs, valid) & valid : 0;
      if (d == 0) {
        c.action = FixedIn(fallback_action, valid);
        return c;
      }
      c.declared = true;
      c.allowed = d;
      if (mode == ShieldFallback::kLeastViolated) {
        const int a = shield->LeastViolated(obs, d, fallback_action);
        if (a >= 0 && a < 32 && (d >> a & 1u)) {
          c.action = a;
          return c;
        }
      }
      if (fallback_action >= 0 && fallback_action < 32 && (d >> fallback_action & 1u)) {
        c.action = fallback_action;
      } else if (std::popcount(d) == 1) {
        c.action = std::countr_zero(d);
      } else {
        c.policy_sampled = true;
      }
      return c;
    }
  }
  return c;
}

}  // namespace rbs::rl
