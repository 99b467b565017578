#pragma once
// Canonical printing of the syntax tree (rules.md section 2: print, parse, print is a fixed
// point). Minimal parentheses by precedence; a quantifier is parenthesized unless it is the
// rightmost operand (its body extends to the right); nested and/or of the same kind keep theirs.
#include <string>
#include <vector>

#include "rulebase/syntax.h"

namespace rbs::rulebase {

// Precondition for every function here: trees as ParseSyntax builds them, at most
// kMaxExprDepth (expr.h) deep; a deeper tree throws std::invalid_argument naming its position.
std::string PrintSynExpr(const SynExpr& e);
std::string PrintConst(const SynConst& c);   // "const NAME = EXPR"
std::string PrintDef(const SynDef& d);       // "def NAME(P, Q) = EXPR"
// "rule NAME \"doc\":\n  forbid A, B\n  when EXPR\n  class C\n" with the given action names.
std::string PrintRule(const SynRule& r, const std::vector<std::string>& actions);
// The consts and defs `rule` uses (transitively, in source order), a blank line, the rule.
std::string PrintRuleStandalone(const SynFile& file, const SynRule& rule,
                                const std::vector<std::string>& actions);

}  // namespace rbs::rulebase
