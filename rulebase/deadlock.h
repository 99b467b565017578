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

// "slower (severity 1)", "idle, slower (severity 1)": the choice in words.
std::string DescribeChoice(const DeadlockChoice& choice, const Schema& schema);

}  // namespace rbs::rulebase
