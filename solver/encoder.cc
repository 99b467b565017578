#include "solver/encoder.h"

#include <algorithm>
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
  std::vector<int> full;
  for (const auto& row : schema_.rows()) full.push_back(row.slots);
  return Domain(full);
}

z3::expr Encoder::PresentAt(int row, int slot) {
  return vars_[static_cast<std::size_t>(PresentOffset(row, slot))] > ctx_.real_val("1/2");
}

z3::expr Encoder::Domain(const std::vector<int>& world, bool linear_only) {
  z3::expr_vector parts(ctx_);
  std::vector<bool> outside(static_cast<std::size_t>(schema_.size()), false);
  for (std::size_t r = 0; r < schema_.rows().size(); ++r) {
    const auto& row = schema_.rows()[r];
    if (!row.quantifiable) continue;
    for (int j = world.at(r); j < row.slots; ++j) {
      for (std::size_t k = 0; k < row.fields.size(); ++k) {
        outside[static_cast<std::size_t>(schema_.Offset(int(r), j, int(k)))] = true;
      }
    }
  }
  for (int i = 0; i < schema_.size(); ++i) {
    parts.push_back(outside[static_cast<std::size_t>(i)] ? vars_[i] == ctx_.real_val(0)
                                                         : DomainOf(i));
  }
  const bool was = abstract_;
  abstract_ = linear_only;  // quadratic invariants over the abstracted products
  for (const rulebase::Invariant& inv : schema_.invariants())
    parts.push_back(Invariant(inv, world));
  abstract_ = was;
  return z3::mk_and(parts);
}

z3::expr Encoder::Invariant(const rulebase::Invariant& inv, const std::vector<int>& world) {
  using rulebase::InvariantKind;
  z3::expr_vector parts(ctx_);
  const auto slots = [&](int r) {
    return schema_.rows()[static_cast<std::size_t>(r)].quantifiable ? world.at(r) : 1;
  };
  const auto var = [&](int r, int j, int k) { return vars_[schema_.Offset(r, j, k)]; };
  switch (inv.kind) {
    case InvariantKind::kAlways:
      parts.push_back(vars_[inv.offsets[0]] == ctx_.real_val(1));
      break;
    case InvariantKind::kOneHot: {
      z3::expr sum = ctx_.real_val(0);
      for (int o : inv.offsets) sum = sum + vars_[o];
      parts.push_back(sum == ctx_.real_val(1));
      break;
    }
    case InvariantKind::kUnitPair:
    case InvariantKind::kDisc: {
      const int r = inv.row_index;
      const bool group = schema_.rows()[static_cast<std::size_t>(r)].quantifiable;
      for (int j = 0; j < slots(r); ++j) {
        const int xo = schema_.Offset(r, j, inv.field_index[0]);
        const int yo = schema_.Offset(r, j, inv.field_index[1]);
        const z3::expr n = abstract_ ? Product(xo, xo) + Product(yo, yo)
                                     : vars_[xo] * vars_[xo] + vars_[yo] * vars_[yo];
        z3::expr fact = ctx_.bool_val(true);
        if (inv.kind == InvariantKind::kUnitPair) {
          const z3::expr tol = ctx_.real_val(RangeDecimal(inv.tolerance).c_str());
          fact = n >= 1 - tol && n <= 1 + tol;
        } else {
          const z3::expr rad = ctx_.real_val(RangeDecimal(inv.radius).c_str());
          fact = n <= rad * rad;
        }
        parts.push_back(group ? z3::implies(PresentAt(r, j), fact) : fact);
      }
      break;
    }
    case InvariantKind::kAbsentZero: {
      const int r = inv.row_index;
      const auto& row = schema_.rows()[static_cast<std::size_t>(r)];
      for (int j = 0; j < slots(r); ++j) {
        z3::expr_vector zero(ctx_);
        for (std::size_t k = 0; k < row.fields.size(); ++k) {
          zero.push_back(var(r, j, int(k)) == ctx_.real_val(0));
        }
        parts.push_back(z3::implies(!PresentAt(r, j), z3::mk_and(zero)));
      }
      break;
    }
    case InvariantKind::kPresentFirst:
      break;  // SlotOrder()
    case InvariantKind::kForward: {
      int o[4];
      for (int k = 0; k < 4; ++k) o[k] = schema_.Offset(inv.row_index, 0, inv.field_index[k]);
      const z3::expr along = abstract_ ? Product(o[0], o[2]) + Product(o[1], o[3])
                                       : vars_[o[0]] * vars_[o[2]] + vars_[o[1]] * vars_[o[3]];
      parts.push_back(along >= 0);
      break;
    }
  }
  return z3::mk_and(parts);
}

z3::expr Encoder::SlotOrder(const std::vector<int>& world) {
  z3::expr_vector parts(ctx_);
  for (const rulebase::Invariant& inv : schema_.invariants()) {
    if (inv.kind != rulebase::InvariantKind::kPresentFirst) continue;
    for (int j = 0; j + 1 < world.at(inv.row_index); ++j) {
      parts.push_back(z3::implies(PresentAt(inv.row_index, j + 1), PresentAt(inv.row_index, j)));
    }
  }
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

int Encoder::LeafOffset(const Expr& e, const std::vector<int>& env) const {
  if (e.op == Op::kFeature) return e.offset;
  if (e.op == Op::kSlotField) return schema_.Offset(e.row, env.at(e.var), e.field);
  return -1;
}

z3::expr Encoder::Product(int a, int b) {
  const std::pair<int, int> key{std::min(a, b), std::max(a, b)};
  const auto it = products_.find(key);
  if (it != products_.end()) return it->second;
  std::string name = "m!";
  name += std::to_string(key.first) + "!" + std::to_string(key.second);
  const z3::expr m = ctx_.real_const(name.c_str());
  const auto& fa = schema_.flat().at(key.first);
  const auto& fb = schema_.flat().at(key.second);
  double lo = 0, hi = 0;
  if (key.first == key.second) {
    hi = std::max(fa.lo * fa.lo, fa.hi * fa.hi);
    lo = (fa.lo <= 0 && fa.hi >= 0) ? 0.0 : std::min(fa.lo * fa.lo, fa.hi * fa.hi);
  } else {
    const double c[4] = {fa.lo * fb.lo, fa.lo * fb.hi, fa.hi * fb.lo, fa.hi * fb.hi};
    lo = *std::min_element(c, c + 4);
    hi = *std::max_element(c, c + 4);
  }
  // Products of range ends are exact in doubles for these ranges; widen by one part in 10^12
  // so that rounding can never cut off a real value.
  const double pad = 1e-12 * std::max(1.0, std::max(std::fabs(lo), std::fabs(hi)));
  product_bounds_.push_back(ctx_.real_val(ExactDecimal(lo - pad).c_str()) <= m &&
                            m <= ctx_.real_val(ExactDecimal(hi + pad).c_str()));
  products_.emplace(key, m);
  return m;
}

z3::expr Encoder::AbstractionBounds() {
  z3::expr_vector parts(ctx_);
  for (const auto& b : product_bounds_) parts.push_back(b);
  return z3::mk_and(parts);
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
    case Op::kMul:
      if (abstract_ && !ground_ && e.args.size() == 2) {
        const int a = LeafOffset(*e.args[0], env), b = LeafOffset(*e.args[1], env);
        if (a >= 0 && b >= 0) return Product(a, b);
      }
      [[fallthrough]];
    case Op::kAdd: {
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
