#pragma once
// The syntax tree of a `.rules` file (rules.md section 2), as written: names are not resolved,
// defs are not inlined. The checker (checker.h) turns it into expr.h Rules; the printer
// (printer.h) prints it canonically.
#include <memory>
#include <string>
#include <vector>

#include "rulebase/expr.h"

namespace rbs::rulebase {

// A position in a source file: 1-based line and column (in bytes).
struct SourceLoc {
  int line = 1;
  int col = 1;
};

// One problem in a rule file, printed as `FILE:LINE:COL: error: MESSAGE`.
struct Diagnostic {
  std::string file;
  SourceLoc loc;
  std::string message;
  std::string ToString() const;
};

enum class SynKind {
  kNumber,  // text: the literal as written ("5", "0.5", "1e-3")
  kBool,    // text: "true" / "false"
  kName,    // text: the name
  kField,   // text: the base name, field: the feature ("ego" . "vx")
  kCall,    // text: the callee, args
  kNeg,     // args[0]
  kNot,     // args[0]
  kBinary,  // text: "+" "-" "*" "/" "<" "<=" ">" ">=" "==" "!=", args[0], args[1]
  kPow,     // args[0] ^ exponent
  kAnd,     // args (>= 2)
  kOr,      // args (>= 2)
  kQuant,   // text: "exists" / "forall", var, group, args[0] = body
};

struct SynExpr;
using SynPtr = std::shared_ptr<SynExpr>;

struct SynExpr {
  SynExpr() = default;
  SynExpr(const SynExpr&) = default;
  SynExpr(SynExpr&&) = default;
  SynExpr& operator=(const SynExpr&) = default;
  SynExpr& operator=(SynExpr&&) = default;
  // Iterative, like Expr's (expr_size.cc): a tree of any depth is freed without deep recursion
  // (a recursive destructor overflowed the stack under AddressSanitizer at depth 100,000).
  ~SynExpr();

  SynKind kind = SynKind::kNumber;
  std::string text;
  std::string field;   // kField
  std::string var;     // kQuant
  std::string group;   // kQuant
  SourceLoc group_loc; // kQuant: where the group name is
  SourceLoc field_loc; // kField: where the feature name is
  int exponent = 0;    // kPow
  std::vector<SynPtr> args;
  SourceLoc loc;
  int depth = 1;       // depth of this subtree (a leaf is 1); at most kMaxExprDepth (expr.h)
};

struct SynConst {
  std::string name;
  SynPtr value;
  SourceLoc loc;
};

struct SynDef {
  std::string name;
  std::vector<std::string> params;
  SynPtr body;
  SourceLoc loc;
};

struct SynAction {
  std::string name;
  SourceLoc loc;
};

struct SynRule {
  std::string name;  // may contain dots
  std::string doc;   // without quotes, escapes resolved
  std::vector<SynAction> actions;
  SynPtr when;
  std::string mistake_class;  // empty when absent
  int severity = -1;          // the `severity` clause, 0..kMaxSeverity; -1 when absent
  SourceLoc loc;
  SourceLoc class_loc;
  SourceLoc severity_loc;
};

// A parsed file: declarations in source order.
struct SynFile {
  std::string file_name;
  std::vector<SynConst> consts;
  std::vector<SynDef> defs;
  std::vector<SynRule> rules;
  // Source order of all declarations: (kind 0 const / 1 def / 2 rule, index in its vector).
  std::vector<std::pair<int, int>> order;
};

// Parses `text`. Syntax errors are appended to *diagnostics; declarations that parsed are kept.
// An expression nested deeper than kMaxExprDepth (expr.h), counting parentheses too, is a
// syntax error at the token where the limit is crossed; so is a number literal of more than
// 400 characters.
SynFile ParseSyntax(const std::string& text, const std::string& file_name,
                    std::vector<Diagnostic>* diagnostics);

// Language keywords (not usable as names).
bool IsKeyword(const std::string& word);

}  // namespace rbs::rulebase
