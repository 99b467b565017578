#pragma once
// Stratified rule chaining (rules.md section 1.1): a rule's condition may test `forbidden(a)` or
// `allowed(a)`, whether the other rules of the set forbid action `a` in the same observation.
//
//   std::string cycle;
//   std::optional<Strata> strata = Stratify(rules, &cycle);   // nullopt: a cycle, named
//   std::vector<Rule> flat = FlattenRules(rules);             // same meaning, no kForbidden
//
// Meaning. Rule R depends on rule S when S forbids an action that R tests. A set is stratified
// when this relation has no cycle; R's stratum is 0 when it tests nothing, else one more than
// the highest stratum of the rules it depends on. Evaluation goes stratum by stratum, and
// `forbidden(a)` in stratum k sees the decision of the strata below it, which is final: every
// rule forbidding `a` sits below k. This is the standard model of a stratified logic program.
//
// Flattening. The value of `forbidden(a)` in a set is the disjunction of the conditions of the
// set's rules that forbid `a` (`false` when none does). Substituting it, recursively, gives an
// unchained condition with the same value on every observation. Every consumer that looks at
// one rule at a time (the verifier, the false-positive scan, the compiled shield, the search)
// works on flattened rules, so it keeps its exact semantics, its margins and its proofs without
// knowing about chaining; the compiled shield flattens the set it is given. Substituted
// conditions get fresh slot-variable ids, so `var_count` grows. Under `not` (as in `allowed`)
// the substituted comparisons flip direction, which is what keeps the compiled shield's
// "never forbids less than the exact semantics" for chained rules too.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "rulebase/expr.h"
#include "rulebase/schema.h"

namespace rbs::rulebase {

struct Strata {
  std::vector<int> stratum;             // per rule of the set, in the set's order
  std::vector<std::vector<int>> order;  // order[k]: the rule indices of stratum k, ascending
};

// The strata of `rules` (names unique). On a cycle: nullopt, and `*cycle` (when given) names
// it as `r1 -> r2 -> r1` with the action each step goes through, e.g.
// "lane.a (tests lane_left) -> lane.b (forbids lane_left, tests faster) -> lane.a".
std::optional<Strata> Stratify(const std::vector<Rule>& rules, std::string* cycle = nullptr,
                               const Schema* schema = nullptr);

// The indices of the rules on the first cycle found (empty when stratified).
std::vector<int> FindCycle(const std::vector<Rule>& rules);

// The rules of `rules` with every `forbidden(a)` replaced by the conditions of the set's rules
// forbidding `a`, recursively; `tests` becomes 0 and `var_count` counts the fresh variables.
// Names, actions, docs and canonical texts are kept. Throws std::invalid_argument on a cycle or
// when a flattened condition exceeds kMaxExprDepth or kMaxExprNodes (expr.h); the message names
// the rule.
std::vector<Rule> FlattenRules(const std::vector<Rule>& rules);

// `candidate` flattened within `base` plus itself (a base rule of the same name is replaced by
// the candidate). Throws as FlattenRules does.
Rule FlattenAgainst(const Rule& candidate, const std::vector<Rule>& base);

// True when some rule of `rules` tests an action in `actions` (bit mask).
bool AnyTests(const std::vector<Rule>& rules, std::uint32_t actions);

// The actions of `rule` as a bit mask.
std::uint32_t ActionMask(const Rule& rule);

}  // namespace rbs::rulebase
