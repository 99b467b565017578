// Compilation of checked rules into the shared node graph, with static error margins.
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <stdexcept>

#include "rulebase/compiled.h"

#include "rulebase/exact.h"
#include "rulebase/ranges.h"
#include "rulebase/strata.h"

namespace rbs::rulebase {

namespace {


bool IsComparison(Op op) {
  return op == Op::kLt || op == Op::kLe || op == Op::kGt || op == Op::kGe || op == Op::kEq ||
         op == Op::kNe;
}

bool IsCondition(Op op) {
  return IsComparison(op) || op == Op::kBool || op == Op::kBoolFeature ||
         op == Op::kBoolSlotField || op == Op::kAnd || op == Op::kOr || op == Op::kNot ||
         op == Op::kExists || op == Op::kForall;
}

using Bound = ValueBound;  // ranges.h

// Free slot variables of every sub-expression: the fast path needs at most one per node.
bool SingleVariable(const Expr& e, std::uint64_t* vars) {
  std::uint64_t mine = 0;
  if (e.op == Op::kSlotField || e.op == Op::kBoolSlotField) {
    if (e.var >= 64) return false;
    mine = std::uint64_t{1} << e.var;
  }
  for (const ExprPtr& a : e.args) {
    std::uint64_t sub = 0;
    if (!SingleVariable(*a, &sub)) return false;
    mine |= sub;
  }
  if (e.op == Op::kExists || e.op == Op::kForall) mine &= ~(std::uint64_t{1} << e.var);
  *vars = mine;
  return (mine & (mine - 1)) == 0;  // zero or one variable
}

}  // namespace

class ShieldCompiler {
 public:
  ShieldCompiler(CompiledShield* out) : c_(*out), s_(out->schema_) {}

  void Run() {
    Layout();
    for (std::size_t i = 0; i < c_.flat_.size(); ++i) {
      const Rule& r = c_.flat_[i];
      CompiledShield::CompiledRule cr;
      std::uint64_t vars = 0;
      if (SingleVariable(*r.when, &vars)) {
        cr.root = Lower(*r.when, true);
        cr.cost = c_.nodes_[static_cast<std::size_t>(cr.root)].cost;
        FindGuard(&cr);
      } else {
        cr.slow = r.when.get();
        cr.cost = 1 << 20;
        SlowMargins(*r.when);
      }
      c_.compiled_.push_back(cr);
    }
    std::sort(c_.slow_eps_.begin(), c_.slow_eps_.end());
    c_.by_action_.assign(static_cast<std::size_t>(s_.action_count()), {});
    for (std::size_t i = 0; i < c_.rules_.size(); ++i) {
      for (int a : c_.rules_[i].actions) {
        c_.by_action_.at(static_cast<std::size_t>(a)).push_back(static_cast<int>(i));
      }
    }
    for (auto& list : c_.by_action_) {
      std::stable_sort(list.begin(), list.end(), [this](int x, int y) {
        return c_.compiled_[static_cast<std::size_t>(x)].cost <
               c_.compiled_[static_cast<std::size_t>(y)].cost;
      });
    }
    BuildGroups();
    // Scratch: loaded features, then every computed number node's values.
    int next = static_cast<int>(c_.load_from_.size());
    for (CompiledShield::Node& n : c_.nodes_) {
      if (n.condition || n.value_base >= 0) continue;
      n.value_base = next;
      next += n.width;
    }
    c_.value_count_ = next;
    for (const CompiledShield::Node& n : c_.nodes_) {
      CompiledShield::Hot h;
      h.op = n.op;
      h.relax = n.relax;
      h.width = static_cast<std::int16_t>(n.width);
      h.scope = n.scope;
      h.load = n.load;
      h.value_base = n.value_base;
      h.arg_begin = static_cast<int>(c_.hot_args_.size());
      h.arg_count = static_cast<int>(n.args.size());
      h.exponent = n.exponent;
      h.eps = n.eps;
      h.constant = n.constant;
      c_.hot_args_.insert(c_.hot_args_.end(), n.args.begin(), n.args.end());
      c_.hot_.push_back(h);
    }
  }

 private:
  // The loaded buffer: records and scalars one value each, groups field-major (SoA).
  void Layout() {
    const int rows = static_cast<int>(s_.rows().size());
    row_base_.assign(static_cast<std::size_t>(rows), 0);
    c_.present_load_.assign(static_cast<std::size_t>(rows), -1);
    c_.row_slots_.assign(static_cast<std::size_t>(rows), 1);
    for (int r = 0; r < rows; ++r) {
      const RowSpec& row = s_.rows()[static_cast<std::size_t>(r)];
      row_base_[static_cast<std::size_t>(r)] = static_cast<int>(c_.load_from_.size());
      c_.row_slots_[static_cast<std::size_t>(r)] = row.slots;
      for (int f = 0; f < static_cast<int>(row.fields.size()); ++f) {
        for (int k = 0; k < row.slots; ++k) c_.load_from_.push_back(s_.Offset(r, k, f));
      }
      if (row.quantifiable) {
        c_.present_load_[static_cast<std::size_t>(r)] = LoadIndex(r, s_.FieldIndex(r, "present"));
      }
    }
    for (int k = 0; k < static_cast<int>(s_.scalars().size()); ++k) {
      scalar_load_.push_back(static_cast<int>(c_.load_from_.size()));
      c_.load_from_.push_back(s_.ScalarOffset(k));
    }
  }
  int LoadIndex(int row, int field) const {
    return row_base_[static_cast<std::size_t>(row)] +
           field * s_.rows()[static_cast<std::size_t>(row)].slots;
  }
  // Load index of a record field or scalar, from its flat offset.
  int GlobalLoad(int offset) const {
    for (std::size_t i = 0; i < c_.load_from_.size(); ++i) {
      if (c_.load_from_[i] == offset) return static_cast<int>(i);
    }
    throw std::logic_error("compiled shield: feature offset not in the layout");
  }

  Bound FeatureBound(int offset) const {
    const FlatFeature& f = s_.flat().at(static_cast<std::size_t>(offset));
    return {f.lo, f.hi, 0};
  }

  static Bound ConstBound(const Rational& r) { return ConstValueBound(r); }

  // `exact`: for a constant, its exact value (num/den). Two constants with the same double can
  // differ exactly (1e-320 and 0 are both 0.0) and then differ in their error bounds, so the
  // double alone must not merge them (found by compiled_exact_fuzz: `x != 1e-320` merged with a
  // 0 elsewhere got a zero margin and stopped firing at x = 0).
  int Intern(CompiledShield::Node n, const Bound& b, const std::string& exact = "") {
    std::string key(reinterpret_cast<const char*>(&n.op), sizeof n.op);
    key += exact;
    key += '\0';
    auto put = [&key](const void* p, std::size_t size) {
      key.append(reinterpret_cast<const char*>(p), size);
    };
    put(&n.scope, sizeof n.scope);
    const bool relax = IsComparison(n.op) ? n.relax : true;
    put(&relax, sizeof relax);
    put(&n.constant, sizeof n.constant);
    put(&n.load, sizeof n.load);
    put(&n.exponent, sizeof n.exponent);
    for (int a : n.args) put(&a, sizeof a);
    if (auto it = interned_.find(key); it != interned_.end()) return it->second;
    n.cost = 1;
    for (int a : n.args) n.cost += c_.nodes_[static_cast<std::size_t>(a)].cost;
    n.width = n.scope < 0 ? 1 : c_.row_slots_[static_cast<std::size_t>(n.scope)];
    c_.nodes_.push_back(n);
    bounds_.push_back(b);
    const int id = static_cast<int>(c_.nodes_.size()) - 1;
    interned_.emplace(std::move(key), id);
    return id;
  }

  const Bound& BoundOf(int id) const { return bounds_[static_cast<std::size_t>(id)]; }

  int Lower(const Expr& e, bool relax);
  void FindGuard(CompiledShield::CompiledRule* cr) const;
  void BuildGroups();
  Bound NumberBound(Op op, const std::vector<int>& args, int exponent) const;
  Bound SlowBound(const Expr& e);
  void SlowMargins(const Expr& e);

  CompiledShield& c_;
  const Schema& s_;
  std::vector<int> row_base_, scalar_load_;
  std::map<std::string, int> interned_;
  std::vector<Bound> bounds_;
};

static double Margin(const Bound& a, const Bound& b) { return ComparisonMargin(a, b); }

Bound ShieldCompiler::NumberBound(Op op, const std::vector<int>& args, int exponent) const {
  std::vector<Bound> b;
  b.reserve(args.size());
  for (int a : args) b.push_back(BoundOf(a));
  return OpValueBound(op, b, exponent);
}

int ShieldCompiler::Lower(const Expr& e, bool relax) {
  CompiledShield::Node n;
  n.op = e.op;
  n.condition = IsCondition(e.op);
  n.relax = relax;
  switch (e.op) {
    case Op::kConst:
      n.constant = e.value.value;
      return Intern(n, ConstBound(e.value), e.value.num + "/" + e.value.den);
    case Op::kBool:
      n.constant = e.bool_value ? 1 : 0;
      return Intern(n, {});
    case Op::kFeature: case Op::kBoolFeature:
      n.load = GlobalLoad(e.offset);
      n.value_base = n.load;
      return Intern(n, FeatureBound(e.offset));
    case Op::kSlotField: case Op::kBoolSlotField: {
      n.scope = e.row;
      n.load = LoadIndex(e.row, e.field);
      n.value_base = n.load;
      const FieldSpec& f = s_.rows()[static_cast<std::size_t>(e.row)]
                               .fields[static_cast<std::size_t>(e.field)];
      return Intern(n, {f.lo, f.hi, 0});
    }
    case Op::kExists: case Op::kForall: {
      n.args.push_back(Lower(*e.args[0], relax));
      n.load = e.row;  // the quantified row
      // Global, unless the body depends only on an outer variable of another row.
      const int body_scope = c_.nodes_[static_cast<std::size_t>(n.args[0])].scope;
      n.scope = body_scope == e.row ? -1 : body_scope;
      return Intern(n, {});
    }
    case Op::kNot:
      n.args.push_back(Lower(*e.args[0], !relax));
      break;
    default:
      for (const ExprPtr& a : e.args) n.args.push_back(Lower(*a, relax));
      n.exponent = e.exponent;
      break;
  }
  for (int a : n.args) {
    const CompiledShield::Node& an = c_.nodes_[static_cast<std::size_t>(a)];
    if (an.scope >= 0) n.scope = an.scope;
  }
  if (IsComparison(e.op)) {
    n.eps = Margin(BoundOf(n.args[0]), BoundOf(n.args[1]));
    c_.max_margin_ = std::fmax(c_.max_margin_, n.eps);
    return Intern(n, {});
  }
  if (n.condition) return Intern(n, {});
  return Intern(n, NumberBound(e.op, n.args, e.exponent));
}

void ShieldCompiler::FindGuard(CompiledShield::CompiledRule* cr) const {
  const CompiledShield::Node* n = &c_.nodes_[static_cast<std::size_t>(cr->root)];
  int row = -1;
  if (n->op == Op::kExists && n->scope < 0) {
    row = n->load;
    n = &c_.nodes_[static_cast<std::size_t>(n->args[0])];
    if (n->op != Op::kAnd) {  // the whole body is the guard
      cr->guard = c_.nodes_[static_cast<std::size_t>(cr->root)].args[0];
      cr->guard_row = row;
      return;
    }
  } else if (n->op != Op::kAnd) {
    return;
  }
  const int first = n->args[0];
  const int scope = c_.nodes_[static_cast<std::size_t>(first)].scope;
  if (scope >= 0 && scope != row) return;  // depends on a variable not bound here
  cr->guard = first;
  cr->guard_row = scope >= 0 ? row : -1;
}

void ShieldCompiler::BuildGroups() {
  c_.groups_.assign(c_.by_action_.size(), {});
  for (std::size_t a = 0; a < c_.by_action_.size(); ++a) {
    std::vector<CompiledShield::Group>& groups = c_.groups_[a];
    for (int r : c_.by_action_[a]) {
      const CompiledShield::CompiledRule& cr = c_.compiled_[static_cast<std::size_t>(r)];
      auto it = std::find_if(groups.begin(), groups.end(), [&](const CompiledShield::Group& g) {
        return g.guard == cr.guard && g.guard_row == cr.guard_row;
      });
      if (it == groups.end()) {
        groups.push_back({cr.guard, cr.guard_row, {}});
        it = groups.end() - 1;
      }
      it->rules.push_back(r);  // by_action_ is cheapest first, so groups are too
    }
  }
}

// Slow path: bounds computed directly on the tree (no sharing), margins keyed by node.
Bound ShieldCompiler::SlowBound(const Expr& e) {
  switch (e.op) {
    case Op::kConst: return ConstBound(e.value);
    case Op::kFeature: return FeatureBound(e.offset);
    case Op::kSlotField: {
      const FieldSpec& f = s_.rows()[static_cast<std::size_t>(e.row)]
                               .fields[static_cast<std::size_t>(e.field)];
      return {f.lo, f.hi, 0};
    }
    default: break;
  }
  // Reuse NumberBound through temporary bound slots.
  std::vector<int> ids;
  for (const ExprPtr& a : e.args) {
    bounds_.push_back(SlowBound(*a));
    ids.push_back(static_cast<int>(bounds_.size()) - 1);
  }
  const Bound r = NumberBound(e.op, ids, e.exponent);
  bounds_.resize(bounds_.size() - ids.size());
  return r;
}

void ShieldCompiler::SlowMargins(const Expr& e) {
  if (IsComparison(e.op)) {
    const double eps = Margin(SlowBound(*e.args[0]), SlowBound(*e.args[1]));
    c_.slow_eps_.emplace_back(&e, eps);
    c_.max_margin_ = std::fmax(c_.max_margin_, eps);
    return;
  }
  for (const ExprPtr& a : e.args) {
    if (IsCondition(a->op)) SlowMargins(*a);
  }
}

std::shared_ptr<const CompiledShield> CompiledShield::Compile(const Schema& schema,
                                                              std::vector<Rule> rules) {
  // The compiler and the evaluator walk conditions recursively: refuse what ParseRules would.
  for (const Rule& r : rules) {
    if (!r.when) throw std::invalid_argument("CompiledShield::Compile: rule '" + r.name +
                                             "' has no condition");
    const ExprSize size = MeasureExpr(*r.when);
    if (!size.within_limits()) {
      throw std::invalid_argument(
          "CompiledShield::Compile: rule '" + r.name + "' has a condition " +
          (size.depth > kMaxExprDepth ? "nested more than " + std::to_string(kMaxExprDepth) +
                                            " levels deep"
                                      : "of more than " + std::to_string(kMaxExprNodes) +
                                            " nodes") +
          " (the limits of expr.h)");
    }
  }
  std::shared_ptr<CompiledShield> c(new CompiledShield());
  c->schema_ = schema;
  c->rules_ = std::move(rules);
  // Chained rules are compiled in their flattened form (strata.h): the same value on every
  // observation, and the margins of the substituted comparisons flip under `allowed`, so the
  // shield still never forbids less than the stratified semantics.
  c->flat_ = FlattenRules(c->rules_);
  ShieldCompiler(c.get()).Run();
  for (const FlatFeature& f : c->schema_.flat()) {
    c->lo_.push_back(f.lo);
    c->hi_.push_back(f.hi);
  }
  return c;
}

std::uint32_t AllForbidden(const Schema& schema) {
  const int n = schema.action_count();
  return n >= 32 ? ~0u : (1u << n) - 1u;
}

std::string BadFeature::Describe(const Schema& schema) const {
  if (valid()) return "";
  if (feature < 0) return "domain invariant broken: " + invariant;
  const FlatFeature& f = schema.flat().at(static_cast<std::size_t>(feature));
  auto num = [](double x) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.17g", x);
    return std::string(buf);
  };
  return "feature '" + f.name + "' is " + num(value) + ", outside its range [" + num(f.lo) +
         ", " + num(f.hi) + "]";
}

int CompiledShield::slow_rule_count() const {
  int n = 0;
  for (const CompiledRule& r : compiled_) n += r.slow != nullptr;
  return n;
}

// ---------------------------------------------------------------------------------------------

ShieldHolder::ShieldHolder(std::shared_ptr<const CompiledShield> initial)
    : current_(std::move(initial)) {}

void ShieldHolder::Publish(std::shared_ptr<const CompiledShield> next) {
  current_.store(std::move(next), std::memory_order_release);
  generation_.fetch_add(1, std::memory_order_acq_rel);
}

std::shared_ptr<const CompiledShield> ShieldHolder::Current() const {
  return current_.load(std::memory_order_acquire);
}

bool ShieldHolder::Refresh(ShieldEvaluator* eval, std::uint64_t* seen_generation) const {
  const std::uint64_t g = generation();
  if (g == *seen_generation) return false;
  std::shared_ptr<const CompiledShield> cur = Current();
  *seen_generation = g;
  if (cur == eval->shield()) return false;
  eval->Reset(std::move(cur));
  return true;
}

}  // namespace rbs::rulebase
