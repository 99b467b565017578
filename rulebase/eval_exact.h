#pragma once
// The exact reference evaluation of rules (rules.md section 1 and 2): real arithmetic on the
// observed values, which are doubles and therefore exact rationals.
//
// It first evaluates with outward-rounded long double intervals and decides a comparison when
// the intervals settle it; otherwise it recomputes both sides with exact rationals
// (BigRational). The answer is always the exact one. Used by the tests (differential test of
// the compiled evaluator) and by the solver to confirm false positives; not for the hot path.
#include <cstdint>
#include <span>
#include <vector>

#include "rulebase/expr.h"
#include "rulebase/schema.h"

namespace rbs::rulebase {

// True iff `rule.when` holds on `obs` (schema.size() finite doubles). A quantifier ranges over
// the slots whose `present` is > 0.5; a bool feature is true iff its value is > 0.5. Throws
// std::invalid_argument when the condition nests deeper than kMaxExprDepth (expr.h; never for
// rules from ParseRules).
bool EvaluateExact(const Rule& rule, const Schema& schema, std::span<const double> obs);

// The same for a bare condition with `var_count` variables.
bool EvaluateConditionExact(const Expr& condition, int var_count, const Schema& schema,
                            std::span<const double> obs);

// Bit a set iff some rule with action a fires. When `fired` is given, it receives the indices
// (into `rules`) of every rule that fires, in order.
std::uint32_t ExactForbidden(const std::vector<Rule>& rules, const Schema& schema,
                             std::span<const double> obs, std::vector<int>* fired = nullptr);

}  // namespace rbs::rulebase
