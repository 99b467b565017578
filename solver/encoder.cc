#include "solver/encoder.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

namespace rbs::solver {

using rulebase::Expr;
using rulebase::Op;

std::string ExactDecimal(double v) {
  if (!std::isfinite(v)) throw std::invalid_argument("ExactDecimal: non-finite value");
  // glibc prints the exact binary value; 1100 digits cover the smallest subnormal.
  std::vector<char> buf(1500);
  std::snprintf(buf.data(), buf.size(), "%.1100f", v);
  std::string s(buf.data());
  while (!s.empty() && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  if (s == "-0") s = "0";
  return s;
}

Encoder::Encoder(z3::context& ctx, const rulebase::Schema& schema) : ctx_(ctx), schema_(schema) {
  vars_.reserve(schema.size());
  for (int i = 0; i < schema.size(); ++i) {
    std::string name = "f";  // (not "f" + to_string: GCC 12 -Wrestrict false positive)
    name += std::to_string(i);
    vars_.push_back(ctx_.real_const(name.c_str()));
  }
  for (size_t r = 0; r < schema.rows().size(); ++r) {
    present_field_.push_back(schema.FieldIndex(static_cast<int>(r), "present"));
  }
}

z3::expr Encoder::Var(int offset) { return vars_.at(offset); }

namespace {

// The shortest decimal that reads back as `v` (schema ranges are meant as the decimals written
// in the schema file); the exact binary value when that needs an exponent.
std::string RangeDecimal(double v) {
  for (int p = 1; p <= 17; ++p) {
    char b[64];
    std::snprintf(b, sizeof b, "%.*g", p, v);
    if (std::strtod(b, nullptr) == v) {
      if (std::string(b).find('e') == std::string::npos) return b;
      break;
    }
  }
  return ExactDecimal(v);
}

}  // namespace

z3::expr Encoder::DomainOf(int offset) {
  const rulebase::FlatFeature& f = schema_.flat().at(offset);
  const z3::expr x = vars_[offset];
  if (f.type == rulebase::FeatureType::kBool) return x == ctx_.real_val(0) || x == ctx_.real_val(1);
  return ctx_.real_val(RangeDecimal(f.lo).c_str()) <= x &&
         x <= ctx_.real_val(RangeDecimal(f.hi).c_str());
}

z3::expr Encoder::Domain() {
  z3::expr_vector parts(ctx_);
  for (int i = 0; i < schema_.size(); ++i) parts.push_back(DomainOf(i));
  return z3::mk_and(parts);
}

int Encoder::PresentOffset(int row, int slot) const {
  const int field = present_field_.at(row);
  if (field < 0) throw std::logic_error("row without a present field: " + schema_.rows()[row].name);
  return schema_.Offset(row, slot, field);
}

z3::expr Encoder::Condition(const Expr& condition, const std::vector<int>& world) {
  world_ = &world;
  begin_ = nullptr;
  ground_ = nullptr;
  std::vector<int> env;
  return Cond(condition, env);
}

z3::expr Encoder::Condition(const Expr& condition, const std::vector<int>& world,
                            const std::vector<int>& begin) {
  world_ = &world;
  begin_ = &begin;
  ground_ = nullptr;
  std::vector<int> env;
  z3::expr e = Cond(condition, env);
  begin_ = nullptr;
  return e;
}

bool Encoder::EvaluateGround(const Expr& condition, std::span<const double> observation) {
  if (static_cast<int>(observation.size()) != schema_.size()) {
    throw std::invalid_argument("observation has " + std::to_string(observation.size()) +
                                " features, the schema " + std::to_string(schema_.size()));
  }
  std::vector<z3::expr> values;
  values.reserve(observation.size());
  for (double v : observation) values.push_back(ctx_.real_val(ExactDecimal(v).c_str()));
  return EvaluateGround(condition, values);
}

bool Encoder::EvaluateGround(const Expr& condition, const std::vector<z3::expr>& values) {
  std::vector<int> full;
  for (const auto& row : schema_.rows()) full.push_back(row.slots);
  world_ = &full;
  begin_ = nullptr;
  ground_ = &values;
  std::vector<int> env;
  const z3::expr e = Cond(condition, env).simplify();
  ground_ = nullptr;
  world_ = nullptr;
  if (e.is_true()) return true;
  if (e.is_false()) return false;
  throw std::logic_error("ground condition did not simplify to a truth value: " + e.to_string());
}

z3::expr Encoder::Leaf(int offset) { return ground_ ? (*ground_)[offset] : vars_[offset]; }

z3::expr Encoder::Rat(const rulebase::Rational& r) {
  const std::string s = r.den == "1" ? r.num : r.num + "/" + r.den;
  return ctx_.real_val(s.c_str());
}

z3::expr Encoder::Cmp(const Expr& e, std::vector<int>& env) {
  const z3::expr a = Num(*e.args[0], env);
  const z3::expr b = Num(*e.args[1], env);
  switch (e.op) {
    case Op::kLt:
      return a < b;
    case Op::kLe:
      return a <= b;
    case Op::kGt:
      return a > b;
    case Op::kGe:
      return a >= b;
    case Op::kEq:
      return a == b;
    default:
      return a != b;
  }
}

z3::expr Encoder::Cond(const Expr& e, std::vector<int>& env) {
  const z3::expr half = ctx_.real_val("1/2");
  switch (e.op) {
    case Op::kBool:
      return ctx_.bool_val(e.bool_value);
    case Op::kBoolFeature:
      return Leaf(e.offset) > half;
    case Op::kBoolSlotField:
      return Leaf(schema_.Offset(e.row, env.at(e.var), e.field)) > half;
    case Op::kLt:
    case Op::kLe:
    case Op::kGt:
    case Op::kGe:
    case Op::kEq:
    case Op::kNe:
      return Cmp(e, env);
    case Op::kAnd:
    case Op::kOr: {
      z3::expr_vector parts(ctx_);
      for (const auto& a : e.args) parts.push_back(Cond(*a, env));
      return e.op == Op::kAnd ? z3::mk_and(parts) : z3::mk_or(parts);
    }
    case Op::kNot:
      return !Cond(*e.args[0], env);
    case Op::kExists:
    case Op::kForall: {
      if (static_cast<int>(env.size()) <= e.var) env.resize(e.var + 1, -1);
      z3::expr_vector parts(ctx_);
      const int first = begin_ ? begin_->at(e.row) : 0;
      const int slots = world_->at(e.row);
      for (int j = first; j < first + slots; ++j) {
        env[e.var] = j;
        const z3::expr present = Leaf(PresentOffset(e.row, j)) > half;
        const z3::expr body = Cond(*e.args[0], env);
        parts.push_back(e.op == Op::kExists ? (present && body) : (!present || body));
      }
      env[e.var] = -1;
      if (parts.empty()) return ctx_.bool_val(e.op == Op::kForall);
      return e.op == Op::kExists ? z3::mk_or(parts) : z3::mk_and(parts);
    }
    default:
      throw std::logic_error("number used as a condition in a checked rule");
  }
}

z3::expr Encoder::Num(const Expr& e, std::vector<int>& env) {
  switch (e.op) {
    case Op::kConst:
      return Rat(e.value);
    case Op::kFeature:
      return Leaf(e.offset);
    case Op::kSlotField:
      return Leaf(schema_.Offset(e.row, env.at(e.var), e.field));
    case Op::kNeg:
      return -Num(*e.args[0], env);
    case Op::kAdd:
    case Op::kMul: {
      z3::expr acc = Num(*e.args[0], env);
      for (size_t i = 1; i < e.args.size(); ++i) {
        acc = e.op == Op::kAdd ? acc + Num(*e.args[i], env) : acc * Num(*e.args[i], env);
      }
      return acc;
    }
    case Op::kSub: {
      z3::expr acc = Num(*e.args[0], env);
      for (size_t i = 1; i < e.args.size(); ++i) acc = acc - Num(*e.args[i], env);
      return acc;
    }
    case Op::kDiv: {
      // The divisor is a constant expression: fold it to a numeral so the term stays linear.
      const z3::expr d = Num(*e.args[1], env).simplify();
      if (d.is_numeral() && d.get_decimal_string(0) != "0") {
        return Num(*e.args[0], env) * (ctx_.real_val(1) / d).simplify();
      }
      return Num(*e.args[0], env) / d;
    }
    case Op::kPow: {
      const z3::expr base = Num(*e.args[0], env);
      if (e.exponent == 0) return ctx_.real_val(1);
      z3::expr acc = base;
      for (int i = 1; i < e.exponent; ++i) acc = acc * base;
      return acc;
    }
    case Op::kAbs: {
      const z3::expr a = Num(*e.args[0], env);
      return z3::ite(a >= 0, a, -a);
    }
    case Op::kMin:
    case Op::kMax: {
      z3::expr acc = Num(*e.args[0], env);
      for (size_t i = 1; i < e.args.size(); ++i) {
        const z3::expr b = Num(*e.args[i], env);
        acc = e.op == Op::kMin ? z3::ite(acc <= b, acc, b) : z3::ite(acc >= b, acc, b);
      }
      return acc;
    }
    default:
      throw std::logic_error("condition used as a number in a checked rule");
  }
}

}  // namespace rbs::solver
