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
};

struct Expr;
using ExprPtr = std::shared_ptr<const Expr>;

struct Expr {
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
};

// A checked rule: forbids every action in `actions` in the observations where `when` holds.
struct Rule {
  std::string name;            // unique in a base; may contain dots ("rear_end.faster")
  std::string doc;             // the doc string, may be empty
  std::vector<int> actions;    // Schema action indices, sorted, unique, non-empty
  ExprPtr when;                // type kCondition
  std::string mistake_class;   // the `class` clause, may be empty
  int var_count = 0;           // number of distinct quantified variables (ids 0..var_count-1)
  std::string canonical;       // canonical standalone text (consts and defs it uses + the rule)
};

}  // namespace rbs::rulebase
