#include "rulebase/eval_exact.h"

#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <stdexcept>

#include "rulebase/exact.h"
#include "rulebase/strata.h"

namespace rbs::rulebase {
namespace {

struct Interval {
  long double lo, hi;
};

constexpr long double kInf = std::numeric_limits<long double>::infinity();

long double Down(long double x) { return std::nextafter(x, -kInf); }
long double Up(long double x) { return std::nextafter(x, kInf); }
Interval Widen(long double a, long double b) { return {Down(std::fmin(a, b)), Up(std::fmax(a, b))}; }

class ExactEvaluator {
 public:
  // `context`: the decisions of the lower strata for kForbidden (bit a: action a forbidden);
  // nullptr when the condition is evaluated on its own, where a kForbidden is a logic error.
  ExactEvaluator(const Schema& s, std::span<const double> obs, int var_count,
                 const std::uint32_t* context = nullptr)
      : s_(s), obs_(obs), slot_(static_cast<std::size_t>(var_count), -1), context_(context) {
    if (static_cast<int>(obs.size()) != s.size()) {
      throw std::invalid_argument("EvaluateExact: observation has " +
                                  std::to_string(obs.size()) + " values, schema has " +
                                  std::to_string(s.size()));
    }
  }

  bool Cond(const Expr& e) {
    const Level level(this);
    switch (e.op) {
      case Op::kBool: return e.bool_value;
      case Op::kBoolFeature: return obs_[static_cast<std::size_t>(e.offset)] > 0.5;
      case Op::kBoolSlotField: return Value(e) > 0.5;
      case Op::kNot: return !Cond(*e.args[0]);
      case Op::kForbidden:
        if (context_ == nullptr) {
          throw std::logic_error(
              "EvaluateExact: a chained condition (forbidden/allowed) evaluated without its rule "
              "set; evaluate the set (ExactForbidden) or flatten the rule first (strata.h)");
        }
        return (*context_ >> e.action & 1u) != 0;
      case Op::kAnd:
        for (const ExprPtr& a : e.args) {
          if (!Cond(*a)) return false;
        }
        return true;
      case Op::kOr:
        for (const ExprPtr& a : e.args) {
          if (Cond(*a)) return true;
        }
        return false;
      case Op::kExists: case Op::kForall: {
        const bool exists = e.op == Op::kExists;
        const RowSpec& row = s_.rows()[static_cast<std::size_t>(e.row)];
        const int present = s_.FieldIndex(e.row, "present");
        for (int k = 0; k < row.slots; ++k) {
          if (!(obs_[static_cast<std::size_t>(s_.Offset(e.row, k, present))] > 0.5)) continue;
          slot_[static_cast<std::size_t>(e.var)] = k;
          const bool b = Cond(*e.args[0]);
          if (b == exists) return exists;
        }
        return !exists;
      }
      case Op::kLt: case Op::kLe: case Op::kGt: case Op::kGe: case Op::kEq: case Op::kNe:
        return Compare(e);
      default:
        throw std::logic_error("EvaluateExact: a number where a condition was expected");
    }
  }

 private:
  double Value(const Expr& e) const {
    if (e.op == Op::kFeature || e.op == Op::kBoolFeature) {
      return obs_[static_cast<std::size_t>(e.offset)];
    }
    const int k = slot_.at(static_cast<std::size_t>(e.var));
    if (k < 0) throw std::logic_error("EvaluateExact: unbound slot variable");
    return obs_[static_cast<std::size_t>(s_.Offset(e.row, k, e.field))];
  }

  bool Compare(const Expr& e) {
    const Interval a = Num(*e.args[0]), b = Num(*e.args[1]);
    int sign = 2;  // unknown
    if (a.hi < b.lo) sign = -1;
    if (a.lo > b.hi) sign = 1;
    if (a.lo == a.hi && b.lo == b.hi && a.lo == b.lo) sign = 0;
    if (sign == 2) sign = rbs::rulebase::Compare(Exact(*e.args[0]), Exact(*e.args[1]));
    switch (e.op) {
      case Op::kLt: return sign < 0;
      case Op::kLe: return sign <= 0;
      case Op::kGt: return sign > 0;
      case Op::kGe: return sign >= 0;
      case Op::kEq: return sign == 0;
      default: return sign != 0;
    }
  }

  Interval Num(const Expr& e) {
    const Level level(this);
    switch (e.op) {
      case Op::kConst: {
        // value is within 3 ulp (of a double) of the exact constant; widen by 4.
        constexpr double kD = std::numeric_limits<double>::infinity();
        double lo = e.value.value, hi = e.value.value;
        for (int k = 0; k < 4; ++k) {
          lo = std::nextafter(lo, -kD);
          hi = std::nextafter(hi, kD);
        }
        return {lo, hi};
      }
      case Op::kFeature: case Op::kSlotField: {
        const long double v = Value(e);
        return {v, v};
      }
      case Op::kNeg: {
        const Interval a = Num(*e.args[0]);
        return {-a.hi, -a.lo};
      }
      case Op::kAdd: case Op::kSub: {
        const Interval a = Num(*e.args[0]), b = Num(*e.args[1]);
        if (e.op == Op::kAdd) return {Down(a.lo + b.lo), Up(a.hi + b.hi)};
        return {Down(a.lo - b.hi), Up(a.hi - b.lo)};
      }
      case Op::kMul: return Mul(Num(*e.args[0]), Num(*e.args[1]));
      case Op::kDiv: {
        const Interval a = Num(*e.args[0]), c = Num(*e.args[1]);
        if (c.lo <= 0 && c.hi >= 0) return {-kInf, kInf};
        const long double q[4] = {a.lo / c.lo, a.lo / c.hi, a.hi / c.lo, a.hi / c.hi};
        return Widen(std::fmin(std::fmin(q[0], q[1]), std::fmin(q[2], q[3])),
                     std::fmax(std::fmax(q[0], q[1]), std::fmax(q[2], q[3])));
      }
      case Op::kPow: {
        const Interval a = Num(*e.args[0]);
        Interval r{1, 1};
        for (int k = 0; k < e.exponent; ++k) r = Mul(r, a);
        return r;
      }
      case Op::kAbs: {
        const Interval a = Num(*e.args[0]);
        if (a.lo >= 0) return a;
        if (a.hi <= 0) return {-a.hi, -a.lo};
        return {0, std::fmax(-a.lo, a.hi)};
      }
      case Op::kMin: case Op::kMax: {
        Interval r = Num(*e.args[0]);
        for (std::size_t i = 1; i < e.args.size(); ++i) {
          const Interval x = Num(*e.args[i]);
          if (e.op == Op::kMin) {
            r = {std::fmin(r.lo, x.lo), std::fmin(r.hi, x.hi)};
          } else {
            r = {std::fmax(r.lo, x.lo), std::fmax(r.hi, x.hi)};
          }
        }
        return r;
      }
      default:
        throw std::logic_error("EvaluateExact: a condition where a number was expected");
    }
  }

  static Interval Mul(const Interval& a, const Interval& b) {
    const long double p[4] = {a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi};
    long double lo = p[0], hi = p[0];
    for (const long double x : p) {
      if (std::isnan(x)) return {-kInf, kInf};
      lo = std::fmin(lo, x);
      hi = std::fmax(hi, x);
    }
    return {Down(lo), Up(hi)};
  }

  BigRational Exact(const Expr& e) {
    const Level level(this);
    switch (e.op) {
      case Op::kConst: return BigRational::FromRational(e.value);
      case Op::kFeature: case Op::kSlotField: return BigRational::FromDouble(Value(e));
      case Op::kNeg: return -Exact(*e.args[0]);
      case Op::kAdd: return Exact(*e.args[0]) + Exact(*e.args[1]);
      case Op::kSub: return Exact(*e.args[0]) - Exact(*e.args[1]);
      case Op::kMul: return Exact(*e.args[0]) * Exact(*e.args[1]);
      case Op::kDiv: return Exact(*e.args[0]) / Exact(*e.args[1]);
      case Op::kPow: {
        const BigRational a = Exact(*e.args[0]);
        BigRational r(BigInt(1), BigInt(1));
        for (int k = 0; k < e.exponent; ++k) r = r * a;
        return r;
      }
      case Op::kAbs: {
        const BigRational a = Exact(*e.args[0]);
        return a.Sign() < 0 ? -a : a;
      }
      case Op::kMin: case Op::kMax: {
        BigRational r = Exact(*e.args[0]);
        for (std::size_t i = 1; i < e.args.size(); ++i) {
          const BigRational x = Exact(*e.args[i]);
          if ((e.op == Op::kMin) == (rbs::rulebase::Compare(x, r) < 0)) r = x;
        }
        return r;
      }
      default:
        throw std::logic_error("EvaluateExact: a condition where a number was expected");
    }
  }

  // One level of the recursion; deeper than kMaxExprDepth throws (rules from ParseRules never
  // are).
  class Level {
   public:
    explicit Level(ExactEvaluator* ev) : ev_(ev) {
      if (++ev_->depth_ > kMaxExprDepth) {
        --ev_->depth_;
        throw std::invalid_argument("EvaluateExact: the condition nests more than " +
                                    std::to_string(kMaxExprDepth) +
                                    " levels deep (the limit of expr.h)");
      }
    }
    ~Level() { --ev_->depth_; }
    Level(const Level&) = delete;
    Level& operator=(const Level&) = delete;

   private:
    ExactEvaluator* ev_;
  };

  const Schema& s_;
  std::span<const double> obs_;
  std::vector<int> slot_;
  const std::uint32_t* context_ = nullptr;
  int depth_ = 0;  // active Level guards
};

}  // namespace

bool EvaluateConditionExact(const Expr& condition, int var_count, const Schema& schema,
                            std::span<const double> obs) {
  return ExactEvaluator(schema, obs, var_count).Cond(condition);
}

bool EvaluateExact(const Rule& rule, const Schema& schema, std::span<const double> obs) {
  return EvaluateConditionExact(*rule.when, rule.var_count, schema, obs);
}

std::uint32_t ExactForbidden(const std::vector<Rule>& rules, const Schema& schema,
                             std::span<const double> obs, std::vector<int>* fired) {
  std::uint32_t mask = 0;
  bool chained = false;
  for (const Rule& r : rules) chained = chained || r.tests != 0;
  if (!chained) {
    for (std::size_t i = 0; i < rules.size(); ++i) {
      if (!EvaluateExact(rules[i], schema, obs)) continue;
      for (int a : rules[i].actions) mask |= 1u << a;
      if (fired != nullptr) fired->push_back(static_cast<int>(i));
    }
    return mask;
  }
  // Stratum by stratum (strata.h): the rules of stratum k see the mask of the strata below,
  // which already holds the final decision for every action they test.
  std::string cycle;
  const std::optional<Strata> st = Stratify(rules, &cycle, &schema);
  if (!st) throw std::invalid_argument("ExactForbidden: rules depend on each other in a cycle: " +
                                       cycle);
  std::vector<char> fires(rules.size(), 0);
  for (const std::vector<int>& layer : st->order) {
    const std::uint32_t below = mask;
    for (int i : layer) {
      const Rule& r = rules[static_cast<std::size_t>(i)];
      if (!ExactEvaluator(schema, obs, r.var_count, &below).Cond(*r.when)) continue;
      fires[static_cast<std::size_t>(i)] = 1;
      for (int a : r.actions) mask |= 1u << a;
    }
  }
  if (fired != nullptr) {
    for (std::size_t i = 0; i < rules.size(); ++i) {
      if (fires[i]) fired->push_back(static_cast<int>(i));
    }
  }
  return mask;
}

}  // namespace rbs::rulebase
