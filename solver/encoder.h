#pragma once
// Exact Z3 encoding of checked rule conditions (internal to solver/; includes z3++.h).
//
// Every feature of the flat observation is one Real constant named "f<offset>"; a world says how
// many slots of each group a formula ranges over (a prefix of the schema's slots), so the
// symmetry-reduced and the full encoding share variables. Constants are exact rationals from
// the rule's decimal strings; abs/min/max are if-then-else; a bool feature is true iff its
// value > 1/2, and the domain restricts bool features to {0, 1}.
#include <z3++.h>

#include <map>
#include <span>
#include <string>
#include <vector>

#include "rulebase/expr.h"
#include "rulebase/schema.h"

namespace rbs::solver {

// The exact rational value of a double, as a Z3 numeral string "p/q" or "p".
std::string ExactDecimal(double v);

class Encoder {
 public:
  Encoder(z3::context& ctx, const rulebase::Schema& schema);

  // The variable of flat feature `offset`.
  z3::expr Var(int offset);
  // The domain of every feature of the schema (all slots): ranges, bools 0 or 1, and the
  // schema's invariants except present_first (slot order; see SlotOrder).
  z3::expr Domain();
  // The domain for a query over `world` (slots per row): as Domain() on the slots of the world,
  // and every slot beyond it absent (all its features 0), which is what a witness reports.
  // `linear_only`: without the quadratic invariants (unit, disc), for abstracted formulas.
  z3::expr Domain(const std::vector<int>& world, bool linear_only = false);
  // The present_first invariants over `world`: present slots come first. Needed only when a
  // rule reads slots by position; order-independent queries reason modulo slot order and their
  // witnesses are compacted instead.
  z3::expr SlotOrder(const std::vector<int>& world);
  // The domain of one feature.
  z3::expr DomainOf(int offset);

  // `condition` over `world` (slots per row; see slot_needs.h).
  z3::expr Condition(const rulebase::Expr& condition, const std::vector<int>& world);
  // The same over the slots [begin[r], begin[r] + world[r]) of each row r.
  z3::expr Condition(const rulebase::Expr& condition, const std::vector<int>& world,
                     const std::vector<int>& begin);

  // `condition` evaluated on a ground observation (every double exact); true or false.
  bool EvaluateGround(const rulebase::Expr& condition, std::span<const double> observation);
  // The same with the observation's exact values already built (one numeral per feature).
  bool EvaluateGround(const rulebase::Expr& condition, const std::vector<z3::expr>& values);

  // Abstraction of bilinear feature products (an over-approximation, for proofs): while on,
  // every product of two features (`v.x * ego.cos_h`, `x * x`) is encoded as one fresh real per
  // distinct pair, bounded by the interval of the product over the ranges. Every real state
  // maps to a model of the abstracted formula, so "unsat" of the abstraction proves "unsat" of
  // the exact formula; "sat" proves nothing. The products become linear terms, which Z3's
  // arithmetic decides far faster than the bilinear originals.
  void SetAbstractProducts(bool on) { abstract_ = on; }
  // The bounds of every abstracted product created so far.
  z3::expr AbstractionBounds();

  // The flat offset of the `present` field of slot `slot` in row `row`.
  int PresentOffset(int row, int slot) const;

  const rulebase::Schema& schema() const { return schema_; }

 private:
  z3::expr Cond(const rulebase::Expr& e, std::vector<int>& env);
  z3::expr Invariant(const rulebase::Invariant& inv, const std::vector<int>& world);
  z3::expr PresentAt(int row, int slot);
  z3::expr Num(const rulebase::Expr& e, std::vector<int>& env);
  z3::expr Leaf(int offset);
  z3::expr Rat(const rulebase::Rational& r);
  z3::expr Cmp(const rulebase::Expr& e, std::vector<int>& env);
  // The flat offset of a feature leaf (kFeature, kSlotField) under `env`, or -1.
  int LeafOffset(const rulebase::Expr& e, const std::vector<int>& env) const;
  z3::expr Product(int a, int b);

  z3::context& ctx_;
  const rulebase::Schema& schema_;
  std::vector<z3::expr> vars_;
  std::vector<int> present_field_;  // per row: index of the `present` field, -1 if none
  const std::vector<int>* world_ = nullptr;
  const std::vector<int>* begin_ = nullptr;        // first slot per row; nullptr = slot 0
  const std::vector<z3::expr>* ground_ = nullptr;  // when set, Leaf() returns these values
  bool abstract_ = false;
  std::map<std::pair<int, int>, z3::expr> products_;  // (offset, offset) -> fresh real
  std::vector<z3::expr> product_bounds_;
};

}  // namespace rbs::solver
