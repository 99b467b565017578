// The checker's expression rules: names, features, calls and def inlining, arithmetic with
// constant folding, comparisons, quantifiers.
#include "rulebase/checker_impl.h"

namespace rbs::rulebase::check_internal {

namespace {

std::string TooDeepAfterInlining() {
  return "the condition nests more than " + std::to_string(kMaxExprDepth) +
         " levels deep once defs and constants are inlined; simplify it or split the rule";
}

}  // namespace

ExprPtr Checker::Check(const SynExpr& e, std::vector<Binding>& env) {
  // The recursion follows def bodies and constant definitions, so it can go deeper than the
  // syntax tree; constants fold to one node, hence the slack over kMaxExprDepth.
  if (check_depth_ >= 4 * kMaxExprDepth) Fail(e.loc, TooDeepAfterInlining());
  ++check_depth_;
  ExprPtr x;
  try {
    x = CheckNode(e, env);
  } catch (...) {
    --check_depth_;
    throw;
  }
  --check_depth_;
  return Measured(x, e.loc);
}

ExprPtr Checker::Measured(const ExprPtr& x, SourceLoc loc) {
  if (sizes_.count(x.get())) return x;
  ExprSize s{1, 1};
  for (const ExprPtr& a : x->args) {
    const auto it = sizes_.find(a.get());
    // Every argument was built by this checker, hence measured; measure it now if not.
    const ExprSize c = it != sizes_.end() ? it->second : MeasureExpr(*a);
    s.depth = std::max(s.depth, c.depth + 1);
    s.nodes = std::min(kMaxExprNodes + 1, s.nodes + c.nodes);
  }
  // Inside an inlined def, the place to change is the outermost call that got there.
  const SourceLoc at = inline_sites_.empty() ? loc : inline_sites_.front();
  if (s.depth > kMaxExprDepth) Fail(at, TooDeepAfterInlining());
  if (s.nodes > kMaxExprNodes) {
    Fail(at, "the condition has more than " + std::to_string(kMaxExprNodes) +
                  " nodes once defs are inlined (a def used twice counts twice); simplify it");
  }
  sizes_.emplace(x.get(), s);
  keep_.push_back(x);
  return x;
}

ExprPtr Checker::CheckNode(const SynExpr& e, std::vector<Binding>& env) {
  switch (e.kind) {
    case SynKind::kNumber: {
      std::optional<BigRational> v = BigRational::FromDecimal(e.text);
      if (!v && e.text.find_first_of("eE") != std::string::npos) {
        Fail(e.loc, "number '" + e.text + "' is out of range: exponents go from -400 to 400");
      }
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
    case SynKind::kNeg: return Fold(e.loc, Op::kNeg, {Want(*e.args[0], env, ExprType::kNumber, "'-'")});
    case SynKind::kPow:
      return Fold(e.loc, Op::kPow, {Want(*e.args[0], env, ExprType::kNumber, "'^'")}, e.exponent);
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
  if (IsChainBuiltin(e.text)) {
    Fail(e.loc, "arity: '" + e.text + "' needs an action name, e.g. '" + e.text + "(" +
                    schema_.actions().front() + ")'");
  }
  if (IsBuiltin(e.text)) Fail(e.loc, "arity: '" + e.text + "' needs arguments");
  std::string hint = Suggest(e.text, NameCandidates(env));
  if (hint.empty()) hint = NotDefinedHint("def " + e.text + " = ...");
  Fail(e.loc, "unknown name '" + e.text + "'" + hint);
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

ExprPtr Checker::CheckChainCall(const SynExpr& e) {
  const std::string actions = " (actions: " + JoinNames(schema_.actions()) + ")";
  if (in_const_) Fail(e.loc, "a constant cannot test '" + e.text + "(...)' (constants are numbers)");
  if (e.args.size() != 1) {
    Fail(e.loc, "arity: '" + e.text + "' takes 1 action name, got " +
                    std::to_string(e.args.size()) + " arguments" + actions);
  }
  const SynExpr& arg = *e.args[0];
  const int a = arg.kind == SynKind::kName ? schema_.ActionIndex(arg.text) : -1;
  if (a < 0) {
    const std::string got = PrintSynExpr(arg);
    Fail(arg.loc, "'" + e.text + "' takes an action name, got '" + got + "'" +
                      (arg.kind == SynKind::kName ? Suggest(arg.text, schema_.actions()) : "") +
                      actions);
  }
  if (a >= 32) Fail(arg.loc, "'" + e.text + "' supports the first 32 actions of a schema");
  ExprPtr f = MakeNode(Op::kForbidden, ExprType::kCondition, {});
  const_cast<Expr&>(*f).action = a;
  tested_ |= std::uint32_t{1} << a;
  if (e.text == "forbidden") return f;
  return MakeNode(Op::kNot, ExprType::kCondition, {Measured(f, e.loc)});
}

ExprPtr Checker::CheckCall(const SynExpr& e, std::vector<Binding>& env) {
  if (IsChainBuiltin(e.text)) return CheckChainCall(e);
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
    return Fold(e.loc, is_abs ? Op::kAbs : e.text == "min" ? Op::kMin : Op::kMax, args);
  }
  if (!defs_.count(e.text)) {
    std::vector<std::string> candidates{"abs", "min", "max", "forbidden", "allowed"};
    for (const auto& [n, i] : defs_) candidates.push_back(n);
    std::string hint = Suggest(e.text, candidates);
    if (hint.empty()) hint = NotDefinedHint("def " + e.text + "(...) = ...");
    Fail(e.loc, "unknown function '" + e.text + "'" + hint);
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
  inline_sites_.push_back(call.loc);
  ExprPtr body;
  try {
    body = Check(*d.body, inner);
  } catch (const Failed&) {
    def_stack_.pop_back();
    inline_sites_.pop_back();
    throw;
  }
  def_stack_.pop_back();
  inline_sites_.pop_back();
  return body;
}

ExprPtr Checker::CheckBinary(const SynExpr& e, std::vector<Binding>& env) {
  const std::string& t = e.text;
  const std::string ctx = "'" + t + "'";
  ExprPtr a = Want(*e.args[0], env, ExprType::kNumber, ctx);
  ExprPtr b = Want(*e.args[1], env, ExprType::kNumber, ctx);
  if (t == "+") return Fold(e.loc, Op::kAdd, {a, b});
  if (t == "-") return Fold(e.loc, Op::kSub, {a, b});
  if (t == "*") return Fold(e.loc, Op::kMul, {a, b});
  if (t == "/") {
    if (b->op != Op::kConst) {
      Fail(e.args[1]->loc, "division by a feature: the divisor '" + PrintSynExpr(*e.args[1]) +
                               "' must be a constant expression; multiply out instead "
                               "(write 'a < b * c' for 'a / c < b', minding the sign of c)");
    }
    if (b->value.num == "0") Fail(e.args[1]->loc, "division by zero");
    return Fold(e.loc, Op::kDiv, {a, b});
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


}  // namespace rbs::rulebase::check_internal
