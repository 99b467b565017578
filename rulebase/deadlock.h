#pragma once
// The deadlock semantics a rule base declares (issue 22): when every valid action is forbidden,
// the shield allows the valid actions whose most severe forbidding rule is least severe (the
// rules' `severity` clauses, expr.h). Leaving the road (severity 5 in the expert library) is
// then never chosen while a collision rule's action remains. One implementation, used by the
// rule shield (loop/), the verifier's report on a deadlock witness (audit/) and Python.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "rulebase/expr.h"
#include "rulebase/schema.h"

namespace rbs::rulebase {

// A deadlock the semantics resolves with an action whose worst rule is below this severity;
// at or above it (every valid action guarded by such rules) it is unresolved and a submission
// that creates it goes to review.
inline constexpr int kUnresolvedSeverity = 5;

struct DeadlockChoice {
  std::uint32_t allowed = 0;  // the chosen valid actions (empty when `valid` is)
  int severity = -1;          // the severity they share: the least, over valid actions, of
                              // the most severe rule forbidding each
  std::uint32_t valid = 0;    // the actions chosen from
  // The base declares a way out: some valid actions are less severe than others (a tie over
  // every valid action declares nothing), and the chosen ones are below kUnresolvedSeverity.
  bool resolved() const {
    return allowed != 0 && allowed != valid && severity < kUnresolvedSeverity;
  }
};

// `fired`: indices into `rules` of the rules that fire on the observation (every one of them,
// e.g. ShieldEvaluator::Evaluate(obs, true)). An action of `valid` no fired rule forbids has
// severity -1 and alone is chosen (no deadlock).
DeadlockChoice ChooseInDeadlock(const std::vector<Rule>& rules, std::span<const int> fired,
                                std::uint32_t valid);

// How deep `obs` lies inside the region where `rule` fires, as a fraction of the ranges its
// comparisons can take: every comparison `a < b` scores (b - a) / w, with w the width of the
// bound of a - b over the schema's box (rulebase/ranges.h; 1 when that is 0), so that rules
// over metres, speeds and headings compare; `and` and `forall` take the minimum, `or` and
// `exists` the maximum, `not` negates. A bool feature, a literal and a chained
// forbidden(a) score +inf when true and -inf when false: they gate a rule, they do not measure
// how close it is to not firing; forbidden(a) is true when bit a of `forbidden` is set.
// Positive where the rule fires (up to the comparisons' doubles). std::invalid_argument when
// obs does not have schema.size() values.
double ViolationDepth(const Rule& rule, const Schema& schema, std::span<const double> obs,
                      std::uint32_t forbidden = 0);

// The deadlock semantics "least violated" (--fallback least_violated): of the actions in
// `among`, the one whose deepest forbidding rule among `fired` (indices into `rules`) is
// shallowest: the forbidden action that is nearest to being allowed. Chained atoms read what
// the fired rules forbid. Ties go to `prefer` when it is among them (the brake), else to the
// lowest action index; -1 when `among` is empty. *depth, when given, receives that action's
// depth (-inf for an action no fired rule forbids).
int LeastViolated(const std::vector<Rule>& rules, std::span<const int> fired,
                  const Schema& schema, std::span<const double> obs, std::uint32_t among,
                  int prefer = -1, double* depth = nullptr);

// "slower (severity 1)", "idle, slower (severity 1)": the choice in words.
std::string DescribeChoice(const DeadlockChoice& choice, const Schema& schema);

}  // namespace rbs::rulebase
