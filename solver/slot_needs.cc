#include "solver/slot_needs.h"

#include <algorithm>

namespace rbs::solver {

using rulebase::Expr;
using rulebase::Op;

namespace {

SlotNeeds Empty(const rulebase::Schema& schema) {
  SlotNeeds n;
  n.count.assign(schema.rows().size(), 0);
  n.unbounded.assign(schema.rows().size(), false);
  n.universal.assign(schema.rows().size(), false);
  return n;
}

void Walk(const rulebase::Schema& schema, const Expr& e, bool positive, bool under_universal,
          SlotNeeds* out) {
  switch (e.op) {
    case Op::kNot:
      Walk(schema, *e.args[0], !positive, under_universal, out);
      return;
    case Op::kAnd:
    case Op::kOr: {
      // A conjunction needs the sum of its parts' witnesses, a disjunction only the largest.
      const bool sum = (e.op == Op::kAnd) == positive;
      SlotNeeds acc = Empty(schema);
      for (const auto& a : e.args) {
        SlotNeeds part = Empty(schema);
        Walk(schema, *a, positive, under_universal, &part);
        if (sum)
          acc.Add(part);
        else
          acc.Max(part);
      }
      out->Add(acc);
      return;
    }
    case Op::kExists:
    case Op::kForall: {
      const bool existential = (e.op == Op::kExists) == positive;
      if (existential) {
        if (under_universal) {
          out->unbounded[e.row] = true;
        } else {
          out->count[e.row] += 1;
        }
        Walk(schema, *e.args[0], positive, under_universal, out);
      } else {
        out->universal[e.row] = true;
        Walk(schema, *e.args[0], positive, true, out);
      }
      return;
    }
    default:
      return;  // atoms: comparisons, bool features, literals
  }
}

bool ContainsFeature(const Expr& e) {
  if (e.op == Op::kFeature || e.op == Op::kSlotField) return true;
  return std::any_of(e.args.begin(), e.args.end(),
                     [](const rulebase::ExprPtr& a) { return ContainsFeature(*a); });
}

}  // namespace

void SlotNeeds::Add(const SlotNeeds& other) {
  for (size_t i = 0; i < count.size(); ++i) {
    count[i] += other.count[i];
    unbounded[i] = unbounded[i] || other.unbounded[i];
    universal[i] = universal[i] || other.universal[i];
  }
}

void SlotNeeds::Max(const SlotNeeds& other) {
  for (size_t i = 0; i < count.size(); ++i) {
    count[i] = std::max(count[i], other.count[i]);
    unbounded[i] = unbounded[i] || other.unbounded[i];
    universal[i] = universal[i] || other.universal[i];
  }
}

std::vector<int> SlotNeeds::World(const rulebase::Schema& schema) const {
  std::vector<int> w(schema.rows().size(), 1);
  for (size_t r = 0; r < schema.rows().size(); ++r) {
    const auto& row = schema.rows()[r];
    if (!row.quantifiable) continue;
    w[r] = unbounded[r] ? row.slots : std::min(count[r], row.slots);
  }
  return w;
}

SlotNeeds NeedsOf(const rulebase::Schema& schema, const Expr& condition, bool positive) {
  SlotNeeds n = Empty(schema);
  Walk(schema, condition, positive, false, &n);
  return n;
}

std::vector<int> FullWorld(const rulebase::Schema& schema) {
  std::vector<int> w;
  for (const auto& row : schema.rows()) w.push_back(row.slots);
  return w;
}

bool ReadsSlotByOffset(const rulebase::Schema& schema, const Expr& e) {
  if (e.op == Op::kFeature || e.op == Op::kBoolFeature) {
    for (size_t r = 0; r < schema.rows().size(); ++r) {
      const auto& row = schema.rows()[r];
      if (!row.quantifiable) continue;
      const int begin = schema.Offset(static_cast<int>(r), 0, 0);
      const int end = begin + row.slots * static_cast<int>(row.fields.size());
      if (e.offset >= begin && e.offset < end) return true;
    }
  }
  return std::any_of(e.args.begin(), e.args.end(),
                     [&](const rulebase::ExprPtr& a) { return ReadsSlotByOffset(schema, *a); });
}

bool IsNonlinear(const Expr& e) {
  if (e.op == Op::kMul) {
    int with_features = 0;
    for (const auto& a : e.args) with_features += ContainsFeature(*a) ? 1 : 0;
    if (with_features >= 2) return true;
  }
  if (e.op == Op::kPow && e.exponent >= 2 && ContainsFeature(*e.args[0])) return true;
  return std::any_of(e.args.begin(), e.args.end(),
                     [](const rulebase::ExprPtr& a) { return IsNonlinear(*a); });
}

}  // namespace rbs::solver
