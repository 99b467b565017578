#pragma once
// Checked rule expressions: the form every consumer of rules works on (the compiled
// evaluator, the exact reference evaluator, the Z3 encoding, the reports).
//
// The parser produces a syntax tree (names, defs, calls); the checker resolves it against a
// Schema into this tree: defs are inlined, constants are exact rationals, every feature
// reference is resolved to a flat offset (records, scalars) or to (variable, row, field) for a
// quantified slot variable, and every node is typed (number or condition).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace rbs::rulebase {

// Bounds on the size of a rule condition. The parser and the checker refuse a rule beyond them
// with a `FILE:LINE:COL: error:` diagnostic, so that every recursive walk over a checked rule
// (the printers, the compiled shield's compiler, the exact evaluator, the Z3 encoding) stays
// within the stack and within linear time:
//  * kMaxExprDepth: the nesting depth of the condition's tree (every operator, call, `not`,
//    unary minus and quantifier is a level, parentheses are not), also after defs are inlined;
//    the parser also refuses more than this many nested parentheses;
//  * kMaxExprNodes: the nodes of the condition's tree after defs are inlined (a def used twice
//    counts twice).
// The expert library's largest rule has depth 13 and 488 nodes.
inline constexpr int kMaxExprDepth = 256;
inline constexpr std::int64_t kMaxExprNodes = 100000;

// An exact rational number num/den in lowest terms, den > 0, as decimal digit strings (they may
// exceed 64 bits: `1e-30` has a 31-digit denominator). `value` is the nearest double.
struct Rational {
  std::string num = "0";  // optional leading '-'
  std::string den = "1";  // positive
  double value = 0.0;
};

enum class ExprType : std::uint8_t { kNumber, kCondition };

enum class Op : std::uint8_t {
  // numbers
  kConst,      // rational
  kFeature,    // record field or scalar at flat offset `offset`
  kSlotField,  // field `field` of row `row` in the slot bound to variable `var`
  kNeg, kAdd, kSub, kMul,
  kDiv,        // args[1] is a constant expression (checked), never a feature
  kPow,        // args[0] ^ exponent, exponent >= 0
  kAbs, kMin, kMax,  // kMin/kMax have >= 2 args
  // conditions
  kBool,       // literal true/false: bool_value
  kBoolFeature,    // bool record field or scalar at `offset` (true iff value > 0.5)
  kBoolSlotField,  // bool field of a slot variable
  kLt, kLe, kGt, kGe, kEq, kNe,  // comparisons of two numbers
  kAnd, kOr,   // >= 2 args
  kNot,
  kExists, kForall,  // over present slots of row `row`; binds variable `var` in args[0]
  // Chaining (rules.md 1.1): true iff the rules of lower strata forbid action `action` in the
  // same observation. `allowed(a)` is checked into kNot(kForbidden). Only the stratified
  // evaluation of a rule set knows its value: consumers that see one rule at a time work on
  // the flattened form (strata.h), where each kForbidden is replaced by the conditions of the
  // rules that forbid its action.
  kForbidden,
};

struct Expr;
using ExprPtr = std::shared_ptr<const Expr>;

struct Expr {
  Expr() = default;
  Expr(const Expr&) = default;
  Expr(Expr&&) = default;
  Expr& operator=(const Expr&) = default;
  Expr& operator=(Expr&&) = default;
  // Iterative (expr_size.cc): a tree of any depth is freed without deep recursion. The checker
  // bounds the trees it builds, but code may build deeper ones (tests do), and under
  // AddressSanitizer a recursive destructor overflowed the stack at a depth of 100,000.
  ~Expr();

  Op op = Op::kConst;
  ExprType type = ExprType::kNumber;
  std::vector<ExprPtr> args;
  Rational value;          // kConst
  bool bool_value = false; // kBool
  int offset = -1;         // kFeature, kBoolFeature: flat index in the observation
  int var = -1;            // kSlotField, kBoolSlotField, kExists, kForall: variable id (per rule)
  int row = -1;            // kSlotField, kBoolSlotField, kExists, kForall: Schema row index
  int field = -1;          // kSlotField, kBoolSlotField: field index within the row
  int exponent = 0;        // kPow
  int action = -1;         // kForbidden: Schema action index
};

// The depth (a leaf is 1) and node count of `e`'s tree, shared sub-expressions counted once
// per use. Iterative and linear in the number of distinct nodes; both values saturate just
// above the limits (kMaxExprDepth + 1, kMaxExprNodes + 1), so a too-large tree is cheap to
// detect.
struct ExprSize {
  int depth = 0;
  std::int64_t nodes = 0;
  bool within_limits() const { return depth <= kMaxExprDepth && nodes <= kMaxExprNodes; }
};
ExprSize MeasureExpr(const Expr& e);

// Severity (the `severity N` clause): how bad the mistake is that the rule guards against,
// 0 (mild) to kMaxSeverity (never chosen while anything milder is possible; the library gives
// leaving the road this). It declares the deadlock semantics: when every valid action is
// forbidden, the shield allows the actions whose worst forbidding rule is least severe.
inline constexpr int kMaxSeverity = 9;
inline constexpr int kDefaultSeverity = 1;

// A checked rule: forbids every action in `actions` in the observations where `when` holds.
struct Rule {
  std::string name;            // unique in a base; may contain dots ("rear_end.faster")
  std::string doc;             // the doc string, may be empty
  std::vector<int> actions;    // Schema action indices, sorted, unique, non-empty
  ExprPtr when;                // type kCondition
  std::string mistake_class;   // the `class` clause, may be empty
  int severity = kDefaultSeverity;  // the `severity` clause (kDefaultSeverity when absent)
  int var_count = 0;           // number of distinct quantified variables (ids 0..var_count-1)
  std::string canonical;       // canonical standalone text (consts and defs it uses + the rule)
  // Bit a set: the condition tests forbidden(a) or allowed(a) (chaining, rules.md 1.1). A rule
  // with tests == 0 is "unchained": its meaning does not depend on the other rules.
  std::uint32_t tests = 0;
};

}  // namespace rbs::rulebase
