// Name and type checking of a parsed rule file against a schema; produces expr.h Rules.
#include <algorithm>
#include <map>
#include <set>

#include "rulebase/exact.h"
#include "rulebase/printer.h"
#include "rulebase/rules.h"

namespace rbs::rulebase {

int EditDistance(const std::string& a, const std::string& b) {
  std::vector<int> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = static_cast<int>(j);
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = static_cast<int>(i);
    for (std::size_t j = 1; j <= b.size(); ++j) {
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] != b[j - 1])});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string RuleParseResult::ErrorText() const {
  std::string out;
  for (const Diagnostic& d : diagnostics) out += d.ToString() + "\n";
  return out;
}

namespace {

// " (did you mean 'x'?)" for the closest candidate, or "" when none is close.
std::string Suggest(const std::string& name, const std::vector<std::string>& candidates) {
  std::string best;
  int best_d = 1 << 30;
  for (const std::string& c : candidates) {
    const int d = EditDistance(name, c);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  const int limit = std::max(1, static_cast<int>(std::min(name.size(), best.size())) / 3);
  if (best.empty() || best_d > std::min(limit, 3)) return "";
  return " (did you mean '" + best + "'?)";
}

std::string JoinNames(const std::vector<std::string>& v) {
  std::string out;
  for (std::size_t i = 0; i < v.size(); ++i) out += (i > 0 ? ", " : "") + v[i];
  return out;
}

struct Binding {
  std::string name;
  bool slot = false;
  ExprPtr number;  // number parameter value
  int var = -1;    // slot variable id
  int row = -1;    // slot variable row
};

struct Failed {};  // thrown to unwind after a diagnostic was recorded

class Checker {
 public:
  Checker(const SynFile& file, const Schema& schema, std::vector<Diagnostic>* diags)
      : file_(file), schema_(schema), diags_(diags) {}

  std::vector<Rule> Run() {
    DeclareNames();
    std::vector<Rule> rules;
    std::map<std::string, SourceLoc> rule_names;
    for (const SynRule& r : file_.rules) {
      if (auto [it, fresh] = rule_names.emplace(r.name, r.loc); !fresh) {
        Error(r.loc, "duplicate rule name '" + r.name + "' (first defined at line " +
                         std::to_string(it->second.line) + ")");
        continue;
      }
      try {
        rules.push_back(CheckRule(r));
      } catch (const Failed&) {
      }
    }
    // Constants and defs no rule uses are still checked.
    for (const SynConst& c : file_.consts) {
      try {
        ConstValue(c.name, c.loc);
      } catch (const Failed&) {
      }
    }
    return rules;
  }

 private:
  void Error(SourceLoc loc, const std::string& message) {
    for (const Diagnostic& d : *diags_) {
      if (d.loc.line == loc.line && d.loc.col == loc.col && d.message == message) return;
    }
    diags_->push_back({file_.file_name, loc, message});
  }
  [[noreturn]] void Fail(SourceLoc loc, const std::string& message) {
    Error(loc, message);
    throw Failed{};
  }

  bool IsBuiltin(const std::string& n) const { return n == "abs" || n == "min" || n == "max"; }

  void DeclareNames() {
    for (const auto& [kind, index] : file_.order) {
      const auto i = static_cast<std::size_t>(index);
      const std::string& name = kind == 0 ? file_.consts[i].name : kind == 1 ? file_.defs[i].name
                                                                             : std::string();
      if (kind == 2) continue;
      const SourceLoc loc = kind == 0 ? file_.consts[i].loc : file_.defs[i].loc;
      std::string clash;
      if (consts_.count(name) || defs_.count(name)) clash = "a constant or def of that name";
      if (IsBuiltin(name)) clash = "the built-in '" + name + "'";
      if (schema_.ScalarIndex(name) >= 0) clash = "the feature '" + name + "'";
      if (schema_.RowIndex(name) >= 0) clash = "the row '" + name + "'";
      if (!clash.empty()) {
        Error(loc, "duplicate name '" + name + "': it is already " + clash);
        continue;
      }
      if (kind == 0) consts_[name] = index;
      if (kind == 1) {
        defs_[name] = index;
        const SynDef& d = file_.defs[i];
        for (std::size_t p = 0; p < d.params.size(); ++p) {
          for (std::size_t q = 0; q < p; ++q) {
            if (d.params[p] == d.params[q]) {
              Error(d.loc, "duplicate parameter '" + d.params[p] + "' in def '" + d.name + "'");
            }
          }
        }
      }
    }
  }

  // --- def parameter kinds: slot variable if used as p.feature or passed to a slot param ---
  bool ParamIsSlot(const SynDef& d, std::size_t p, std::set<std::string>* visiting) {
    return UsesAsSlot(*d.body, d.params[p], visiting);
  }
  bool UsesAsSlot(const SynExpr& e, const std::string& p, std::set<std::string>* visiting) {
    if (e.kind == SynKind::kField && e.text == p) return true;
    if (e.kind == SynKind::kQuant && e.var == p) return false;  // shadowed
    if (e.kind == SynKind::kCall && defs_.count(e.text) && !visiting->count(e.text)) {
      const SynDef& callee = file_.defs[static_cast<std::size_t>(defs_.at(e.text))];
      visiting->insert(e.text);
      for (std::size_t i = 0; i < e.args.size() && i < callee.params.size(); ++i) {
        if (e.args[i]->kind == SynKind::kName && e.args[i]->text == p &&
            ParamIsSlot(callee, i, visiting)) {
          visiting->erase(e.text);
          return true;
        }
      }
      visiting->erase(e.text);
    }
    for (const SynPtr& a : e.args) {
      if (UsesAsSlot(*a, p, visiting)) return true;
    }
    return false;
  }
  bool IsSlotParam(const SynDef& d, std::size_t p) {
    std::set<std::string> visiting{d.name};
    return ParamIsSlot(d, p, &visiting);
  }

  // --- constants ---
  ExprPtr ConstValue(const std::string& name, SourceLoc use) {
    const SynConst& c = file_.consts[static_cast<std::size_t>(consts_.at(name))];
    if (auto it = const_values_.find(name); it != const_values_.end()) return it->second;
    if (std::find(const_stack_.begin(), const_stack_.end(), name) != const_stack_.end()) {
      Fail(use, "recursion: constant '" + name + "' is defined in terms of itself");
    }
    const_stack_.push_back(name);
    std::vector<Binding> empty;
    in_const_ = true;
    ExprPtr v;
    try {
      v = Check(*c.value, empty);
    } catch (const Failed&) {
      in_const_ = false;
      const_stack_.pop_back();
      throw;
    }
    in_const_ = false;
    const_stack_.pop_back();
    if (v->type != ExprType::kNumber || v->op != Op::kConst) {
      Fail(c.value->loc, "constant '" + name + "' must be a constant number expression");
    }
    const_values_[name] = v;
    return v;
  }

  // --- expression building with folding ---
  static ExprPtr MakeConst(const BigRational& r) {
    auto e = std::make_shared<Expr>();
    e->op = Op::kConst;
    e->type = ExprType::kNumber;
    e->value = r.ToRational();
    return e;
  }
  static ExprPtr MakeNode(Op op, ExprType type, std::vector<ExprPtr> args) {
    auto e = std::make_shared<Expr>();
    e->op = op;
    e->type = type;
    e->args = std::move(args);
    return e;
  }
  static bool AllConst(const std::vector<ExprPtr>& args) {
    for (const ExprPtr& a : args) {
      if (a->op != Op::kConst) return false;
    }
    return true;
  }
  static BigRational R(const ExprPtr& e) { return BigRational::FromRational(e->value); }

  // Folds a numeric node whose arguments are all constants.
  static ExprPtr Fold(Op op, std::vector<ExprPtr> args, int exponent = 0) {
    if (!AllConst(args)) {
      ExprPtr n = MakeNode(op, ExprType::kNumber, std::move(args));
      const_cast<Expr&>(*n).exponent = exponent;
      return n;
    }
    BigRational v;
    switch (op) {
      case Op::kNeg: v = -R(args[0]); break;
      case Op::kAdd: v = R(args[0]) + R(args[1]); break;
      case Op::kSub: v = R(args[0]) - R(args[1]); break;
      case Op::kMul: v = R(args[0]) * R(args[1]); break;
      case Op::kDiv: v = R(args[0]) / R(args[1]); break;
      case Op::kPow: {
        v = BigRational(BigInt(1), BigInt(1));
        for (int k = 0; k < exponent; ++k) v = v * R(args[0]);
        break;
      }
      case Op::kAbs: v = R(args[0]).Sign() < 0 ? -R(args[0]) : R(args[0]); break;
      case Op::kMin: case Op::kMax: {
        v = R(args[0]);
        for (std::size_t i = 1; i < args.size(); ++i) {
          const BigRational x = R(args[i]);
          if ((op == Op::kMin) == (Compare(x, v) < 0)) v = x;
        }
        break;
      }
      default: break;
    }
    return MakeConst(v);
  }

  ExprPtr Want(const SynExpr& e, std::vector<Binding>& env, ExprType type,
               const std::string& context) {
    ExprPtr x = Check(e, env);
    if (x->type != type) {
      Fail(e.loc, "type mismatch: " + context + " needs " +
                      (type == ExprType::kNumber ? "a number" : "a condition") + ", but '" +
                      PrintSynExpr(e) + "' is " +
                      (x->type == ExprType::kNumber ? "a number" : "a condition"));
    }
    return x;
  }

  const Binding* Lookup(const std::vector<Binding>& env, const std::string& name) const {
    for (auto it = env.rbegin(); it != env.rend(); ++it) {
      if (it->name == name) return &*it;
    }
    return nullptr;
  }

  std::vector<std::string> NameCandidates(const std::vector<Binding>& env) const {
    std::vector<std::string> c;
    for (const Binding& b : env) c.push_back(b.name);
    for (const auto& [n, i] : consts_) c.push_back(n);
    for (const auto& [n, i] : defs_) c.push_back(n);
    for (const FieldSpec& f : schema_.scalars()) c.push_back(f.name);
    for (const RowSpec& r : schema_.rows()) c.push_back(r.name);
    return c;
  }

  ExprPtr Check(const SynExpr& e, std::vector<Binding>& env);
  ExprPtr CheckName(const SynExpr& e, std::vector<Binding>& env);
  ExprPtr CheckField(const SynExpr& e, std::vector<Binding>& env);
  ExprPtr CheckCall(const SynExpr& e, std::vector<Binding>& env);
  ExprPtr CheckBinary(const SynExpr& e, std::vector<Binding>& env);
  ExprPtr CheckQuant(const SynExpr& e, std::vector<Binding>& env);
  ExprPtr InlineDef(const SynExpr& call, const SynDef& d, std::vector<Binding>& env);
  Rule CheckRule(const SynRule& r);

  const SynFile& file_;
  const Schema& schema_;
  std::vector<Diagnostic>* diags_;
  std::map<std::string, int> consts_, defs_;
  std::map<std::string, ExprPtr> const_values_;
  std::vector<std::string> const_stack_, def_stack_;
  bool in_const_ = false;
  int next_var_ = 0;
};

ExprPtr Checker::Check(const SynExpr& e, std::vector<Binding>& env) {
  switch (e.kind) {
    case SynKind::kNumber: {
      std::optional<BigRational> v = BigRational::FromDecimal(e.text);
      if (!v) Fail(e.loc, "malformed number '" + e.text + "'");
      return MakeConst(*v);
    }
    case SynKind::kBool: {
      ExprPtr b = MakeNode(Op::kBool, ExprType::kCondition, {});
      const_cast<Expr&>(*b).bool_value = e.text == "true";
      return b;
    }
    case SynKind::kName: return CheckName(e, env);
    case SynKind::kField: return CheckField(e, env);
    case SynKind::kCall: return CheckCall(e, env);
    case SynKind::kNeg: return Fold(Op::kNeg, {Want(*e.args[0], env, ExprType::kNumber, "'-'")});
    case SynKind::kPow:
      return Fold(Op::kPow, {Want(*e.args[0], env, ExprType::kNumber, "'^'")}, e.exponent);
    case SynKind::kNot:
      return MakeNode(Op::kNot, ExprType::kCondition,
                      {Want(*e.args[0], env, ExprType::kCondition, "'not'")});
    case SynKind::kAnd: case SynKind::kOr: {
      std::vector<ExprPtr> args;
      for (const SynPtr& a : e.args) {
        args.push_back(Want(*a, env, ExprType::kCondition, "'" + e.text + "'"));
      }
      return MakeNode(e.kind == SynKind::kAnd ? Op::kAnd : Op::kOr, ExprType::kCondition, args);
    }
    case SynKind::kBinary: return CheckBinary(e, env);
    case SynKind::kQuant: return CheckQuant(e, env);
  }
  Fail(e.loc, "internal: unknown syntax node");
}

ExprPtr Checker::CheckName(const SynExpr& e, std::vector<Binding>& env) {
  if (const Binding* b = Lookup(env, e.text)) {
    if (b->slot) {
      Fail(e.loc, "type mismatch: slot variable '" + e.text +
                      "' is not a number; use one of its features, e.g. '" + e.text + "." +
                      schema_.rows()[static_cast<std::size_t>(b->row)].fields.back().name + "'");
    }
    return b->number;
  }
  if (consts_.count(e.text)) return ConstValue(e.text, e.loc);
  if (defs_.count(e.text)) {
    const SynDef& d = file_.defs[static_cast<std::size_t>(defs_.at(e.text))];
    if (!d.params.empty()) {
      Fail(e.loc, "arity: '" + e.text + "' takes " + std::to_string(d.params.size()) +
                      " argument" + (d.params.size() == 1 ? "" : "s") + ", write '" + e.text +
                      "(...)'");
    }
    return InlineDef(e, d, env);
  }
  if (in_const_ && (schema_.ScalarIndex(e.text) >= 0)) {
    Fail(e.loc, "a constant cannot use the feature '" + e.text + "' (constants are numbers)");
  }
  if (const int s = schema_.ScalarIndex(e.text); s >= 0) {
    const FieldSpec& f = schema_.scalars()[static_cast<std::size_t>(s)];
    const bool is_bool = f.type == FeatureType::kBool;
    ExprPtr n = MakeNode(is_bool ? Op::kBoolFeature : Op::kFeature,
                         is_bool ? ExprType::kCondition : ExprType::kNumber, {});
    const_cast<Expr&>(*n).offset = schema_.ScalarOffset(s);
    return n;
  }
  if (const int r = schema_.RowIndex(e.text); r >= 0) {
    const RowSpec& row = schema_.rows()[static_cast<std::size_t>(r)];
    Fail(e.loc, "'" + e.text + "' is a " + (row.quantifiable ? "group" : "record") +
                    ", not a number; use one of its features, e.g. '" +
                    (row.quantifiable ? "v" : e.text) + "." + row.fields.back().name + "'");
  }
  if (IsBuiltin(e.text)) Fail(e.loc, "arity: '" + e.text + "' needs arguments");
  Fail(e.loc, "unknown name '" + e.text + "'" + Suggest(e.text, NameCandidates(env)));
}

ExprPtr Checker::CheckField(const SynExpr& e, std::vector<Binding>& env) {
  auto field_names = [&](int row) {
    std::vector<std::string> names;
    for (const FieldSpec& f : schema_.rows()[static_cast<std::size_t>(row)].fields) {
      names.push_back(f.name);
    }
    return names;
  };
  auto unknown_field = [&](int row, const std::string& owner) {
    const std::vector<std::string> names = field_names(row);
    std::string hint = Suggest(e.field, names);
    if (hint.empty()) hint = " (" + owner + " has: " + JoinNames(names) + ")";
    Fail(e.field_loc, "unknown feature '" + e.text + "." + e.field + "'" + hint);
  };
  auto make = [&](int row, int field, bool slot, int var) {
    const FieldSpec& f = schema_.rows()[static_cast<std::size_t>(row)]
                             .fields[static_cast<std::size_t>(field)];
    const bool is_bool = f.type == FeatureType::kBool;
    Op op = slot ? (is_bool ? Op::kBoolSlotField : Op::kSlotField)
                 : (is_bool ? Op::kBoolFeature : Op::kFeature);
    ExprPtr n = MakeNode(op, is_bool ? ExprType::kCondition : ExprType::kNumber, {});
    Expr& m = const_cast<Expr&>(*n);
    if (slot) {
      m.var = var;
      m.row = row;
      m.field = field;
    } else {
      m.offset = schema_.Offset(row, 0, field);
    }
    return n;
  };
  if (const Binding* b = Lookup(env, e.text)) {
    if (!b->slot) {
      Fail(e.loc, "type mismatch: '" + e.text + "' is a number parameter, not a slot variable, "
                  "so '" + e.text + "." + e.field + "' is not a feature");
    }
    const int f = schema_.FieldIndex(b->row, e.field);
    if (f < 0) unknown_field(b->row, "'" + e.text + "' in " +
                                         schema_.rows()[static_cast<std::size_t>(b->row)].name);
    return make(b->row, f, true, b->var);
  }
  const int r = schema_.RowIndex(e.text);
  if (in_const_) Fail(e.loc, "a constant cannot use the feature '" + e.text + "." + e.field + "'");
  if (r >= 0 && !schema_.rows()[static_cast<std::size_t>(r)].quantifiable) {
    const int f = schema_.FieldIndex(r, e.field);
    if (f < 0) unknown_field(r, e.text);
    return make(r, f, false, -1);
  }
  if (r >= 0) {
    Fail(e.loc, "'" + e.text + "' is a group: bind a slot first, as in 'exists v in " + e.text +
                    ": v." + e.field + " ...'");
  }
  std::vector<std::string> candidates;
  for (const Binding& b : env) {
    if (b.slot) candidates.push_back(b.name);
  }
  for (const RowSpec& row : schema_.rows()) {
    if (!row.quantifiable) candidates.push_back(row.name);
  }
  Fail(e.loc, "unknown variable or record '" + e.text + "' in '" + e.text + "." + e.field + "'" +
                  Suggest(e.text, candidates));
}

ExprPtr Checker::CheckCall(const SynExpr& e, std::vector<Binding>& env) {
  if (IsBuiltin(e.text)) {
    const bool is_abs = e.text == "abs";
    if (is_abs ? e.args.size() != 1 : e.args.size() < 2) {
      Fail(e.loc, "arity: '" + e.text + "' takes " + (is_abs ? "1 argument" : "2 or more "
                  "arguments") + ", got " + std::to_string(e.args.size()));
    }
    std::vector<ExprPtr> args;
    for (const SynPtr& a : e.args) {
      args.push_back(Want(*a, env, ExprType::kNumber, "'" + e.text + "'"));
    }
    return Fold(is_abs ? Op::kAbs : e.text == "min" ? Op::kMin : Op::kMax, args);
  }
  if (!defs_.count(e.text)) {
    std::vector<std::string> candidates{"abs", "min", "max"};
    for (const auto& [n, i] : defs_) candidates.push_back(n);
    Fail(e.loc, "unknown function '" + e.text + "'" + Suggest(e.text, candidates));
  }
  const SynDef& d = file_.defs[static_cast<std::size_t>(defs_.at(e.text))];
  if (e.args.size() != d.params.size()) {
    Fail(e.loc, "arity: '" + e.text + "' takes " + std::to_string(d.params.size()) +
                    " argument" + (d.params.size() == 1 ? "" : "s") + ", got " +
                    std::to_string(e.args.size()));
  }
  return InlineDef(e, d, env);
}

ExprPtr Checker::InlineDef(const SynExpr& call, const SynDef& d, std::vector<Binding>& env) {
  if (std::find(def_stack_.begin(), def_stack_.end(), d.name) != def_stack_.end()) {
    std::string chain;
    for (auto it = std::find(def_stack_.begin(), def_stack_.end(), d.name);
         it != def_stack_.end(); ++it) {
      chain += *it + " -> ";
    }
    Fail(call.loc, "recursion: def '" + d.name + "' calls itself (" + chain + d.name +
                       "); defs may not be recursive");
  }
  if (in_const_) Fail(call.loc, "a constant cannot call the def '" + d.name + "'");
  std::vector<Binding> inner;
  for (std::size_t i = 0; i < d.params.size(); ++i) {
    const SynExpr& arg = *call.args[i];
    Binding b;
    b.name = d.params[i];
    if (IsSlotParam(d, i)) {
      const Binding* v = arg.kind == SynKind::kName ? Lookup(env, arg.text) : nullptr;
      if (v == nullptr || !v->slot) {
        Fail(arg.loc, "type mismatch: argument " + std::to_string(i + 1) + " of '" + d.name +
                          "' must be a slot variable (bound by exists/forall), got '" +
                          PrintSynExpr(arg) + "'");
      }
      b.slot = true;
      b.var = v->var;
      b.row = v->row;
    } else {
      b.number = Want(arg, env, ExprType::kNumber,
                      "argument " + std::to_string(i + 1) + " of '" + d.name + "'");
    }
    inner.push_back(b);
  }
  def_stack_.push_back(d.name);
  ExprPtr body;
  try {
    body = Check(*d.body, inner);
  } catch (const Failed&) {
    def_stack_.pop_back();
    throw;
  }
  def_stack_.pop_back();
  return body;
}

ExprPtr Checker::CheckBinary(const SynExpr& e, std::vector<Binding>& env) {
  const std::string& t = e.text;
  const std::string ctx = "'" + t + "'";
  ExprPtr a = Want(*e.args[0], env, ExprType::kNumber, ctx);
  ExprPtr b = Want(*e.args[1], env, ExprType::kNumber, ctx);
  if (t == "+") return Fold(Op::kAdd, {a, b});
  if (t == "-") return Fold(Op::kSub, {a, b});
  if (t == "*") return Fold(Op::kMul, {a, b});
  if (t == "/") {
    if (b->op != Op::kConst) {
      Fail(e.args[1]->loc, "division by a feature: the divisor '" + PrintSynExpr(*e.args[1]) +
                               "' must be a constant expression; multiply out instead "
                               "(write 'a < b * c' for 'a / c < b', minding the sign of c)");
    }
    if (b->value.num == "0") Fail(e.args[1]->loc, "division by zero");
    return Fold(Op::kDiv, {a, b});
  }
  const Op op = t == "<" ? Op::kLt : t == "<=" ? Op::kLe : t == ">" ? Op::kGt
              : t == ">=" ? Op::kGe : t == "==" ? Op::kEq : Op::kNe;
  return MakeNode(op, ExprType::kCondition, {a, b});
}

ExprPtr Checker::CheckQuant(const SynExpr& e, std::vector<Binding>& env) {
  const int r = schema_.RowIndex(e.group);
  if (r < 0 || !schema_.rows()[static_cast<std::size_t>(r)].quantifiable) {
    std::vector<std::string> groups;
    for (const RowSpec& row : schema_.rows()) {
      if (row.quantifiable) groups.push_back(row.name);
    }
    const std::string what = r >= 0 ? "'" + e.group + "' is a record, not a group"
                                    : "unknown group '" + e.group + "'";
    std::string hint = r >= 0 ? "" : Suggest(e.group, groups);
    Fail(e.group_loc, what + hint + " (groups: " + JoinNames(groups) + ")");
  }
  if (in_const_) Fail(e.loc, "a constant cannot quantify over slots");
  std::string clash;
  if (Lookup(env, e.var) != nullptr) clash = "is already bound here";
  if (consts_.count(e.var) || defs_.count(e.var)) clash = "is already a constant or def";
  if (schema_.RowIndex(e.var) >= 0 || schema_.ScalarIndex(e.var) >= 0) {
    clash = "is already a feature or row name";
  }
  if (!clash.empty()) Fail(e.loc, "variable '" + e.var + "' " + clash + "; pick another name");
  Binding b;
  b.name = e.var;
  b.slot = true;
  b.var = next_var_++;
  b.row = r;
  env.push_back(b);
  ExprPtr body;
  try {
    body = Want(*e.args[0], env, ExprType::kCondition, "the body of '" + e.text + "'");
  } catch (const Failed&) {
    env.pop_back();
    throw;
  }
  env.pop_back();
  ExprPtr q = MakeNode(e.text == "exists" ? Op::kExists : Op::kForall, ExprType::kCondition,
                       {body});
  Expr& m = const_cast<Expr&>(*q);
  m.var = b.var;
  m.row = r;
  return q;
}

Rule Checker::CheckRule(const SynRule& r) {
  Rule rule;
  rule.name = r.name;
  rule.doc = r.doc;
  rule.mistake_class = r.mistake_class;
  bool bad = false;
  for (const SynAction& a : r.actions) {
    const int idx = schema_.ActionIndex(a.name);
    if (idx < 0) {
      Error(a.loc, "unknown action '" + a.name + "'" + Suggest(a.name, schema_.actions()) +
                       " (actions: " + JoinNames(schema_.actions()) + ")");
      bad = true;
      continue;
    }
    if (std::find(rule.actions.begin(), rule.actions.end(), idx) != rule.actions.end()) {
      Error(a.loc, "action '" + a.name + "' is listed twice");
      bad = true;
    }
    rule.actions.push_back(idx);
  }
  next_var_ = 0;
  std::vector<Binding> env;
  rule.when = Want(*r.when, env, ExprType::kCondition, "'when'");
  if (bad) throw Failed{};
  rule.var_count = next_var_;
  std::sort(rule.actions.begin(), rule.actions.end());
  std::vector<std::string> names;
  for (int a : rule.actions) names.push_back(schema_.actions()[static_cast<std::size_t>(a)]);
  rule.canonical = PrintRuleStandalone(file_, r, names);
  return rule;
}

}  // namespace

RuleParseResult ParseRules(const std::string& text, const std::string& file_name,
                           const Schema& schema) {
  RuleParseResult result;
  SynFile file = ParseSyntax(text, file_name, &result.diagnostics);
  if (!result.diagnostics.empty()) return result;  // names in a broken file are not checked
  std::vector<Diagnostic> check_diags;
  std::vector<Rule> rules = Checker(file, schema, &check_diags).Run();
  result.diagnostics.insert(result.diagnostics.end(), check_diags.begin(), check_diags.end());
  std::stable_sort(result.diagnostics.begin(), result.diagnostics.end(),
                   [](const Diagnostic& a, const Diagnostic& b) {
                     return a.loc.line != b.loc.line ? a.loc.line < b.loc.line
                                                     : a.loc.col < b.loc.col;
                   });
  if (result.diagnostics.empty()) result.rules = std::move(rules);
  return result;
}

}  // namespace rbs::rulebase
