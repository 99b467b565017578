#pragma once
// The action mask of rbs.Env and rbs.VectorEnv: the task's valid actions less the ones a shield
// forbids, with the fallback when nothing is left.
#include <cstdint>
#include <span>
#include <string>

#include "python/shield.h"

namespace rbs::python {

struct MaskInfo {
  std::uint32_t valid = 0, forbidden = 0, allowed = 0;  // bit a: action a
  bool fallback = false;
  bool deadlock = false;  // the shield forbade every valid action (observation not refused)
  std::string refused;    // why the shield refused the observation; "" when it judged it
};

// The valid actions less the shield's forbidden ones (`shield` may be null: the valid actions).
// The mask never allows an action the shield forbids, except for the fallback: when the shield
// leaves no valid action, or refuses the observation (not finite, out of range, or breaking a
// domain invariant, which the verifier assumes): in a deadlock, the declared semantics' choice
// (slower when among it), and for a refused observation slower, or the first valid action when
// braking is not valid.
MaskInfo ShieldMask(Shield* shield, std::span<const double> obs, std::uint32_t valid);

}  // namespace rbs::python
