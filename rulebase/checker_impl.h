#pragma once
// The checker's internals (private to rulebase/): name and type checking of a parsed rule file
// against a schema, producing expr.h Rules. Split over checker.cc and checker_expr.cc.
#include <algorithm>
#include <map>
#include <set>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "rulebase/exact.h"
#include "rulebase/printer.h"
#include "rulebase/rules.h"
#include "rulebase/strata.h"

namespace rbs::rulebase::check_internal {

// " (did you mean 'x'?)" for the closest candidate, or "" when none is close.
std::string Suggest(const std::string& name, const std::vector<std::string>& candidates);
std::string JoinNames(const std::vector<std::string>& v);
// For a name that is neither a feature, a built-in nor a def of the file: where defs come
// from (`example` shows the missing declaration). A file is checked on its own; the defs of
// another file (a library) are read with `rbs rule check|add --prelude FILE` (docs/rules.md).
std::string NotDefinedHint(const std::string& example);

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
    // Constants first, in file order: a chain of constants each using the one before then
    // never recurses deeply.
    for (const SynConst& c : file_.consts) {
      // A constant whose name clashes (`const max = 1`) was refused by DeclareNames and is not
      // declared: evaluating it threw std::out_of_range out of the checker (rule_encode_fuzz).
      if (!consts_.count(c.name)) continue;
      try {
        ConstValue(c.name, c.loc);
      } catch (const Failed&) {
      }
    }
    std::vector<Rule> rules;
    std::map<std::string, SourceLoc> rule_names;
    std::vector<SourceLoc> rule_locs;
    for (const SynRule& r : file_.rules) {
      if (auto [it, fresh] = rule_names.emplace(r.name, r.loc); !fresh) {
        Error(r.loc, "duplicate rule name '" + r.name + "' (first defined at line " +
                         std::to_string(it->second.line) + ")");
        continue;
      }
      try {
        rules.push_back(CheckRule(r));
        rule_locs.push_back(r.loc);
      } catch (const Failed&) {
      }
    }
    CheckStrata(rules, rule_locs);
    return rules;
  }

 private:
  // Chaining (strata.h): a cycle through forbidden/allowed, or a chained condition too large
  // once the rules it tests are substituted, is an error at the first rule concerned.
  void CheckStrata(const std::vector<Rule>& rules, const std::vector<SourceLoc>& locs) {
    std::string cycle;
    if (!Stratify(rules, &cycle, &schema_)) {
      const std::vector<int> c = FindCycle(rules);
      Error(locs[static_cast<std::size_t>(c.front())],
            "cycle through forbidden/allowed: " + cycle +
                "; a rule may not depend, directly or through other rules, on an action it "
                "forbids");
      return;
    }
    try {
      (void)FlattenRules(rules);
    } catch (const std::invalid_argument& e) {
      for (std::size_t i = 0; i < rules.size(); ++i) {
        if (rules[i].tests != 0 && std::string(e.what()).find("'" + rules[i].name + "'") !=
                                       std::string::npos) {
          Error(locs[i], e.what());
          return;
        }
      }
      Error(locs.front(), e.what());
    }
  }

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

  bool IsBuiltin(const std::string& n) const {
    return n == "abs" || n == "min" || n == "max" || IsChainBuiltin(n);
  }
  static bool IsChainBuiltin(const std::string& n) { return n == "forbidden" || n == "allowed"; }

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
  // Answers are cached per (def, parameter): without cycles (an error of its own) they do not
  // depend on `visiting`, and the cache keeps defs that call each other many times linear.
  bool ParamIsSlot(const SynDef& d, std::size_t p, std::set<std::string>* visiting) {
    const auto key = std::make_pair(d.name, p);
    if (const auto it = slot_param_.find(key); it != slot_param_.end()) return it->second;
    const bool slot = UsesAsSlot(*d.body, d.params[p], visiting);
    slot_param_.emplace(key, slot);
    return slot;
  }
  bool UsesAsSlot(const SynExpr& e, const std::string& p, std::set<std::string>* visiting) {
    // Syntax trees are at most kMaxExprDepth deep; a long chain of defs can go deeper.
    if (slot_depth_ >= 4 * kMaxExprDepth) {
      Fail(e.loc, "defs call each other more than " + std::to_string(4 * kMaxExprDepth) +
                      " levels deep; simplify them");
    }
    ++slot_depth_;
    struct Leave {
      int* depth;
      ~Leave() { --*depth; }
    } leave{&slot_depth_};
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
    if (const_failed_.count(name)) throw Failed{};  // its diagnostic is already recorded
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
      const_failed_.insert(name);
      throw;
    }
    in_const_ = false;
    const_stack_.pop_back();
    if (v->type != ExprType::kNumber || v->op != Op::kConst) {
      const_failed_.insert(name);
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

  // Folds a numeric node whose arguments are all constants. A folded constant of more than
  // kMaxFoldDigits digits (numerator or denominator; a literal has at most 401) is refused
  // before it is computed: exact powers of powers grow without bound ((1e300 ^ 64) ^ 64 has
  // 1.2 million digits, and computing it hung the checker; found by compiled_exact_fuzz), and
  // reducing a 2000-digit fraction took seconds.
  static constexpr std::size_t kMaxFoldDigits = 800;
  ExprPtr Fold(const SourceLoc& loc, Op op, std::vector<ExprPtr> args, int exponent = 0) {
    if (!AllConst(args)) {
      ExprPtr n = MakeNode(op, ExprType::kNumber, std::move(args));
      const_cast<Expr&>(*n).exponent = exponent;
      return n;
    }
    auto digits = [](const std::string& d) { return d.size() - (d[0] == '-' ? 1 : 0); };
    std::size_t num = 0, den = 0;
    for (const ExprPtr& a : args) {
      const std::size_t n = digits(a->value.num), d = digits(a->value.den);
      switch (op) {
        case Op::kMul: num += n; den += d; break;
        case Op::kDiv: num += a == args[0] ? n : d; den += a == args[0] ? d : n; break;
        case Op::kAdd: case Op::kSub: num = std::max(num, n) + d + 1; den += d; break;
        case Op::kPow:
          num = n * static_cast<std::size_t>(exponent);
          den = d * static_cast<std::size_t>(exponent);
          break;
        default: num = std::max(num, n); den = std::max(den, d); break;
      }
    }
    if (num > kMaxFoldDigits || den > kMaxFoldDigits) {
      Fail(loc, "this constant expression would have more than " +
                    std::to_string(kMaxFoldDigits) +
                    " digits when computed exactly (far past the double range); simplify it");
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

  // Check() bounds the recursion and measures the result (Measured); CheckNode dispatches.
  ExprPtr Check(const SynExpr& e, std::vector<Binding>& env);
  ExprPtr CheckNode(const SynExpr& e, std::vector<Binding>& env);
  // Records x's depth and node count; fails beyond kMaxExprDepth or kMaxExprNodes, at `loc`
  // or, inside an inlined def, at the outermost call being inlined.
  ExprPtr Measured(const ExprPtr& x, SourceLoc loc);
  ExprPtr CheckName(const SynExpr& e, std::vector<Binding>& env);
  ExprPtr CheckField(const SynExpr& e, std::vector<Binding>& env);
  ExprPtr CheckCall(const SynExpr& e, std::vector<Binding>& env);
  // forbidden(a) / allowed(a): kForbidden, or kNot over it; records `a` in tested_.
  ExprPtr CheckChainCall(const SynExpr& e);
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
  std::vector<SourceLoc> inline_sites_;  // the calls whose def bodies are being checked
  std::set<std::string> const_failed_;  // constants whose check failed (reported once)
  bool in_const_ = false;
  int next_var_ = 0;
  std::uint32_t tested_ = 0;  // the rule being checked: actions its condition tests
  int check_depth_ = 0;  // active Check() calls
  int slot_depth_ = 0;   // active UsesAsSlot() calls
  std::unordered_map<const Expr*, ExprSize> sizes_;  // every node built, measured
  std::vector<ExprPtr> keep_;                         // keeps sizes_' keys alive
  std::map<std::pair<std::string, std::size_t>, bool> slot_param_;  // (def, param) -> slot?
};

}  // namespace rbs::rulebase::check_internal
