#include "rulebase/deadlock.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "rulebase/ranges.h"

namespace rbs::rulebase {

DeadlockChoice ChooseInDeadlock(const std::vector<Rule>& rules, std::span<const int> fired,
                                std::uint32_t valid) {
  std::array<int, 32> worst;
  worst.fill(-1);
  for (int i : fired) {
    const Rule& r = rules.at(static_cast<std::size_t>(i));
    for (int a : r.actions) {
      if (a >= 0 && a < 32) worst[static_cast<std::size_t>(a)] = std::max(worst[a], r.severity);
    }
  }
  DeadlockChoice c;
  c.valid = valid;
  for (int a = 0; a < 32; ++a) {
    if ((valid >> a & 1u) == 0) continue;
    const int s = worst[static_cast<std::size_t>(a)];
    if (c.allowed == 0 || s < c.severity) {
      c.allowed = std::uint32_t{1} << a;
      c.severity = s;
    } else if (s == c.severity) {
      c.allowed |= std::uint32_t{1} << a;
    }
  }
  return c;
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The robustness walk of ViolationDepth (deadlock.h), in doubles.
class Depth {
 public:
  Depth(const Schema& schema, std::span<const double> obs, int var_count, std::uint32_t context)
      : schema_(schema),
        obs_(obs),
        slot_(static_cast<std::size_t>(std::max(var_count, 0)), -1),
        context_(context) {}

  double Cond(const Expr& e) {
    switch (e.op) {
      case Op::kBool: return e.bool_value ? kInf : -kInf;
      case Op::kBoolFeature: case Op::kBoolSlotField: return Value(e) > 0.5 ? kInf : -kInf;
      case Op::kForbidden: return (context_ >> e.action & 1u) != 0 ? kInf : -kInf;
      case Op::kNot: return -Cond(*e.args[0]);
      case Op::kAnd: case Op::kOr: {
        double r = e.op == Op::kAnd ? kInf : -kInf;
        for (const ExprPtr& a : e.args) {
          const double x = Cond(*a);
          r = e.op == Op::kAnd ? std::min(r, x) : std::max(r, x);
        }
        return r;
      }
      case Op::kExists: case Op::kForall: {
        const bool exists = e.op == Op::kExists;
        const RowSpec& row = schema_.rows()[static_cast<std::size_t>(e.row)];
        const int present = schema_.FieldIndex(e.row, "present");
        double r = exists ? -kInf : kInf;
        for (int k = 0; k < row.slots; ++k) {
          if (!(obs_[static_cast<std::size_t>(schema_.Offset(e.row, k, present))] > 0.5)) continue;
          slot_.at(static_cast<std::size_t>(e.var)) = k;
          const double x = Cond(*e.args[0]);
          r = exists ? std::max(r, x) : std::min(r, x);
        }
        return r;
      }
      case Op::kLt: case Op::kLe: case Op::kGt: case Op::kGe: case Op::kEq: case Op::kNe:
        return Compare(e);
      default: return -kInf;
    }
  }

 private:
  double Compare(const Expr& e) {
    const double a = Num(*e.args[0]), b = Num(*e.args[1]);
    const ValueBound ba = NumberBound(schema_, *e.args[0]), bb = NumberBound(schema_, *e.args[1]);
    double w = (ba.hi - ba.lo) + (bb.hi - bb.lo);
    if (!(w > 0) || !std::isfinite(w)) w = 1;
    const double d = (b - a) / w;  // > 0: a < b
    switch (e.op) {
      case Op::kLt: case Op::kLe: return d;
      case Op::kGt: case Op::kGe: return -d;
      case Op::kEq: return -std::fabs(d);
      case Op::kNe: return std::fabs(d);
      default: return -kInf;
    }
  }

  double Value(const Expr& e) const {
    if (e.op == Op::kFeature || e.op == Op::kBoolFeature) {
      return obs_[static_cast<std::size_t>(e.offset)];
    }
    const int k = slot_.at(static_cast<std::size_t>(e.var));
    return k < 0 ? 0.0 : obs_[static_cast<std::size_t>(schema_.Offset(e.row, k, e.field))];
  }

  double Num(const Expr& e) {
    switch (e.op) {
      case Op::kConst: return e.value.value;
      case Op::kFeature: case Op::kSlotField: return Value(e);
      case Op::kNeg: return -Num(*e.args[0]);
      case Op::kAdd: return Num(*e.args[0]) + Num(*e.args[1]);
      case Op::kSub: return Num(*e.args[0]) - Num(*e.args[1]);
      case Op::kMul: return Num(*e.args[0]) * Num(*e.args[1]);
      case Op::kDiv: return Num(*e.args[0]) / Num(*e.args[1]);
      case Op::kPow: {
        const double x = Num(*e.args[0]);
        double r = 1;
        for (int k = 0; k < e.exponent; ++k) r *= x;
        return r;
      }
      case Op::kAbs: return std::fabs(Num(*e.args[0]));
      case Op::kMin: case Op::kMax: {
        double r = Num(*e.args[0]);
        for (std::size_t i = 1; i < e.args.size(); ++i) {
          const double x = Num(*e.args[i]);
          r = e.op == Op::kMin ? std::fmin(r, x) : std::fmax(r, x);
        }
        return r;
      }
      default: return 0;
    }
  }

  const Schema& schema_;
  std::span<const double> obs_;
  std::vector<int> slot_;
  std::uint32_t context_;
};

}  // namespace

double ViolationDepth(const Rule& rule, const Schema& schema, std::span<const double> obs,
                      std::uint32_t forbidden) {
  if (static_cast<int>(obs.size()) != schema.size()) {
    throw std::invalid_argument("ViolationDepth: observation has " + std::to_string(obs.size()) +
                                " values, schema has " + std::to_string(schema.size()));
  }
  Depth walk(schema, obs, rule.var_count, forbidden);
  return walk.Cond(*rule.when);
}

int LeastViolated(const std::vector<Rule>& rules, std::span<const int> fired,
                  const Schema& schema, std::span<const double> obs, std::uint32_t among,
                  int prefer, double* depth) {
  std::array<double, 32> worst;
  worst.fill(-kInf);
  std::uint32_t context = 0;  // what the fired rules forbid: chained atoms read it
  for (int i : fired) {
    for (int a : rules.at(static_cast<std::size_t>(i)).actions) {
      if (a >= 0 && a < 32) context |= std::uint32_t{1} << a;
    }
  }
  for (int i : fired) {
    const Rule& r = rules.at(static_cast<std::size_t>(i));
    bool counts = false;
    for (int a : r.actions) counts = counts || (a >= 0 && a < 32 && (among >> a & 1u));
    if (!counts) continue;
    const double d = ViolationDepth(r, schema, obs, context);
    for (int a : r.actions) {
      if (a >= 0 && a < 32) worst[static_cast<std::size_t>(a)] = std::max(worst[a], d);
    }
  }
  int best = prefer >= 0 && prefer < 32 && (among >> prefer & 1u) ? prefer : -1;
  for (int a = 0; a < 32; ++a) {
    if ((among >> a & 1u) == 0) continue;
    if (best < 0 || worst[static_cast<std::size_t>(a)] < worst[static_cast<std::size_t>(best)]) {
      best = a;
    }
  }
  if (depth != nullptr) *depth = best < 0 ? -kInf : worst[static_cast<std::size_t>(best)];
  return best;
}

std::string DescribeChoice(const DeadlockChoice& choice, const Schema& schema) {
  std::string out;
  for (int a = 0; a < schema.action_count() && a < 32; ++a) {
    if ((choice.allowed >> a & 1u) == 0) continue;
    out += (out.empty() ? "" : ", ") + schema.actions()[static_cast<std::size_t>(a)];
  }
  if (out.empty()) return "no action";
  return out + " (severity " + std::to_string(choice.severity) + ")";
}

}  // namespace rbs::rulebase
