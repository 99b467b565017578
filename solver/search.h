#pragma once
// A cheap search for concrete states before the solver is asked (issue 15).
//
// Most questions the verifier asks have a concrete state as their answer: a state where a rule
// fires (not vacuous), where it does not (not a tautology), where it fires and no active rule
// forbids its action (not redundant), where every action is forbidden (a deadlock). Such a
// state is found in milliseconds by a stochastic local search over real observations, and once
// found, the answer is definite: every hit is confirmed with exact arithmetic
// (rulebase::EvaluateConditionExact) and lies in the schema's domain, invariants included
// (rulebase::CheckObservation). Only when the search finds nothing does the verifier ask Z3,
// which then has to prove that no such state exists. A search that finds nothing proves
// nothing.
//
// The search maximises a robustness score: every comparison `a < b` scores b - a, `and` the
// minimum, `or` the maximum, `not` the negation, `exists` the maximum over the present slots
// (the quantitative semantics of signal temporal logic, without time). States are sampled and
// mutated inside the domain: ranges, bool features 0 or 1, and the schema's invariants (unit
// heading pairs, perception discs, absent slots all zero, one-hot groups) hold by construction.
// Deterministic for a seed.
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "rulebase/expr.h"
#include "rulebase/schema.h"

namespace rbs::solver {

// A rule's condition that must hold (holds = true) or must not hold in the state.
struct Literal {
  const rulebase::Rule* rule = nullptr;
  bool holds = true;
};

// A disjunction of literals; a goal is a conjunction of clauses.
using Clause = std::vector<Literal>;

struct SearchOptions {
  std::uint64_t seed = 1;
  int restarts = 6;  // independent climbs
  int samples = 48;  // random states per restart; the best one is climbed from
  int steps = 600;   // mutation steps per climb
  // A climb gives up after this many steps without a better score.
  int patience = 250;
};

// What the search did (for reports and benchmarks).
struct SearchStats {
  int evaluations = 0;    // states scored
  int confirmations = 0;  // exact confirmations run (a failed one is a rounding near a boundary)
  double ms = 0.0;
};

// A state of the schema's domain where every clause of `goal` holds, confirmed exactly, or
// nullopt when none was found within the budget. `starts`: observations to climb from first
// (logged states, an incident; each schema.size() doubles; states outside the domain are
// skipped). The state's present slots come first (it satisfies present_first invariants).
std::optional<std::vector<double>> SearchState(const rulebase::Schema& schema,
                                               const std::vector<Clause>& goal,
                                               const SearchOptions& options = {},
                                               std::span<const std::vector<double>> starts = {},
                                               SearchStats* stats = nullptr);

// Moves the present slots of every group first, keeping their order (the present_first
// invariant). Rules that do not read slots by position mean the same on the result.
void CompactSlots(const rulebase::Schema& schema, std::vector<double>& observation);

// The robustness of `rule`'s condition on `observation` (> 0: it holds, in doubles). Exposed
// for tests and for ranking false positives (the larger, the deeper inside the rule).
double Robustness(const rulebase::Schema& schema, const rulebase::Rule& rule,
                  std::span<const double> observation);

}  // namespace rbs::solver
