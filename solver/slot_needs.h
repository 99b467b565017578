#pragma once
// How many slots of each group a satisfiability query needs (the slot-symmetry argument of
// rule-verification.md 3.3).
//
// A rule's meaning does not depend on slot order, and any slot can be made absent, which
// falsifies every guarded body. So a query that is satisfiable over all N slots of a group is
// satisfiable over its first K slots (the rest absent) as soon as K covers the witnesses of the
// effective existential quantifiers (`exists` asserted positively, `forall` asserted negated),
// and vice versa for K <= N. An existential under a universal needs a witness per universal
// instance: the group is then "unbounded" and gets every slot.
#include <vector>

#include "rulebase/expr.h"
#include "rulebase/schema.h"

namespace rbs::solver {

// Witnesses needed per schema row (index = row; records stay 0).
struct SlotNeeds {
  std::vector<int> count;
  std::vector<bool> unbounded;
  // An effective universal over the row occurs (the condition is then not monotone in the
  // set of present slots: adding a present slot can make it false).
  std::vector<bool> universal;

  // Component-wise sum (both conditions asserted together).
  void Add(const SlotNeeds& other);
  // Component-wise maximum (only one of them needs to hold).
  void Max(const SlotNeeds& other);
  // The slots to encode per row: min(count, slots), every slot when unbounded; records 1.
  std::vector<int> World(const rulebase::Schema& schema) const;
};

// Needs of `condition` asserted positively (positive = true) or negated.
SlotNeeds NeedsOf(const rulebase::Schema& schema, const rulebase::Expr& condition, bool positive);

// The full world: every slot of every row.
std::vector<int> FullWorld(const rulebase::Schema& schema);

// True when the condition reads a feature of a group slot by flat offset (order-dependent),
// which the symmetry argument does not cover.
bool ReadsSlotByOffset(const rulebase::Schema& schema, const rulebase::Expr& condition);

// True when the condition has a product of two feature terms or a power >= 2 of one.
bool IsNonlinear(const rulebase::Expr& e);

}  // namespace rbs::solver
