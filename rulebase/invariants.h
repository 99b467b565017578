#pragma once
// Testing observations against a schema's domain: every value finite and inside its range,
// bool features exactly 0 or 1, and every domain invariant (schema.h, InvariantKind) holding.
//
//   if (auto why = rbs::rulebase::CheckObservation(schema, obs)) {
//     // *why: "vehicles.3: cos_h^2 + sin_h^2 = 0.25, not 1 within 1e-06"
//   }
//
// The verifier assumes exactly these facts, so a state it reports (a deadlock witness, a
// counter-example) passes this check, and an observation that fails it is outside what the
// verifier reasoned about.
#include <optional>
#include <span>
#include <string>

#include "rulebase/schema.h"

namespace rbs::rulebase {

// nullopt when `obs` (schema.size() doubles) is inside the domain; otherwise the first broken
// fact, in one line naming the feature and the value.
std::optional<std::string> CheckObservation(const Schema& schema, std::span<const double> obs);

// The same for the invariants only (ranges and types not checked).
std::optional<std::string> CheckInvariants(const Schema& schema, std::span<const double> obs);

}  // namespace rbs::rulebase
