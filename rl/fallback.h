#pragma once
// What an agent does when its shield forbids every task-valid action (paper eq. 1, pi_default):
// the one implementation used by training (PpoTrainer), evaluation (rl::Evaluate) and, through
// loop/, by `rbs eval`, the multi-agent runs and Python.
#include <cstdint>
#include <span>

#include "rl/ppo_config.h"
#include "rl/shield.h"

namespace rbs::rl {

struct FallbackChoice {
  // The actions the agent chooses among (non-empty, within `valid`), and how: the policy
  // renormalized over them (policy_sampled), else `action` when >= 0, else uniformly.
  std::uint32_t allowed = 0;
  bool policy_sampled = false;
  int action = -1;
  bool declared = false;  // the shield's DeadlockChoice decided
};

// Precondition: valid != 0. `shield` may be null (then kDeclared acts as kFixedAction).
FallbackChoice ResolveFallback(ShieldFallback mode, int fallback_action, std::uint32_t valid,
                               Shield* shield, std::span<const double> obs);

}  // namespace rbs::rl
