// Evaluation of a compiled shield: lazy, memoized per observation, slot loops over SoA.
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "rulebase/compiled.h"
#include "rulebase/invariants.h"

namespace rbs::rulebase {

namespace {

using Hot = CompiledShield::Hot;

// out[i] = f(a[i or 0], b[i or 0]) for i < w; a width-1 argument is broadcast.
template <class F>
inline void Map2(double* out, const double* a, int wa, const double* b, int wb, int w, F f) {
  if (wa == w && wb == w) {
    for (int i = 0; i < w; ++i) out[i] = f(a[i], b[i]);
  } else if (wa == w) {
    const double y = b[0];
    for (int i = 0; i < w; ++i) out[i] = f(a[i], y);
  } else if (wb == w) {
    const double x = a[0];
    for (int i = 0; i < w; ++i) out[i] = f(x, b[i]);
  } else {
    const double r = f(a[0], b[0]);
    for (int i = 0; i < w; ++i) out[i] = r;
  }
}

// Bits i < w where pred(a[i], b[i]) holds; a width-1 result is broadcast to all bits.
template <class P>
inline std::uint32_t Bits(const double* a, int wa, const double* b, int wb, int w, P pred) {
  if (w == 1) return pred(a[0], b[0]) ? ~0u : 0u;
  std::uint32_t m = 0;
  if (wa == w && wb == w) {
    for (int i = 0; i < w; ++i) m |= static_cast<std::uint32_t>(pred(a[i], b[i])) << i;
  } else if (wa == w) {
    const double y = b[0];
    for (int i = 0; i < w; ++i) m |= static_cast<std::uint32_t>(pred(a[i], y)) << i;
  } else {
    const double x = a[0];
    for (int i = 0; i < w; ++i) m |= static_cast<std::uint32_t>(pred(x, b[i])) << i;
  }
  return m;
}

// a OP b with the node's margin: relax over-approximates (true whenever the exact comparison
// could be true), !relax under-approximates. A NaN operand (which in-range observations cannot
// produce for a rule the checker accepted, ranges.h) answers "could be true" when relaxed and
// "not surely true" otherwise, so that a NaN makes the rule fire rather than go quiet: each
// relaxed predicate is the negation of a comparison that is false on NaN.
template <class Sink>
inline auto Compare(Op op, double eps, bool relax, Sink sink) {
  const double t = relax ? eps : -eps;
  switch (op) {
    case Op::kLt:
      if (relax) return sink([t](double x, double y) { return !(x - y >= t); });
      return sink([t](double x, double y) { return x - y < t; });
    case Op::kLe:
      if (relax) return sink([t](double x, double y) { return !(x - y > t); });
      return sink([t](double x, double y) { return x - y <= t; });
    case Op::kGt:
      if (relax) return sink([t](double x, double y) { return !(y - x >= t); });
      return sink([t](double x, double y) { return y - x < t; });
    case Op::kGe:
      if (relax) return sink([t](double x, double y) { return !(y - x > t); });
      return sink([t](double x, double y) { return y - x <= t; });
    case Op::kEq:
      if (relax) return sink([eps](double x, double y) { return !(std::fabs(x - y) > eps); });
      if (eps == 0) return sink([](double x, double y) { return x == y; });
      return sink([](double, double) { return false; });
    default:  // kNe
      if (relax && eps == 0) return sink([](double x, double y) { return !(x == y); });
      if (relax) return sink([](double, double) { return true; });
      return sink([eps](double x, double y) { return std::fabs(x - y) > eps; });
  }
}

}  // namespace

ShieldEvaluator::ShieldEvaluator(std::shared_ptr<const CompiledShield> shield) {
  Reset(std::move(shield));
}

void ShieldEvaluator::Reset(std::shared_ptr<const CompiledShield> shield) {
  if (!shield) throw std::invalid_argument("ShieldEvaluator: null compiled shield");
  shield_ = std::move(shield);
  s_ = shield_.get();
  all_forbidden_ = AllForbidden(s_->schema_);
  values_.assign(static_cast<std::size_t>(s_->value_count_), 0.0);
  masks_.assign(s_->nodes_.size(), 0);
  stamp_.assign(s_->nodes_.size(), 0);
  present_.assign(s_->row_slots_.size(), 0);
  int max_vars = 1;
  for (const Rule& r : s_->flat_) max_vars = std::max(max_vars, r.var_count);
  slot_.assign(static_cast<std::size_t>(max_vars), 0);
  epoch_ = 0;
  for (const Hot& n : s_->hot_) {
    if (n.op == Op::kConst) values_[static_cast<std::size_t>(n.value_base)] = n.constant;
  }
}

BadFeature ShieldEvaluator::Load(std::span<const double> obs) {
  if (static_cast<int>(obs.size()) != s_->schema_.size()) {
    throw std::invalid_argument("ShieldEvaluator: observation has " + std::to_string(obs.size()) +
                                " values, the schema has " +
                                std::to_string(s_->schema_.size()));
  }
  // The domain check, branch-free so that it vectorizes; NaN fails both comparisons.
  const std::size_t dim = obs.size();
  const double* lo = s_->lo_.data();
  const double* hi = s_->hi_.data();
  int inside = 1;
  for (std::size_t i = 0; i < dim; ++i) {
    inside &= static_cast<int>(obs[i] >= lo[i]) & static_cast<int>(obs[i] <= hi[i]);
  }
  if (!inside) {
    BadFeature bad;
    for (std::size_t i = 0; i < dim && bad.valid(); ++i) {
      if (!(obs[i] >= lo[i] && obs[i] <= hi[i])) bad = {static_cast<int>(i), obs[i]};
    }
    ++refused_;
    last_refused_ = bad;
    return bad;
  }
  if (check_invariants_ && !s_->schema_.invariants().empty()) {
    if (std::optional<std::string> why = CheckInvariants(s_->schema_, obs)) {
      BadFeature bad;
      bad.invariant = std::move(*why);
      ++refused_;
      last_refused_ = bad;
      return bad;
    }
  }
  obs_ = obs;
  const std::size_t n = s_->load_from_.size();
  const int* from = s_->load_from_.data();
  double* v = values_.data();
  for (std::size_t i = 0; i < n; ++i) v[i] = obs[static_cast<std::size_t>(from[i])];
  for (std::size_t r = 0; r < present_.size(); ++r) {
    const int p = s_->present_load_[r];
    if (p < 0) continue;
    std::uint32_t m = 0;
    for (int k = 0; k < s_->row_slots_[r]; ++k) m |= static_cast<std::uint32_t>(v[p + k] > 0.5) << k;
    present_[r] = m;
  }
  if (++epoch_ == 0) {  // wrapped: forget every stamp
    std::fill(stamp_.begin(), stamp_.end(), 0);
    epoch_ = 1;
  }
  return {};
}

const double* ShieldEvaluator::Values(int id) {
  const Hot& n = s_->hot_[static_cast<std::size_t>(id)];
  double* out = values_.data() + n.value_base;
  std::uint32_t& stamp = stamp_[static_cast<std::size_t>(id)];
  if (stamp == epoch_ || n.op == Op::kConst || n.op == Op::kFeature || n.op == Op::kSlotField) {
    return out;
  }
  const int w = n.width;
  const int* args = s_->hot_args_.data() + n.arg_begin;
  auto arg = [&](int i, int* width) {
    const int a = args[i];
    *width = s_->hot_[static_cast<std::size_t>(a)].width;
    return Values(a);
  };
  int wa = 1, wb = 1;
  switch (n.op) {
    case Op::kNeg: case Op::kAbs: {
      const double* a = arg(0, &wa);
      if (n.op == Op::kNeg) {
        for (int i = 0; i < w; ++i) out[i] = -a[wa == w ? i : 0];
      } else {
        for (int i = 0; i < w; ++i) out[i] = std::fabs(a[wa == w ? i : 0]);
      }
      break;
    }
    case Op::kAdd: case Op::kSub: case Op::kMul: case Op::kDiv: {
      const double* a = arg(0, &wa);
      const double* b = arg(1, &wb);
      switch (n.op) {
        case Op::kAdd: Map2(out, a, wa, b, wb, w, [](double x, double y) { return x + y; }); break;
        case Op::kSub: Map2(out, a, wa, b, wb, w, [](double x, double y) { return x - y; }); break;
        case Op::kMul: Map2(out, a, wa, b, wb, w, [](double x, double y) { return x * y; }); break;
        default: Map2(out, a, wa, b, wb, w, [](double x, double y) { return x / y; }); break;
      }
      break;
    }
    case Op::kPow: {
      const double* a = arg(0, &wa);
      for (int i = 0; i < w; ++i) {
        const double x = a[wa == w ? i : 0];
        double r = n.exponent == 0 ? 1.0 : x;
        for (int k = 1; k < n.exponent; ++k) r *= x;  // left to right, as the margin assumes
        out[i] = r;
      }
      break;
    }
    case Op::kMin: case Op::kMax: {
      const double* a = arg(0, &wa);
      for (int i = 0; i < w; ++i) out[i] = a[wa == w ? i : 0];
      for (int j = 1; j < n.arg_count; ++j) {
        const double* b = arg(j, &wb);
        if (n.op == Op::kMin) {
          for (int i = 0; i < w; ++i) out[i] = std::fmin(out[i], b[wb == w ? i : 0]);
        } else {
          for (int i = 0; i < w; ++i) out[i] = std::fmax(out[i], b[wb == w ? i : 0]);
        }
      }
      break;
    }
    default: throw std::logic_error("ShieldEvaluator: not a number node");
  }
  stamp = epoch_;
  return out;
}

std::uint32_t ShieldEvaluator::Mask(int id) {
  std::uint32_t& stamp = stamp_[static_cast<std::size_t>(id)];
  std::uint32_t& memo = masks_[static_cast<std::size_t>(id)];
  if (stamp == epoch_) return memo;
  const Hot& n = s_->hot_[static_cast<std::size_t>(id)];
  const int* args = s_->hot_args_.data() + n.arg_begin;
  const int w = n.width;
  // Slots that still matter for an early exit (absent slots never do).
  const std::uint32_t live = n.scope < 0 ? ~0u : present_[static_cast<std::size_t>(n.scope)];
  std::uint32_t m = 0;
  switch (n.op) {
    case Op::kBool: m = n.constant != 0 ? ~0u : 0u; break;
    case Op::kBoolFeature: m = values_[static_cast<std::size_t>(n.load)] > 0.5 ? ~0u : 0u; break;
    case Op::kBoolSlotField: {
      const double* v = values_.data() + n.load;
      for (int i = 0; i < w; ++i) m |= static_cast<std::uint32_t>(v[i] > 0.5) << i;
      break;
    }
    case Op::kNot: m = ~Mask(args[0]); break;
    case Op::kAnd:
      m = ~0u;
      for (int k = 0; k < n.arg_count; ++k) {
        m &= Mask(args[k]);
        if ((m & live) == 0) break;
      }
      break;
    case Op::kOr:
      for (int k = 0; k < n.arg_count; ++k) {
        m |= Mask(args[k]);
        if ((~m & live) == 0) break;
      }
      break;
    case Op::kExists: case Op::kForall: {
      const std::uint32_t present = present_[static_cast<std::size_t>(n.load)];
      const std::uint32_t body = Mask(args[0]);
      const bool exists = n.op == Op::kExists;
      if (n.scope < 0) {
        m = (exists ? (body & present) != 0 : (~body & present) == 0) ? ~0u : 0u;
      } else {  // the body depends on an outer variable of another row
        m = exists ? (present != 0 ? body : 0u) : (present == 0 ? ~0u : body);
      }
      break;
    }
    default: {  // comparisons
      const int wa = s_->hot_[static_cast<std::size_t>(args[0])].width;
      const int wb = s_->hot_[static_cast<std::size_t>(args[1])].width;
      const double* a = Values(args[0]);
      const double* b = Values(args[1]);
      m = Compare(n.op, n.eps, n.relax, [&](auto pred) { return Bits(a, wa, b, wb, w, pred); });
      break;
    }
  }
  stamp = epoch_;
  memo = m;
  return m;
}

bool ShieldEvaluator::Fires(int rule) {
  const auto& cr = s_->compiled_[static_cast<std::size_t>(rule)];
  if (cr.slow != nullptr) return SlowCond(*cr.slow, true);
  return Mask(cr.root) != 0;
}

bool ShieldEvaluator::GuardHolds(int guard, int guard_row) {
  if (guard < 0) return true;
  const std::uint32_t m = Mask(guard);
  return guard_row < 0 ? m != 0 : (m & present_[static_cast<std::size_t>(guard_row)]) != 0;
}

std::uint32_t ShieldEvaluator::Forbidden(std::span<const double> obs) {
  if (!Load(obs).valid()) return all_forbidden_;
  std::uint32_t mask = 0;
  const int actions = static_cast<int>(s_->groups_.size());
  for (int a = 0; a < actions; ++a) {
    for (const CompiledShield::Group& g : s_->groups_[static_cast<std::size_t>(a)]) {
      if (!GuardHolds(g.guard, g.guard_row)) continue;
      for (int r : g.rules) {
        if (Fires(r)) {
          mask |= 1u << a;
          goto next_action;
        }
      }
    }
  next_action:;
  }
  return mask;
}

ShieldResult ShieldEvaluator::Evaluate(std::span<const double> obs, bool all_rules) {
  ShieldResult out;
  Evaluate(obs, all_rules, &out);
  return out;
}

void ShieldEvaluator::Evaluate(std::span<const double> obs, bool all_rules, ShieldResult* result) {
  ShieldResult& out = *result;
  out.forbidden = 0;
  out.fired.clear();
  out.bad_input = Load(obs);
  if (!out.bad_input.valid()) {
    out.forbidden = all_forbidden_;
    return;
  }
  if (!all_rules) {
    const int actions = static_cast<int>(s_->groups_.size());
    for (int a = 0; a < actions; ++a) {
      for (const CompiledShield::Group& g : s_->groups_[static_cast<std::size_t>(a)]) {
        if (!GuardHolds(g.guard, g.guard_row)) continue;
        for (int r : g.rules) {
          if (!Fires(r)) continue;
          out.forbidden |= 1u << a;
          if (std::find(out.fired.begin(), out.fired.end(), r) == out.fired.end()) {
            out.fired.push_back(r);
          }
          goto next_action;
        }
      }
    next_action:;
    }
    return;
  }
  for (int r = 0; r < static_cast<int>(s_->rules_.size()); ++r) {
    const auto& cr = s_->compiled_[static_cast<std::size_t>(r)];
    if (!GuardHolds(cr.guard, cr.guard_row) || !Fires(r)) continue;
    out.fired.push_back(r);
    for (int a : s_->rules_[static_cast<std::size_t>(r)].actions) out.forbidden |= 1u << a;
  }
}

void ShieldEvaluator::ForbiddenBatch(std::span<const double> obs, int count,
                                     std::span<std::uint32_t> out, std::vector<BadRow>* bad) {
  const std::size_t n = static_cast<std::size_t>(s_->schema_.size());
  if (count < 0 || obs.size() != n * static_cast<std::size_t>(count) ||
      out.size() < static_cast<std::size_t>(count)) {
    throw std::invalid_argument("ShieldEvaluator::ForbiddenBatch: sizes do not match");
  }
  if (bad != nullptr) bad->clear();
  for (int i = 0; i < count; ++i) {
    const std::int64_t before = refused_;
    out[static_cast<std::size_t>(i)] = Forbidden(obs.subspan(i * n, n));
    if (bad != nullptr && refused_ != before) bad->push_back({i, last_refused_});
  }
}

// ---- slow path: tree walking with the same margins ----

double ShieldEvaluator::SlowEps(const Expr* e) const {
  const auto& v = s_->slow_eps_;
  auto it = std::lower_bound(v.begin(), v.end(), std::make_pair(e, -1.0));
  if (it == v.end() || it->first != e) throw std::logic_error("slow path: missing margin");
  return it->second;
}

double ShieldEvaluator::SlowNum(const Expr& e) {
  switch (e.op) {
    case Op::kConst: return e.value.value;
    case Op::kFeature: return obs_[static_cast<std::size_t>(e.offset)];
    case Op::kSlotField:
      return obs_[static_cast<std::size_t>(
          s_->schema_.Offset(e.row, slot_[static_cast<std::size_t>(e.var)], e.field))];
    case Op::kNeg: return -SlowNum(*e.args[0]);
    case Op::kAdd: return SlowNum(*e.args[0]) + SlowNum(*e.args[1]);
    case Op::kSub: return SlowNum(*e.args[0]) - SlowNum(*e.args[1]);
    case Op::kMul: return SlowNum(*e.args[0]) * SlowNum(*e.args[1]);
    case Op::kDiv: return SlowNum(*e.args[0]) / SlowNum(*e.args[1]);
    case Op::kPow: {
      const double x = SlowNum(*e.args[0]);
      double r = e.exponent == 0 ? 1.0 : x;
      for (int k = 1; k < e.exponent; ++k) r *= x;
      return r;
    }
    case Op::kAbs: return std::fabs(SlowNum(*e.args[0]));
    case Op::kMin: case Op::kMax: {
      double r = SlowNum(*e.args[0]);
      for (std::size_t i = 1; i < e.args.size(); ++i) {
        const double x = SlowNum(*e.args[i]);
        r = e.op == Op::kMin ? std::fmin(r, x) : std::fmax(r, x);
      }
      return r;
    }
    default: throw std::logic_error("slow path: not a number");
  }
}

bool ShieldEvaluator::SlowCond(const Expr& e, bool relax) {
  switch (e.op) {
    case Op::kBool: return e.bool_value;
    case Op::kBoolFeature: return obs_[static_cast<std::size_t>(e.offset)] > 0.5;
    case Op::kBoolSlotField:
      return obs_[static_cast<std::size_t>(s_->schema_.Offset(
                 e.row, slot_[static_cast<std::size_t>(e.var)], e.field))] > 0.5;
    case Op::kNot: return !SlowCond(*e.args[0], !relax);
    case Op::kAnd:
      for (const ExprPtr& a : e.args) {
        if (!SlowCond(*a, relax)) return false;
      }
      return true;
    case Op::kOr:
      for (const ExprPtr& a : e.args) {
        if (SlowCond(*a, relax)) return true;
      }
      return false;
    case Op::kExists: case Op::kForall: {
      const bool exists = e.op == Op::kExists;
      const std::uint32_t present = present_[static_cast<std::size_t>(e.row)];
      const int saved = slot_[static_cast<std::size_t>(e.var)];
      bool result = !exists;
      for (int k = 0; k < s_->row_slots_[static_cast<std::size_t>(e.row)]; ++k) {
        if (!((present >> k) & 1u)) continue;
        slot_[static_cast<std::size_t>(e.var)] = k;
        if (SlowCond(*e.args[0], relax) == exists) {
          result = exists;
          break;
        }
      }
      slot_[static_cast<std::size_t>(e.var)] = saved;
      return result;
    }
    default: {
      const double a = SlowNum(*e.args[0]), b = SlowNum(*e.args[1]);
      return Compare(e.op, SlowEps(&e), relax, [&](auto pred) { return pred(a, b); });
    }
  }
}

}  // namespace rbs::rulebase
