#pragma once
// A self-check of the Z3 encoding (solver/encoder.h) for callers outside solver/, which may not
// see Z3's types: the fuzz target of the encoding uses it.
#include <vector>

#include "rulebase/rules.h"
#include "rulebase/schema.h"

namespace rbs::solver {

// Encodes each rule's condition (one Z3 context for all) over the schema's full world and over
// the slot sets its positive and negated queries need (slot_needs.h), then evaluates the
// encoding on each observation. Returns the index of the first rule whose encoding disagrees
// with the exact evaluator (rulebase/eval_exact.h) on some observation, or -1 when all agree.
// Z3 errors propagate.
int EncodingDisagreement(const rulebase::Schema& schema, const std::vector<rulebase::Rule>& rules,
                         const std::vector<std::vector<double>>& observations);

}  // namespace rbs::solver
