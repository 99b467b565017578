#pragma once
// Range analysis of a checked rule condition over the schema's box (rules.md section 7): for
// every number sub-expression, an interval that holds its exact value whenever the features lie
// in their schema ranges, and a bound on the error of its double evaluation. The compiled
// shield (compiled.h) takes its comparison margins from these bounds; the checker refuses a
// rule for which they prove nothing (RangeProblem), so that the shield that runs is the one the
// verifier's exact proofs describe:
//  * a sub-expression whose interval or error bound is not finite (an overflow of double, e.g.
//    a power of a position, or a constant past about 1.8e308);
//  * a comparison whose margin is not small against the values it compares (kMaxRelativeMargin):
//    catastrophic cancellation ((ego.vx + 1e20) - 1e20 > 10, which the doubles see as 0 > 10),
//    or values that underflow to a scale where rounding is all there is (ego.vx * 1e-320);
//  * a number of polynomial degree above kMaxDegree in the features.
// The bounds assume IEEE double arithmetic with round to nearest, gradual underflow and no
// fused multiply-add (the project compiles with -ffp-contract=off).
#include <optional>
#include <span>
#include <string>

#include "rulebase/expr.h"
#include "rulebase/schema.h"

namespace rbs::rulebase {

// The exact value of a number lies in [lo, hi]; its double evaluation is within err of it.
struct ValueBound {
  double lo = 0, hi = 0, err = 0;
  double Mag() const;
  bool finite() const;
};

// A comparison's margin larger than this fraction of the magnitudes it compares separates
// nothing: the rule is refused. The expert library's largest is below 1e-13.
inline constexpr double kMaxRelativeMargin = 1e-6;

// A number of higher polynomial degree in the features is refused: exact evaluation (the
// reference, the false-positive scan) multiplies 53-bit rationals, so degree d costs numbers of
// 53 d bits, and Z3's nonlinear arithmetic gives up long before. The library's rules have
// degree at most 4.
inline constexpr long kMaxDegree = 16;

// Bounds of a feature (its schema range) and of a constant.
ValueBound FeatureValueBound(double lo, double hi);
ValueBound ConstValueBound(const Rational& r);
// The bound of number operation `op` (kNeg ... kMax of expr.h) from its arguments' bounds.
ValueBound OpValueBound(Op op, std::span<const ValueBound> args, int exponent);
// The margin eps of a comparison of a and b: fl(a) - fl(b) is within eps of a - b.
double ComparisonMargin(const ValueBound& a, const ValueBound& b);

// The bound of number expression `number` (checked against `schema`) over the schema's box:
// features and slot fields range over their schema ranges. Not finite when it overflows.
ValueBound NumberBound(const Schema& schema, const Expr& number);

// What makes a condition's compiled evaluation meaningless; see the header comment.
struct RangeProblem {
  std::string expr;     // the sub-expression, printed ("(ego.vx * 1e200) * 1e200")
  std::string message;  // "reaches 1.6e+402 for features in their ranges, past the ..."
};

// The first problem of `cond` (checked against `schema`), in evaluation order; std::nullopt
// when every sub-expression is finite and every margin small.
std::optional<RangeProblem> FindRangeProblem(const Schema& schema, const Expr& cond);

}  // namespace rbs::rulebase
