#include "python/masking.h"

#include <vector>

#include "rulebase/deadlock.h"
#include "rulebase/invariants.h"
#include "sim/observation.h"
#include "sim/world.h"

namespace rbs::python {

MaskInfo ShieldMask(Shield* shield, std::span<const double> obs, std::uint32_t valid) {
  MaskInfo m;
  m.valid = valid;
  if (shield != nullptr) {
    std::vector<rulebase::BadRow> bad;
    shield->Forbidden(obs, 1, std::span<std::uint32_t>(&m.forbidden, 1), &bad);
    if (!bad.empty()) {
      m.refused = bad[0].feature.Describe(shield->schema());
    } else if (auto why = rulebase::CheckInvariants(shield->schema(), obs)) {
      m.refused = "domain invariant broken: " + *why;
      m.forbidden = (1u << sim::kActionCount) - 1;
    }
  }
  m.allowed = m.valid & ~m.forbidden;
  if (m.allowed == 0 && m.valid != 0) {
    m.fallback = true;
    m.deadlock = m.refused.empty();
    const std::uint32_t brake = 1u << static_cast<int>(sim::Action::kSlower);
    // A deadlock on a judged observation: the base's declared semantics (rulebase/deadlock.h,
    // as rbs train's default `declared`), braking when that is among the least severe
    // actions, else all of them for the agent to choose from. A refused observation cannot
    // be judged: brake.
    std::uint32_t choice = m.valid;
    if (m.deadlock) {
      const rulebase::ShieldResult fired = shield->Evaluate(obs);
      choice = rulebase::ChooseInDeadlock(shield->rules(), fired.fired, m.valid).allowed;
      if (choice == 0) choice = m.valid;
    }
    m.allowed = (choice & brake) != 0 ? brake : choice;
    if (!m.deadlock) {
      m.allowed = (m.valid & brake) != 0 ? brake : m.valid & (~m.valid + 1);  // lowest valid
    }
  }
  return m;
}

}  // namespace rbs::python
