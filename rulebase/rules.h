#pragma once
// The rule language's public entry points (rules.md section 2).
//
//   std::optional<Schema> schema = LoadSchemaFile("examples/schemas/highway.json", &error);
//   RuleParseResult r = ParseRules(text, "highway.rules", *schema);
//   if (!r.ok()) { for (auto& d : r.diagnostics) puts(d.ToString().c_str()); }
//   for (const Rule& rule : r.rules) ...   // checked, resolved expr.h rules
//
// Every problem is a Diagnostic printed as `FILE:LINE:COL: error: message`. When any
// diagnostic is reported, `rules` is empty: a file is accepted as a whole or not at all.
#include <string>
#include <vector>

#include "rulebase/expr.h"
#include "rulebase/schema.h"
#include "rulebase/syntax.h"

namespace rbs::rulebase {

// The version of the language; stored with every rule version.
inline constexpr int kLanguageVersion = 1;

struct RuleParseResult {
  std::vector<Rule> rules;               // in file order; empty when diagnostics is not empty
  std::vector<Diagnostic> diagnostics;   // in file order
  bool ok() const { return diagnostics.empty(); }
  // All diagnostics, one per line.
  std::string ErrorText() const;
};

// Parses and checks a rule file against `schema`: syntax, names (with "did you mean"), types,
// arity, recursion, division by a feature, duplicate names, and the size bounds of expr.h
// (kMaxExprDepth, kMaxExprNodes, also after defs are inlined). Each rule's `canonical` is its
// standalone canonical text (the consts and defs it uses, then the rule).
RuleParseResult ParseRules(const std::string& text, const std::string& file_name,
                           const Schema& schema);

// Canonical text of a whole parsed file (every declaration, in source order, normalized).
// `ParseRules(PrintFileCanonical(f))` accepts exactly what ParseRules(f) accepted.
std::string PrintFileCanonical(const SynFile& file);

// A readable, fully resolved form of a checked expression (defs inlined, constants folded,
// variables named v0, v1, ...): `(exists v0 in vehicles: (v0.x > 0))`. Two rules have the same
// condition iff these strings are equal; used for duplicate detection. Throws
// std::invalid_argument for an expression deeper than kMaxExprDepth (never one from ParseRules).
std::string ExprToString(const Expr& e, const Schema& schema);
// The same with long constants as their nearest double in 6 digits ("1e+200"), for reports.
std::string ExprToBriefString(const Expr& e, const Schema& schema);

// Key for duplicate detection: the sorted action names and ExprToString(when).
std::string RuleKey(const Rule& rule, const Schema& schema);

// Edit distance (for "did you mean" suggestions).
int EditDistance(const std::string& a, const std::string& b);

}  // namespace rbs::rulebase
