// Canonical printing of syntax trees (print -> parse -> print is a fixed point) and a
// resolved-form printer for checked expressions.
#include "rulebase/printer.h"

#include <cmath>
#include <cstdio>
#include <algorithm>
#include <map>
#include <set>
#include <stdexcept>
#include <tuple>

#include "rulebase/rules.h"

namespace rbs::rulebase {
namespace {

// Precedence levels, loosest first (rules.md section 2).
constexpr int kPrecOr = 1, kPrecAnd = 2, kPrecNot = 3, kPrecCmp = 4, kPrecSum = 5,
              kPrecTerm = 6, kPrecUnary = 7, kPrecPow = 8, kPrecAtom = 9;

int Precedence(const SynExpr& e) {
  switch (e.kind) {
    case SynKind::kOr: return kPrecOr;
    case SynKind::kAnd: return kPrecAnd;
    case SynKind::kNot: case SynKind::kQuant: return kPrecNot;
    case SynKind::kBinary:
      if (e.text == "+" || e.text == "-") return kPrecSum;
      if (e.text == "*" || e.text == "/") return kPrecTerm;
      return kPrecCmp;
    case SynKind::kNeg: return kPrecUnary;
    case SynKind::kPow: return kPrecPow;
    default: return kPrecAtom;
  }
}

// `depth` counts the levels above e; trees from ParseSyntax are at most kMaxExprDepth deep.
void Print(const SynExpr& e, int min_prec, bool rightmost, std::string* out, int depth);

void PrintChild(const SynExpr& e, int min_prec, bool rightmost, std::string* out, int depth) {
  const bool quant_needs_parens = e.kind == SynKind::kQuant && !rightmost;
  if (Precedence(e) < min_prec || quant_needs_parens) {
    out->push_back('(');
    Print(e, 0, true, out, depth);
    out->push_back(')');
  } else {
    Print(e, min_prec, rightmost, out, depth);
  }
}

void PrintList(const SynExpr& e, const char* sep, int arg_prec, bool rightmost,
               std::string* out, int depth) {
  for (std::size_t i = 0; i < e.args.size(); ++i) {
    if (i > 0) *out += sep;
    const SynExpr& a = *e.args[i];
    // A nested and/or of the same kind keeps its parentheses so the tree shape is preserved.
    const int prec = a.kind == e.kind ? Precedence(a) + 1 : arg_prec;
    PrintChild(a, prec, rightmost && i + 1 == e.args.size(), out, depth);
  }
}

void Print(const SynExpr& e, int min_prec, bool rightmost, std::string* out, int depth) {
  (void)min_prec;
  if (++depth > kMaxExprDepth) {
    throw std::invalid_argument("PrintSynExpr: the expression at line " +
                                std::to_string(e.loc.line) + ", column " +
                                std::to_string(e.loc.col) + " nests more than " +
                                std::to_string(kMaxExprDepth) + " levels deep");
  }
  switch (e.kind) {
    case SynKind::kNumber: case SynKind::kBool: case SynKind::kName:
      *out += e.text;
      return;
    case SynKind::kField:
      *out += e.text + "." + e.field;
      return;
    case SynKind::kCall:
      *out += e.text + "(";
      for (std::size_t i = 0; i < e.args.size(); ++i) {
        if (i > 0) *out += ", ";
        PrintChild(*e.args[i], 0, true, out, depth);
      }
      *out += ")";
      return;
    case SynKind::kNeg:
      *out += "-";
      PrintChild(*e.args[0], kPrecUnary, rightmost, out, depth);
      return;
    case SynKind::kNot:
      *out += "not ";
      PrintChild(*e.args[0], kPrecNot, rightmost, out, depth);
      return;
    case SynKind::kPow:
      PrintChild(*e.args[0], kPrecAtom, false, out, depth);
      out->append("^").append(std::to_string(e.exponent));
      return;
    case SynKind::kBinary: {
      const int p = Precedence(e);
      if (p == kPrecCmp) {
        PrintChild(*e.args[0], kPrecSum, false, out, depth);
        *out += " " + e.text + " ";
        PrintChild(*e.args[1], kPrecSum, rightmost, out, depth);
      } else {
        PrintChild(*e.args[0], p, false, out, depth);
        *out += " " + e.text + " ";
        PrintChild(*e.args[1], p + 1, rightmost, out, depth);
      }
      return;
    }
    case SynKind::kAnd:
      PrintList(e, " and ", kPrecNot, rightmost, out, depth);
      return;
    case SynKind::kOr:
      PrintList(e, " or ", kPrecAnd, rightmost, out, depth);
      return;
    case SynKind::kQuant:
      *out += e.text + " " + e.var + " in " + e.group + ": ";
      PrintChild(*e.args[0], 0, true, out, depth);
      return;
  }
}

std::string QuoteDoc(const std::string& doc) {
  std::string out = "\"";
  for (const char c : doc) {
    if (c == '"' || c == '\\') out.push_back('\\');
    out.push_back(c);
  }
  return out + "\"";
}

void CollectNames(const SynExpr& e, std::set<std::string>* names, int depth = 0) {
  if (++depth > kMaxExprDepth) {
    throw std::invalid_argument("PrintRuleStandalone: the expression at line " +
                                std::to_string(e.loc.line) + ", column " +
                                std::to_string(e.loc.col) + " nests more than " +
                                std::to_string(kMaxExprDepth) + " levels deep");
  }
  if (e.kind == SynKind::kName || e.kind == SynKind::kCall || e.kind == SynKind::kField) {
    names->insert(e.text);
  }
  for (const SynPtr& a : e.args) CollectNames(*a, names, depth);
}

}  // namespace

std::string PrintSynExpr(const SynExpr& e) {
  std::string out;
  Print(e, 0, true, &out, 0);
  return out;
}

std::string PrintConst(const SynConst& c) { return "const " + c.name + " = " +
                                                   PrintSynExpr(*c.value); }

std::string PrintDef(const SynDef& d) {
  std::string out = "def " + d.name;
  if (!d.params.empty()) {
    out += "(";
    for (std::size_t i = 0; i < d.params.size(); ++i) out += (i > 0 ? ", " : "") + d.params[i];
    out += ")";
  }
  return out + " = " + PrintSynExpr(*d.body);
}

std::string PrintRule(const SynRule& r, const std::vector<std::string>& actions) {
  std::string out = "rule " + r.name;
  if (!r.doc.empty()) out.append(" ").append(QuoteDoc(r.doc));
  out += ":\n  forbid ";
  for (std::size_t i = 0; i < actions.size(); ++i) out += (i > 0 ? ", " : "") + actions[i];
  out += "\n  when " + PrintSynExpr(*r.when) + "\n";
  if (!r.mistake_class.empty()) out += "  class " + r.mistake_class + "\n";
  if (r.severity >= 0) out += "  severity " + std::to_string(r.severity) + "\n";
  return out;
}

std::string PrintRuleStandalone(const SynFile& file, const SynRule& rule,
                                const std::vector<std::string>& actions) {
  // The consts and defs the rule uses, transitively (a worklist: linear in the file), printed
  // in source order.
  std::map<std::string, const SynExpr*> bodies;
  for (const SynDef& d : file.defs) bodies.emplace(d.name, d.body.get());
  for (const SynConst& c : file.consts) bodies.emplace(c.name, c.value.get());
  std::set<std::string> used;
  CollectNames(*rule.when, &used);
  std::vector<std::string> todo(used.begin(), used.end());
  while (!todo.empty()) {
    const std::string name = std::move(todo.back());
    todo.pop_back();
    const auto it = bodies.find(name);
    if (it == bodies.end() || it->second == nullptr) continue;
    std::set<std::string> names;
    CollectNames(*it->second, &names);
    for (const std::string& n : names) {
      if (used.insert(n).second) todo.push_back(n);
    }
  }
  // Source order by location, over the consts and defs only: walking file.order would visit
  // every rule of the file for each rule (quadratic in a file of many rules).
  std::vector<std::tuple<int, int, int, std::size_t>> picks;  // line, col, kind, index
  for (std::size_t i = 0; i < file.consts.size(); ++i) {
    const SynConst& c = file.consts[i];
    if (used.count(c.name)) picks.emplace_back(c.loc.line, c.loc.col, 0, i);
  }
  for (std::size_t i = 0; i < file.defs.size(); ++i) {
    const SynDef& d = file.defs[i];
    if (used.count(d.name)) picks.emplace_back(d.loc.line, d.loc.col, 1, i);
  }
  std::sort(picks.begin(), picks.end());
  std::string out;
  for (const auto& [line, col, kind, index] : picks) {
    out += (kind == 0 ? PrintConst(file.consts[index]) : PrintDef(file.defs[index])) + "\n";
  }
  if (!out.empty()) out += "\n";
  return out + PrintRule(rule, actions);
}

std::string PrintFileCanonical(const SynFile& file) {
  std::string out;
  int last_kind = -1;
  for (const auto& [kind, index] : file.order) {
    if (last_kind != -1 && (kind != last_kind || kind == 2)) out += "\n";
    const auto i = static_cast<std::size_t>(index);
    if (kind == 0) out += PrintConst(file.consts[i]) + "\n";
    if (kind == 1) out += PrintDef(file.defs[i]) + "\n";
    if (kind == 2) {
      std::vector<std::string> actions;
      for (const SynAction& a : file.rules[i].actions) actions.push_back(a.name);
      out += PrintRule(file.rules[i], actions);
    }
    last_kind = kind;
  }
  return out;
}

// ---------------------------------------------------------------------------------------------

namespace {

const char* OpText(Op op) {
  switch (op) {
    case Op::kNeg: return "-";
    case Op::kAdd: return "+";
    case Op::kSub: return "-";
    case Op::kMul: return "*";
    case Op::kDiv: return "/";
    case Op::kLt: return "<";
    case Op::kLe: return "<=";
    case Op::kGt: return ">";
    case Op::kGe: return ">=";
    case Op::kEq: return "==";
    case Op::kNe: return "!=";
    case Op::kAnd: return "and";
    case Op::kOr: return "or";
    case Op::kAbs: return "abs";
    case Op::kMin: return "min";
    case Op::kMax: return "max";
    default: return "?";
  }
}

void Resolved(const Expr& e, const Schema& s, std::string* out, int depth, bool brief) {
  if (++depth > kMaxExprDepth) {
    throw std::invalid_argument("ExprToString: the condition nests more than " +
                                std::to_string(kMaxExprDepth) + " levels deep");
  }
  auto slot_field = [&]() {
    const RowSpec& row = s.rows().at(static_cast<std::size_t>(e.row));
    out->append("v").append(std::to_string(e.var)).append(".");
    out->append(row.fields.at(static_cast<std::size_t>(e.field)).name);
  };
  switch (e.op) {
    case Op::kConst: {
      std::string exact = e.value.den == "1" ? e.value.num : e.value.num + "/" + e.value.den;
      if (brief && exact.size() > 16) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.6g", e.value.value);
        exact = buf;
        if (!std::isfinite(e.value.value) || (e.value.value == 0 && e.value.num != "0")) {
          // Past double or below its subnormals: the leading digit and the decimal exponent.
          const bool neg = e.value.num[0] == '-';
          const std::string digits = e.value.num.substr(neg ? 1 : 0);
          const long exp10 = static_cast<long>(digits.size()) -
                             static_cast<long>(e.value.den.size());
          exact = std::string(neg ? "-" : "") + (e.value.den == "1" ? "" : "~") + digits[0] +
                  (exp10 >= 0 ? "e+" : "e") + std::to_string(exp10);
        }
      }
      *out += exact;
      return;
    }
    case Op::kFeature: case Op::kBoolFeature:
      *out += s.flat().at(static_cast<std::size_t>(e.offset)).name;
      return;
    case Op::kSlotField: case Op::kBoolSlotField:
      slot_field();
      return;
    case Op::kBool:
      *out += e.bool_value ? "true" : "false";
      return;
    case Op::kNeg: case Op::kNot:
      *out += e.op == Op::kNeg ? "(-" : "(not ";
      Resolved(*e.args[0], s, out, depth, brief);
      *out += ")";
      return;
    case Op::kPow:
      *out += "(";
      Resolved(*e.args[0], s, out, depth, brief);
      out->append("^").append(std::to_string(e.exponent)).append(")");
      return;
    case Op::kAbs: case Op::kMin: case Op::kMax:
      *out += std::string(OpText(e.op)) + "(";
      for (std::size_t i = 0; i < e.args.size(); ++i) {
        if (i > 0) *out += ", ";
        Resolved(*e.args[i], s, out, depth, brief);
      }
      *out += ")";
      return;
    case Op::kForbidden:
      out->append("forbidden(").append(s.actions().at(static_cast<std::size_t>(e.action)));
      *out += ")";
      return;
    case Op::kExists: case Op::kForall:
      out->append(e.op == Op::kExists ? "(exists v" : "(forall v").append(std::to_string(e.var));
      out->append(" in ").append(s.rows().at(static_cast<std::size_t>(e.row)).name).append(": ");
      Resolved(*e.args[0], s, out, depth, brief);
      *out += ")";
      return;
    default:
      *out += "(";
      for (std::size_t i = 0; i < e.args.size(); ++i) {
        if (i > 0) *out += std::string(" ") + OpText(e.op) + " ";
        Resolved(*e.args[i], s, out, depth, brief);
      }
      *out += ")";
      return;
  }
}

}  // namespace

std::string ExprToString(const Expr& e, const Schema& schema) {
  std::string out;
  Resolved(e, schema, &out, 0, false);
  return out;
}

std::string ExprToBriefString(const Expr& e, const Schema& schema) {
  std::string out;
  Resolved(e, schema, &out, 0, true);
  return out;
}

std::string RuleKey(const Rule& rule, const Schema& schema) {
  std::string key = "forbid";
  for (int a : rule.actions) key += " " + schema.actions().at(static_cast<std::size_t>(a));
  return key + " when " + ExprToString(*rule.when, schema);
}

}  // namespace rbs::rulebase
