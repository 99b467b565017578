// Interval and rounding-error bounds of rule conditions (ranges.h).
#include "rulebase/ranges.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "rulebase/exact.h"
#include "rulebase/rules.h"

namespace rbs::rulebase {

namespace {

constexpr double kU = DBL_EPSILON / 2;  // unit roundoff 2^-53
// The absolute error of a product or quotient that underflows (gradual underflow rounds to a
// multiple of the smallest subnormal).
constexpr double kEta = std::numeric_limits<double>::denorm_min();

bool IsComparisonOp(Op op) {
  return op == Op::kLt || op == Op::kLe || op == Op::kGt || op == Op::kGe || op == Op::kEq ||
         op == Op::kNe;
}

ValueBound Sum(const ValueBound& a, const ValueBound& b, bool sub) {
  ValueBound r;
  r.lo = sub ? a.lo - b.hi : a.lo + b.lo;
  r.hi = sub ? a.hi - b.lo : a.hi + b.hi;
  const double e = a.err + b.err;
  r.err = e + 2 * kU * (r.Mag() + e);  // sums of doubles are exact when they underflow
  return r;
}

ValueBound Product(const ValueBound& a, const ValueBound& b) {
  const double p[4] = {a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi};
  ValueBound r;
  r.lo = *std::min_element(p, p + 4);
  r.hi = *std::max_element(p, p + 4);
  const double e = a.Mag() * b.err + b.Mag() * a.err + a.err * b.err;
  r.err = e + 2 * kU * (r.Mag() + e) + kEta;
  return r;
}

// A sub-expression for a one-line report: at most kShown characters.
std::string Shown(const Expr& e, const Schema& schema) {
  constexpr std::size_t kShown = 160;
  std::string text = ExprToBriefString(e, schema);
  if (text.size() > kShown) text = text.substr(0, kShown - 3) + "...";
  return text;
}

std::string Short(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

// Walks a condition; stops at the first problem.
class RangeWalk {
 public:
  explicit RangeWalk(const Schema& schema) : schema_(schema) {}

  void Condition(const Expr& e) {
    if (problem_) return;
    if (IsComparisonOp(e.op)) {
      long da = 0, db = 0;
      const ValueBound a = Number(*e.args[0], &da);
      if (problem_) return;
      const ValueBound b = Number(*e.args[1], &db);
      if (problem_) return;
      const double eps = ComparisonMargin(a, b);
      const double scale = a.Mag() + b.Mag();
      if (!std::isfinite(eps) || eps > kMaxRelativeMargin * scale) {
        problem_ = RangeProblem{
            Shown(e, schema_),
            "is decided by rounding: its double evaluation is uncertain by up to " + Short(eps) +
                ", not small against the values compared (at most " + Short(scale) +
                " for features in their ranges): cancellation or underflow leaves rounding "
                "as the answer; write it without the huge or tiny intermediate values"};
      }
      return;
    }
    for (const ExprPtr& a : e.args) {
      if (a->type == ExprType::kCondition) Condition(*a);
    }
  }

  // The bound of number `e`; *degree receives its polynomial degree in the features
  // (saturating above kMaxDegree).
  ValueBound Number(const Expr& e, long* degree) {
    ValueBound r;
    std::vector<ValueBound> args;
    long d = 0;
    switch (e.op) {
      case Op::kConst: r = ConstValueBound(e.value); break;
      case Op::kFeature: {
        const FlatFeature& f = schema_.flat().at(static_cast<std::size_t>(e.offset));
        r = FeatureValueBound(f.lo, f.hi);
        d = 1;
        break;
      }
      case Op::kSlotField: {
        const FieldSpec& f = schema_.rows()[static_cast<std::size_t>(e.row)]
                                 .fields[static_cast<std::size_t>(e.field)];
        r = FeatureValueBound(f.lo, f.hi);
        d = 1;
        break;
      }
      default: {
        args.reserve(e.args.size());
        for (const ExprPtr& a : e.args) {
          long da = 0;
          args.push_back(Number(*a, &da));
          if (problem_) return {};
          d = e.op == Op::kMul ? d + da : std::max(d, da);
        }
        if (e.op == Op::kPow) d *= e.exponent;
        r = OpValueBound(e.op, args, e.exponent);
        break;
      }
    }
    d = std::min(d, kMaxDegree + 1);
    *degree = d;
    if (!r.finite()) problem_ = RangeProblem{Shown(e, schema_), Overflow(e, r, args)};
    if (!problem_ && d > kMaxDegree) {
      problem_ = RangeProblem{
          Shown(e, schema_),
          "has degree more than " + std::to_string(kMaxDegree) +
              " in the features: its exact value needs numbers of thousands of digits, which "
              "exact evaluation and the solver cannot afford; simplify it"};
    }
    return r;
  }

  // Why a bound is not finite, with the finite bounds it came from.
  static std::string Overflow(const Expr& e, const ValueBound& r,
                              const std::vector<ValueBound>& args) {
    if (e.op == Op::kConst) {
      return "is past the double range (about 1.8e308): the compiled shield cannot hold it";
    }
    std::string from;
    for (std::size_t i = 0; i < args.size(); ++i) {
      from += (i == 0 ? "" : " and ") + Short(args[i].Mag());
    }
    if (std::isfinite(r.lo) && std::isfinite(r.hi)) {
      return "has no finite bound on its rounding error in doubles (its operands reach " +
             from + " for features in their ranges)";
    }
    return std::string("overflows double: its operand") + (args.size() > 1 ? "s reach " : " reaches ") +
           from + (e.op == Op::kPow ? " (to the power " + std::to_string(e.exponent) + ")" : "") +
           " for features in their ranges, and the result is past the double range (about "
           "1.8e308), where the compiled shield would compute inf or nan";
  }

  std::optional<RangeProblem> problem_;

 private:
  const Schema& schema_;
};

}  // namespace

double ValueBound::Mag() const { return std::fmax(std::fabs(lo), std::fabs(hi)); }

bool ValueBound::finite() const {
  return std::isfinite(lo) && std::isfinite(hi) && std::isfinite(err);
}

ValueBound FeatureValueBound(double lo, double hi) { return {lo, hi, 0}; }

ValueBound ConstValueBound(const Rational& r) {
  const double v = r.value;
  if (!std::isfinite(v)) return {v, v, std::numeric_limits<double>::infinity()};
  const bool exact = Compare(BigRational::FromDouble(v), BigRational::FromRational(r)) == 0;
  // An inexact constant is within 8u of its double (the parser rounds once), or within the
  // smallest normal's rounding when it underflows.
  return {v, v, exact ? 0.0 : 8 * kU * std::fabs(v) + 1e-300};
}

ValueBound OpValueBound(Op op, std::span<const ValueBound> args, int exponent) {
  switch (op) {
    case Op::kNeg: return {-args[0].hi, -args[0].lo, args[0].err};
    case Op::kAdd: return Sum(args[0], args[1], false);
    case Op::kSub: return Sum(args[0], args[1], true);
    case Op::kMul: return Product(args[0], args[1]);
    case Op::kDiv: {  // by a constant expression (the checker's rule), never zero
      const ValueBound& a = args[0];
      const ValueBound& c = args[1];
      const double cv = std::fabs(c.lo);
      const double g = c.err / cv;
      ValueBound r;
      const double q1 = a.lo / c.lo, q2 = a.hi / c.lo;
      r.lo = std::fmin(q1, q2);
      r.hi = std::fmax(q1, q2);
      const double e = (a.err + a.Mag() * g) / cv * 1.01;
      r.err = e + 2 * kU * (r.Mag() + e) + kEta;
      return r;
    }
    case Op::kPow: {
      ValueBound r{1, 1, 0};
      if (exponent >= 1) r = args[0];
      for (int k = 1; k < exponent; ++k) r = Product(r, args[0]);
      if (exponent % 2 == 0 && args[0].lo < 0 && args[0].hi > 0) r.lo = std::fmin(r.lo, 0.0);
      return r;
    }
    case Op::kAbs: {
      const ValueBound& a = args[0];
      const double lo =
          (a.lo <= 0 && a.hi >= 0) ? 0 : std::fmin(std::fabs(a.lo), std::fabs(a.hi));
      return {lo, a.Mag(), a.err};
    }
    case Op::kMin: case Op::kMax: {
      ValueBound r = args[0];
      for (std::size_t i = 1; i < args.size(); ++i) {
        const ValueBound& x = args[i];
        r.lo = op == Op::kMin ? std::fmin(r.lo, x.lo) : std::fmax(r.lo, x.lo);
        r.hi = op == Op::kMin ? std::fmin(r.hi, x.hi) : std::fmax(r.hi, x.hi);
        r.err = std::fmax(r.err, x.err);
      }
      return r;
    }
    default: return {};
  }
}

double ComparisonMargin(const ValueBound& a, const ValueBound& b) {
  const double e = a.err + b.err;
  if (e == 0) return 0;
  return 2 * e + 4 * kU * (a.Mag() + b.Mag() + e);
}

ValueBound NumberBound(const Schema& schema, const Expr& number) {
  RangeWalk walk(schema);
  long degree = 0;
  return walk.Number(number, &degree);
}

std::optional<RangeProblem> FindRangeProblem(const Schema& schema, const Expr& cond) {
  RangeWalk walk(schema);
  walk.Condition(cond);
  return walk.problem_;
}

}  // namespace rbs::rulebase
