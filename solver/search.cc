// The state search of search.h: robustness scores, a sampler that stays inside the domain, and
// a stochastic hill climb with restarts.
#include "solver/search.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <unordered_map>

#include "rulebase/eval_exact.h"
#include "rulebase/invariants.h"

namespace rbs::solver {

using rulebase::Expr;
using rulebase::FeatureType;
using rulebase::InvariantKind;
using rulebase::Op;
using rulebase::Schema;

namespace {

constexpr double kNoSlot = 1e3;  // robustness of `exists` over no present slot (negated: forall)
constexpr double kPi = 3.14159265358979323846;

// ---- robustness -----------------------------------------------------------------------------

// Where each row lives in the flat observation.
struct Layout {
  explicit Layout(const Schema& s) {
    for (std::size_t r = 0; r < s.rows().size(); ++r) {
      present.push_back(s.FieldIndex(static_cast<int>(r), "present"));
      base.push_back(s.Offset(static_cast<int>(r), 0, 0));
      width.push_back(static_cast<int>(s.rows()[r].fields.size()));
    }
  }
  std::vector<int> present, base, width;  // per row: `present` field, slot 0 offset, fields
};

class Robust {
 public:
  Robust(const Schema& s, const Layout& layout, std::span<const double> obs)
      : s_(s),
        present_(layout.present),
        base_(layout.base),
        width_(layout.width),
        obs_(obs.data()) {
    slot_.assign(8, 0);
  }

  // Per-slot caching of quantifier bodies (Scorer): `ids` numbers the cacheable quantifiers
  // (bodies without a nested quantifier); `in` holds the body values of the state the
  // candidate came from, valid where `dirty` (per row and slot, laid out by Layout::base /
  // width... see Scorer) is 0 and `all_dirty` is false; `out` receives this state's values.
  struct Cache {
    const std::unordered_map<const Expr*, int>* ids = nullptr;
    const std::vector<int>* slot_base = nullptr;  // per row: first index into `dirty`
    int slots_total = 0;
    const double* in = nullptr;
    double* out = nullptr;
    const std::vector<char>* dirty = nullptr;
    bool all_dirty = true;
  };
  void SetCache(const Cache* c) { cache_ = c; }

  double Cond(const Expr& e) {
    switch (e.op) {
      case Op::kBool:
        return e.bool_value ? kNoSlot : -kNoSlot;
      case Op::kBoolFeature:
        return obs_[e.offset] > 0.5 ? 1.0 : -1.0;
      case Op::kBoolSlotField:
        return Field(e) > 0.5 ? 1.0 : -1.0;
      case Op::kLt:
      case Op::kLe:
        return Num(*e.args[1]) - Num(*e.args[0]);
      case Op::kGt:
      case Op::kGe:
        return Num(*e.args[0]) - Num(*e.args[1]);
      case Op::kEq:
        return -std::fabs(Num(*e.args[0]) - Num(*e.args[1]));
      case Op::kNe:
        return std::fabs(Num(*e.args[0]) - Num(*e.args[1]));
      case Op::kAnd: {
        double r = std::numeric_limits<double>::infinity();
        for (const auto& a : e.args) r = std::min(r, Cond(*a));
        return r;
      }
      case Op::kOr: {
        double r = -std::numeric_limits<double>::infinity();
        for (const auto& a : e.args) r = std::max(r, Cond(*a));
        return r;
      }
      case Op::kNot:
        return -Cond(*e.args[0]);
      case Op::kExists:
      case Op::kForall: {
        const bool exists = e.op == Op::kExists;
        const rulebase::RowSpec& row = s_.rows()[static_cast<std::size_t>(e.row)];
        const int pf = present_[static_cast<std::size_t>(e.row)];
        double r = exists ? -kNoSlot : kNoSlot;
        int best = -1;
        if (static_cast<int>(slot_.size()) <= e.var)
          slot_.resize(static_cast<std::size_t>(e.var) + 1);
        ++depth_;
        const int base = base_[static_cast<std::size_t>(e.row)];
        const int width = width_[static_cast<std::size_t>(e.row)];
        int qid = -1;
        if (cache_ != nullptr && depth_ == 1) {
          const auto it = cache_->ids->find(&e);
          if (it != cache_->ids->end()) qid = it->second;
        }
        for (int j = 0; j < row.slots; ++j) {
          if (!(obs_[base + j * width + pf] > 0.5)) continue;
          slot_[static_cast<std::size_t>(e.var)] = j;
          double b;
          if (qid >= 0) {
            const int k = (*cache_->slot_base)[static_cast<std::size_t>(e.row)] + j;
            const std::size_t at = static_cast<std::size_t>(qid * cache_->slots_total + k);
            if (!cache_->all_dirty && !(*cache_->dirty)[static_cast<std::size_t>(k)]) {
              b = cache_->in[at];
            } else {
              b = Cond(*e.args[0]);
            }
            cache_->out[at] = b;
          } else {
            b = Cond(*e.args[0]);
          }
          if (exists ? b > r : b < r) best = j;
          r = exists ? std::max(r, b) : std::min(r, b);
        }
        --depth_;
        if (depth_ == 0 && focus_row < 0) {
          focus_row = e.row;
          focus_slot = best;
        }
        return r;
      }
      default:
        return -kNoSlot;  // a number where a condition belongs: never in a checked rule
    }
  }

  // The outermost quantifier met by the last evaluations (reset to -1 by the caller): its row
  // and the slot that decided it (-1 when no slot was present).
  int focus_row = -1;
  int focus_slot = -1;

  double Num(const Expr& e) {
    switch (e.op) {
      case Op::kConst:
        return e.value.value;
      case Op::kFeature:
        return obs_[e.offset];
      case Op::kSlotField:
        return Field(e);
      case Op::kNeg:
        return -Num(*e.args[0]);
      case Op::kAdd:
      case Op::kSub:
      case Op::kMul: {
        double acc = Num(*e.args[0]);
        for (std::size_t i = 1; i < e.args.size(); ++i) {
          const double b = Num(*e.args[i]);
          acc = e.op == Op::kAdd ? acc + b : e.op == Op::kSub ? acc - b : acc * b;
        }
        return acc;
      }
      case Op::kDiv:
        return Num(*e.args[0]) / Num(*e.args[1]);
      case Op::kPow: {
        const double b = Num(*e.args[0]);
        double acc = 1.0;
        for (int i = 0; i < e.exponent; ++i) acc *= b;
        return acc;
      }
      case Op::kAbs:
        return std::fabs(Num(*e.args[0]));
      case Op::kMin:
      case Op::kMax: {
        double acc = Num(*e.args[0]);
        for (std::size_t i = 1; i < e.args.size(); ++i) {
          const double b = Num(*e.args[i]);
          acc = e.op == Op::kMin ? std::min(acc, b) : std::max(acc, b);
        }
        return acc;
      }
      default:
        return 0.0;
    }
  }

 private:
  double Field(const Expr& e) const {
    const std::size_t r = static_cast<std::size_t>(e.row);
    return obs_[base_[r] + slot_[static_cast<std::size_t>(e.var)] * width_[r] + e.field];
  }

  const Schema& s_;
  const std::vector<int>& present_;
  const std::vector<int>& base_;
  const std::vector<int>& width_;
  const double* obs_;
  std::vector<int> slot_;
  int depth_ = 0;
  const Cache* cache_ = nullptr;
};

// ---- the domain: what a state may look like -------------------------------------------------

struct RowModel {
  bool group = false;
  int present = -1;  // field index of `present` (groups)
  bool absent_zero = false;
  std::vector<std::pair<int, int>> units;  // unit heading pairs (field indices)
  std::vector<std::pair<int, int>> discs;  // (field pair index into `disc_pairs`)
  std::vector<double> disc_radius;
  std::vector<bool> fixed;   // per field: fixed by an `always` invariant
  std::vector<int> unit_of;  // per field: index into `units`, or -1
};

class Domain {
 public:
  explicit Domain(const Schema& s) : s_(s) {
    rows_.resize(s.rows().size());
    always_.assign(static_cast<std::size_t>(s.size()), false);
    in_hot_.assign(static_cast<std::size_t>(s.size()), false);
    for (std::size_t r = 0; r < s.rows().size(); ++r) {
      RowModel& m = rows_[r];
      m.group = s.rows()[r].quantifiable;
      m.present = s.FieldIndex(static_cast<int>(r), "present");
      m.fixed.assign(s.rows()[r].fields.size(), false);
      m.unit_of.assign(s.rows()[r].fields.size(), -1);
    }
    for (const rulebase::Invariant& inv : s.invariants()) Add(inv);
    // Unit pairs of records (the ego's heading) serve as reference angles for the slots'.
    for (std::size_t r = 0; r < rows_.size(); ++r) {
      if (rows_[r].group) continue;
      for (const auto& u : rows_[r].units) {
        pairs_seen_.emplace_back(s.Offset(static_cast<int>(r), 0, u.first),
                                 s.Offset(static_cast<int>(r), 0, u.second));
      }
    }
    for (int i = 0; i < s.size(); ++i) {
      if (!always_[static_cast<std::size_t>(i)] && !in_hot_[static_cast<std::size_t>(i)] &&
          IsScalar(i)) {
        free_scalars_.push_back(i);
      }
    }
  }

  // A random state: records and scalars sampled, each group slot present with probability 1/3.
  void Sample(std::mt19937_64& rng, std::vector<double>& obs) const {
    std::fill(obs.begin(), obs.end(), 0.0);
    for (std::size_t r = 0; r < rows_.size(); ++r) {
      const int slots = s_.rows()[r].slots;
      for (int j = 0; j < slots; ++j) {
        if (!rows_[r].group || Uniform(rng) < 1.0 / 3.0)
          SampleSlot(rng, static_cast<int>(r), j, obs);
      }
    }
    for (int i : free_scalars_) obs[static_cast<std::size_t>(i)] = SampleValue(rng, i);
    for (const auto& hot : hots_) SetHot(hot, static_cast<int>(rng() % hot.size()), obs);
    FixAlways(obs);
  }

  // One random move that keeps the state inside the domain.
  void Mutate(std::mt19937_64& rng, std::vector<double>& obs) const {
    const int units = static_cast<int>(rows_.size()) + 1;
    int pick = static_cast<int>(rng() % static_cast<std::uint64_t>(units + 2));
    // A schema of scalars only has no rows to favour (the modulo would divide by zero).
    if (pick >= units && !rows_.empty()) {
      pick = static_cast<int>(rng() % static_cast<std::uint64_t>(rows_.size()));
    }
    if (pick >= static_cast<int>(rows_.size())) {
      MutateScalars(rng, obs);
      return;
    }
    const int r = pick;
    const int slot = static_cast<int>(
        rng() % static_cast<std::uint64_t>(s_.rows()[static_cast<std::size_t>(r)].slots));
    const RowModel& m = rows_[static_cast<std::size_t>(r)];
    if (m.group) {
      const std::size_t po = static_cast<std::size_t>(s_.Offset(r, slot, m.present));
      if (!(obs[po] > 0.5)) {
        SampleSlot(rng, r, slot, obs);
        return;
      }
      if (Uniform(rng) < 0.08) {
        ClearSlot(r, slot, obs);
        return;
      }
    }
    MutateField(rng, r, slot, obs);
  }

  // A move aimed at one slot: an absent one is filled, a present one mutated, cloned into a free
  // slot and mutated there (the original keeps serving what it served), or removed.
  void MutateSlot(std::mt19937_64& rng, int r, int slot, bool remove_ok,
                  std::vector<double>& obs) const {
    const RowModel& m = rows_[static_cast<std::size_t>(r)];
    if (!m.group) {
      MutateField(rng, r, 0, obs);
      return;
    }
    if (slot < 0 || !(obs[static_cast<std::size_t>(s_.Offset(r, slot, m.present))] > 0.5)) {
      const int free = FreeSlot(r, obs);
      if (free >= 0) SampleSlot(rng, r, free, obs);
      return;
    }
    const double u = Uniform(rng);
    if (remove_ok && u < 0.4) {
      ClearSlot(r, slot, obs);
      return;
    }
    if (!remove_ok && u < 0.5) {
      const int free = FreeSlot(r, obs);
      if (free >= 0) {
        const int nf = static_cast<int>(s_.rows()[static_cast<std::size_t>(r)].fields.size());
        for (int k = 0; k < nf; ++k) {
          obs[static_cast<std::size_t>(s_.Offset(r, free, k))] =
              obs[static_cast<std::size_t>(s_.Offset(r, slot, k))];
        }
        slot = free;
      }
    }
    const int moves = 1 + static_cast<int>(rng() % 2);
    for (int k = 0; k < moves; ++k) MutateField(rng, r, slot, obs);
  }

  // Empties slot `slot` of group `r` (every feature 0).
  void Clear(int r, int slot, std::vector<double>& obs) const { ClearSlot(r, slot, obs); }

  // A move on the records and scalars only (for conditions without a quantifier).
  void MutateShared(std::mt19937_64& rng, std::vector<double>& obs) const {
    std::vector<int> records;
    for (std::size_t r = 0; r < rows_.size(); ++r) {
      if (!rows_[r].group) records.push_back(static_cast<int>(r));
    }
    const std::size_t pick = rng() % (records.size() + 1);
    if (pick == records.size()) {
      MutateScalars(rng, obs);
    } else {
      MutateField(rng, records[pick], 0, obs);
    }
  }

  // Moves present slots of every group first (order-independent rules do not notice).
  void Compact(std::vector<double>& obs) const {
    for (std::size_t r = 0; r < rows_.size(); ++r) {
      if (!rows_[r].group) continue;
      const int row = static_cast<int>(r);
      const int nf = static_cast<int>(s_.rows()[r].fields.size());
      int next = 0;
      for (int j = 0; j < s_.rows()[r].slots; ++j) {
        if (!(obs[static_cast<std::size_t>(s_.Offset(row, j, rows_[r].present))] > 0.5)) continue;
        if (j != next) {
          for (int k = 0; k < nf; ++k) {
            std::swap(obs[static_cast<std::size_t>(s_.Offset(row, next, k))],
                      obs[static_cast<std::size_t>(s_.Offset(row, j, k))]);
          }
        }
        ++next;
      }
    }
  }

 private:
  static double Uniform(std::mt19937_64& rng) {
    return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
  }
  static double Gauss(std::mt19937_64& rng) {
    // Box-Muller from two uniforms (our own: portable results).
    const double u = std::max(Uniform(rng), 1e-300), v = Uniform(rng);
    return std::sqrt(-2.0 * std::log(u)) * std::cos(2.0 * kPi * v);
  }

  bool IsScalar(int offset) const {
    for (std::size_t k = 0; k < s_.scalars().size(); ++k) {
      if (s_.ScalarOffset(static_cast<int>(k)) == offset) return true;
    }
    return false;
  }

  void Add(const rulebase::Invariant& inv) {
    switch (inv.kind) {
      case InvariantKind::kAlways:
        always_[static_cast<std::size_t>(inv.offsets[0])] = true;
        break;
      case InvariantKind::kOneHot:
        hots_.push_back(inv.offsets);
        for (int o : inv.offsets) in_hot_[static_cast<std::size_t>(o)] = true;
        break;
      case InvariantKind::kUnitPair: {
        RowModel& m = rows_[static_cast<std::size_t>(inv.row_index)];
        m.unit_of[static_cast<std::size_t>(inv.field_index[0])] = static_cast<int>(m.units.size());
        m.unit_of[static_cast<std::size_t>(inv.field_index[1])] = static_cast<int>(m.units.size());
        m.units.emplace_back(inv.field_index[0], inv.field_index[1]);
        break;
      }
      case InvariantKind::kDisc: {
        RowModel& m = rows_[static_cast<std::size_t>(inv.row_index)];
        m.discs.emplace_back(inv.field_index[0], inv.field_index[1]);
        m.disc_radius.push_back(inv.radius);
        break;
      }
      case InvariantKind::kAbsentZero:
        rows_[static_cast<std::size_t>(inv.row_index)].absent_zero = true;
        break;
      case InvariantKind::kPresentFirst:
        break;  // Compact() restores it at the end
      case InvariantKind::kForward: {
        std::array<int, 4> o{};
        for (int k = 0; k < 4; ++k) o[k] = s_.Offset(inv.row_index, 0, inv.field_index[k]);
        forward_.push_back(o);
        break;
      }
    }
  }

  const rulebase::FlatFeature& Feature(int offset) const {
    return s_.flat()[static_cast<std::size_t>(offset)];
  }

  // A value for one real or bool feature: uniform, or near the middle of its range.
  double SampleValue(std::mt19937_64& rng, int offset) const {
    const rulebase::FlatFeature& f = Feature(offset);
    if (f.type == FeatureType::kBool) return (rng() & 1) ? 1.0 : 0.0;
    double v;
    if (Uniform(rng) < 0.5) {
      v = f.lo + (f.hi - f.lo) * Uniform(rng);
    } else {
      const double mid = 0.5 * (f.lo + f.hi);
      const double centre = (f.lo <= 0.0 && f.hi >= 0.0) ? 0.0 : mid;
      v = centre + 0.05 * (f.hi - f.lo) * Gauss(rng);
    }
    return std::clamp(v, f.lo, f.hi);
  }

  // The angle of a unit pair: uniform, a multiple of pi/2, or that of another pair (+ k pi/2).
  double SampleAngle(std::mt19937_64& rng, const std::vector<double>& obs) const {
    const double u = Uniform(rng);
    if (u < 0.35) return -kPi + 2.0 * kPi * Uniform(rng);
    if (u < 0.6 || pairs_seen_.empty())
      return kPi / 2 * static_cast<double>(static_cast<int>(rng() % 4) - 1);
    const auto& p = pairs_seen_[rng() % pairs_seen_.size()];
    const double base =
        std::atan2(obs[static_cast<std::size_t>(p.second)], obs[static_cast<std::size_t>(p.first)]);
    const int k = Uniform(rng) < 0.7 ? ((rng() & 1) ? 0 : 2) : ((rng() & 1) ? 1 : -1);
    return base + kPi / 2 * k;
  }

  void SetAngle(int r, int slot, const std::pair<int, int>& u, double a,
                std::vector<double>& obs) const {
    obs[static_cast<std::size_t>(s_.Offset(r, slot, u.first))] = std::cos(a);
    obs[static_cast<std::size_t>(s_.Offset(r, slot, u.second))] = std::sin(a);
  }

  void FixDiscs(int r, int slot, std::vector<double>& obs) const {
    const RowModel& m = rows_[static_cast<std::size_t>(r)];
    for (std::size_t d = 0; d < m.discs.size(); ++d) {
      double& x = obs[static_cast<std::size_t>(s_.Offset(r, slot, m.discs[d].first))];
      double& y = obs[static_cast<std::size_t>(s_.Offset(r, slot, m.discs[d].second))];
      const double rad = m.disc_radius[d] * (1.0 - 1e-9);
      const double n = std::sqrt(x * x + y * y);
      if (n > rad) {
        x *= rad / n;
        y *= rad / n;
      }
    }
  }

  void SampleSlot(std::mt19937_64& rng, int r, int slot, std::vector<double>& obs) const {
    const RowModel& m = rows_[static_cast<std::size_t>(r)];
    const auto& fields = s_.rows()[static_cast<std::size_t>(r)].fields;
    for (std::size_t k = 0; k < fields.size(); ++k) {
      const int o = s_.Offset(r, slot, static_cast<int>(k));
      if (m.unit_of[k] >= 0) continue;
      obs[static_cast<std::size_t>(o)] = SampleValue(rng, o);
    }
    for (const auto& u : m.units) SetAngle(r, slot, u, SampleAngle(rng, obs), obs);
    if (m.group) obs[static_cast<std::size_t>(s_.Offset(r, slot, m.present))] = 1.0;
    FixDiscs(r, slot, obs);
    FixAlways(obs);
  }

  int FreeSlot(int r, const std::vector<double>& obs) const {
    const RowModel& m = rows_[static_cast<std::size_t>(r)];
    for (int j = 0; j < s_.rows()[static_cast<std::size_t>(r)].slots; ++j) {
      if (!(obs[static_cast<std::size_t>(s_.Offset(r, j, m.present))] > 0.5)) return j;
    }
    return -1;
  }

  void ClearSlot(int r, int slot, std::vector<double>& obs) const {
    const int nf = static_cast<int>(s_.rows()[static_cast<std::size_t>(r)].fields.size());
    for (int k = 0; k < nf; ++k) obs[static_cast<std::size_t>(s_.Offset(r, slot, k))] = 0.0;
  }

  void MutateField(std::mt19937_64& rng, int r, int slot, std::vector<double>& obs) const {
    const RowModel& m = rows_[static_cast<std::size_t>(r)];
    const auto& fields = s_.rows()[static_cast<std::size_t>(r)].fields;
    const int k = static_cast<int>(rng() % fields.size());
    if (m.fixed[static_cast<std::size_t>(k)] || k == m.present) return;
    const int o = s_.Offset(r, slot, k);
    if (always_[static_cast<std::size_t>(o)]) return;
    if (m.unit_of[static_cast<std::size_t>(k)] >= 0) {
      const auto& u = m.units[static_cast<std::size_t>(m.unit_of[static_cast<std::size_t>(k)])];
      double a = std::atan2(obs[static_cast<std::size_t>(s_.Offset(r, slot, u.second))],
                            obs[static_cast<std::size_t>(s_.Offset(r, slot, u.first))]);
      a = Uniform(rng) < 0.3 ? SampleAngle(rng, obs)
                             : a + kPi * Gauss(rng) * std::pow(10.0, -3.0 * Uniform(rng));
      SetAngle(r, slot, u, a, obs);
      FixAlways(obs);
      return;
    }
    const rulebase::FlatFeature& f = Feature(o);
    double& v = obs[static_cast<std::size_t>(o)];
    if (f.type == FeatureType::kBool) {
      v = v > 0.5 ? 0.0 : 1.0;
    } else if (Uniform(rng) < 0.1) {
      v = SampleValue(rng, o);
    } else {
      v = std::clamp(v + (f.hi - f.lo) * 0.1 * Gauss(rng) * std::pow(10.0, -3.5 * Uniform(rng)),
                     f.lo, f.hi);
    }
    FixDiscs(r, slot, obs);
    FixAlways(obs);
  }

  void MutateScalars(std::mt19937_64& rng, std::vector<double>& obs) const {
    const std::size_t n = free_scalars_.size() + hots_.size();
    if (n == 0) return;
    const std::size_t pick = rng() % n;
    if (pick < free_scalars_.size()) {
      const int o = free_scalars_[pick];
      const rulebase::FlatFeature& f = Feature(o);
      double& v = obs[static_cast<std::size_t>(o)];
      if (f.type == FeatureType::kBool) {
        v = v > 0.5 ? 0.0 : 1.0;
      } else {
        v = Uniform(rng) < 0.2 ? SampleValue(rng, o)
                               : std::clamp(v + (f.hi - f.lo) * 0.1 * Gauss(rng) *
                                                    std::pow(10.0, -3.5 * Uniform(rng)),
                                            f.lo, f.hi);
      }
      return;
    }
    const auto& hot = hots_[pick - free_scalars_.size()];
    SetHot(hot, static_cast<int>(rng() % hot.size()), obs);
  }

  static void SetHot(const std::vector<int>& hot, int k, std::vector<double>& obs) {
    for (std::size_t i = 0; i < hot.size(); ++i) {
      obs[static_cast<std::size_t>(hot[i])] = static_cast<int>(i) == k ? 1.0 : 0.0;
    }
  }

  void FixAlways(std::vector<double>& obs) const {
    for (std::size_t i = 0; i < always_.size(); ++i) {
      if (always_[i]) obs[i] = 1.0;
    }
    // A record that moves backwards turns its velocity around (ranges are symmetric here; a
    // value pushed out of its range is clamped and the velocity dropped if still backwards).
    for (const auto& o : forward_) {
      auto at = [&](int k) -> double& { return obs[static_cast<std::size_t>(o[k])]; };
      if (at(0) * at(2) + at(1) * at(3) >= 0.0) continue;
      for (int k = 0; k < 2; ++k) {
        const rulebase::FlatFeature& f = Feature(o[k]);
        at(k) = std::clamp(-at(k), f.lo, f.hi);
      }
      if (at(0) * at(2) + at(1) * at(3) < 0.0) at(0) = at(1) = 0.0;
    }
  }

  const Schema& s_;
  std::vector<RowModel> rows_;
  std::vector<bool> always_, in_hot_;
  std::vector<std::vector<int>> hots_;
  std::vector<int> free_scalars_;
  std::vector<std::pair<int, int>> pairs_seen_;  // flat offsets of the records' unit pairs
  std::vector<std::array<int, 4>> forward_;      // flat offsets of vx, vy, cos_h, sin_h
};

// ---- scoring and the climb ------------------------------------------------------------------

bool HasQuantifier(const Expr& e) {
  if (e.op == Op::kExists || e.op == Op::kForall) return true;
  for (const auto& a : e.args) {
    if (HasQuantifier(*a)) return true;
  }
  return false;
}

void CollectQuantifiers(const Expr& e, std::unordered_map<const Expr*, int>* ids) {
  if (e.op == Op::kExists || e.op == Op::kForall) {
    if (!HasQuantifier(*e.args[0])) ids->emplace(&e, static_cast<int>(ids->size()));
    return;  // only outermost quantifiers are cached
  }
  for (const auto& a : e.args) CollectQuantifiers(*a, ids);
}

struct Scorer {
  Scorer(const Schema& schema, const std::vector<Clause>& g) : s(schema), goal(g), layout(schema) {
    for (const Clause& c : goal) {
      for (const Literal& l : c) CollectQuantifiers(*l.rule->when, &ids);
    }
    for (std::size_t r = 0; r < s.rows().size(); ++r) {
      slot_base.push_back(slots_total);
      slots_total += s.rows()[r].quantifiable ? s.rows()[r].slots : 0;
    }
    const std::size_t n = ids.size() * static_cast<std::size_t>(slots_total);
    cache_cur.assign(n, 0.0);
    cache_new.assign(n, 0.0);
    dirty.assign(static_cast<std::size_t>(slots_total), 1);
  }

  const Schema& s;
  const std::vector<Clause>& goal;
  Layout layout;
  int evaluations = 0;
  std::unordered_map<const Expr*, int> ids;  // cacheable quantifiers
  std::vector<int> slot_base;
  int slots_total = 0;
  std::vector<double> cache_cur, cache_new;  // body values of `cur` and of the last candidate
  std::vector<char> dirty;

  // Per clause of the last Score(): its shortfall (<= 0), the literal closest to holding and
  // that literal's focus (row and slot of its outermost quantifier; -1 when none).
  struct Focus {
    double shortfall = 0.0;
    int literal = -1, row = -1, slot = -1;
  };
  std::vector<Focus> focus;

  // Sum of the clauses' shortfalls (0 when every clause holds in doubles); *all = every clause
  // holds with a positive margin. `from`: the state whose values are in cache_cur (the
  // candidate's parent), or nullptr to compute everything.
  double Score(std::span<const double> obs, bool* all, const std::vector<double>* from) {
    ++evaluations;
    Robust rb(s, layout, obs);
    Robust::Cache cache;
    cache.ids = &ids;
    cache.slot_base = &slot_base;
    cache.slots_total = slots_total;
    cache.in = cache_cur.data();
    cache.out = cache_new.data();
    cache.dirty = &dirty;
    cache.all_dirty = from == nullptr || !Diff(*from, obs);
    rb.SetCache(&cache);
    double score = 0.0;
    *all = true;
    focus.assign(goal.size(), Focus{});
    for (std::size_t ci = 0; ci < goal.size(); ++ci) {
      const Clause& c = goal[ci];
      double best = -std::numeric_limits<double>::infinity();
      for (std::size_t li = 0; li < c.size(); ++li) {
        const Literal& l = c[li];
        rb.focus_row = rb.focus_slot = -1;
        double r = rb.Cond(*l.rule->when);
        r = l.holds ? r : -r;
        if (r > best) {
          best = r;
          focus[ci] = Focus{0.0, static_cast<int>(li), rb.focus_row, rb.focus_slot};
        }
      }
      if (!(best > 0.0)) *all = false;
      focus[ci].shortfall = std::min(best, 0.0);
      score += std::min(best, 0.0);
    }
    return score;
  }

  // The last scored state becomes `cur`: its cached values become the reference.
  void Accept() { cache_cur.swap(cache_new); }

  // Marks the slots where `a` and `b` differ; false when a record or scalar differs.
  bool Diff(const std::vector<double>& a, std::span<const double> b) {
    std::fill(dirty.begin(), dirty.end(), 0);
    for (std::size_t r = 0; r < s.rows().size(); ++r) {
      const int base = layout.base[r], width = layout.width[r];
      const int slots = s.rows()[r].slots;
      for (int j = 0; j < slots; ++j) {
        const int o = base + j * width;
        if (std::equal(a.begin() + o, a.begin() + o + width, b.begin() + o)) continue;
        if (!s.rows()[r].quantifiable) return false;
        dirty[static_cast<std::size_t>(slot_base[r] + j)] = 1;
      }
    }
    for (std::size_t k = 0; k < s.scalars().size(); ++k) {
      const std::size_t o = static_cast<std::size_t>(s.ScalarOffset(static_cast<int>(k)));
      if (a[o] != b[o]) return false;
    }
    return true;
  }

  bool Confirm(std::span<const double> obs) const {
    if (rulebase::CheckObservation(s, obs)) return false;
    for (const Clause& c : goal) {
      bool any = false;
      for (const Literal& l : c) {
        if (rulebase::EvaluateConditionExact(*l.rule->when, l.rule->var_count, s, obs) == l.holds) {
          any = true;
          break;
        }
      }
      if (!any) return false;
    }
    return true;
  }
};

}  // namespace

void CompactSlots(const Schema& schema, std::vector<double>& observation) {
  Domain(schema).Compact(observation);
}

double Robustness(const Schema& schema, const rulebase::Rule& rule,
                  std::span<const double> observation) {
  const Layout layout(schema);
  Robust rb(schema, layout, observation);
  return rb.Cond(*rule.when);
}

std::optional<std::vector<double>> SearchState(const Schema& schema,
                                               const std::vector<Clause>& goal,
                                               const SearchOptions& options,
                                               std::span<const std::vector<double>> starts,
                                               SearchStats* stats) {
  const auto t0 = std::chrono::steady_clock::now();
  Scorer scorer{schema, goal};
  Domain domain(schema);
  std::mt19937_64 rng(options.seed * 0x9E3779B97F4A7C15ull + goal.size());
  std::optional<std::vector<double>> found;
  int confirmations = 0;
  auto done = [&](std::vector<double> obs) {
    domain.Compact(obs);
    ++confirmations;
    if (!scorer.Confirm(obs)) return false;
    // A readable witness: drop every slot the answer does not need.
    for (std::size_t r = 0; r < schema.rows().size(); ++r) {
      if (!schema.rows()[r].quantifiable) continue;
      for (int j = schema.rows()[r].slots - 1; j >= 0; --j) {
        std::vector<double> fewer = obs;
        domain.Clear(static_cast<int>(r), j, fewer);
        if (fewer == obs) continue;
        domain.Compact(fewer);
        ++confirmations;
        if (scorer.Confirm(fewer)) obs.swap(fewer);
      }
    }
    found = std::move(obs);
    return true;
  };
  std::vector<double> cur(static_cast<std::size_t>(schema.size())), cand = cur;
  std::vector<const std::vector<double>*> usable;
  for (const std::vector<double>& s : starts) {
    if (!rulebase::CheckObservation(schema, s)) {  // size, finite values, ranges, invariants
      usable.push_back(&s);
    }
  }
  for (int restart = 0; restart < options.restarts && !found; ++restart) {
    // The start: the given states in turn on every other climb (they hold what is hardest to
    // reach, such as a rule that fires only near a junction), else the best random sample.
    double cur_score = -std::numeric_limits<double>::infinity();
    bool all = false;
    if (!usable.empty() && restart % 2 == 0) {
      cur = *usable[static_cast<std::size_t>(restart / 2) % usable.size()];
      cur_score = scorer.Score(cur, &all, nullptr);
    }
    if (cur_score == -std::numeric_limits<double>::infinity()) {
      for (int k = 0; k < options.samples; ++k) {
        domain.Sample(rng, cand);
        bool a = false;
        const double sc = scorer.Score(cand, &a, nullptr);
        if (sc > cur_score) {
          cur_score = sc;
          cur = cand;
          all = a;
        }
        if (a && done(cand)) break;
      }
      if (found) break;
    }
    if (all && done(cur)) break;
    bool unused = false;
    scorer.Score(cur, &unused, nullptr);
    scorer.Accept();
    std::vector<Scorer::Focus> focus = scorer.focus;
    int stale = 0;
    for (int step = 0; step < options.steps && stale < options.patience; ++step) {
      cand = cur;
      if (!focus.empty() && (rng() % 10) < 6) {
        // Aim at a clause that does not hold yet: work on the slot its best literal looks at.
        std::vector<int> open;
        for (std::size_t ci = 0; ci < focus.size(); ++ci) {
          if (focus[ci].shortfall < 0.0) open.push_back(static_cast<int>(ci));
        }
        if (open.empty()) open.push_back(static_cast<int>(rng() % focus.size()));
        const std::size_t ci = static_cast<std::size_t>(open[rng() % open.size()]);
        const Scorer::Focus& f = focus[ci];
        if (f.row >= 0) {
          // f.row >= 0 only when f.literal names a literal of clause ci (Scorer::Score); the
          // literal was read before this test, from an empty clause too (found by UBSan).
          const Literal& lit = goal[ci][static_cast<std::size_t>(f.literal)];
          domain.MutateSlot(rng, f.row, f.slot, !lit.holds, cand);
        } else {
          domain.MutateShared(rng, cand);
        }
      } else {
        const int moves = 1 + static_cast<int>(rng() % 3 == 0) + static_cast<int>(rng() % 6 == 0);
        for (int m = 0; m < moves; ++m) domain.Mutate(rng, cand);
      }
      bool a = false;
      const double sc = scorer.Score(cand, &a, &cur);
      if (a && done(cand)) break;
      if (sc >= cur_score) {
        stale = sc > cur_score ? 0 : stale + 1;
        cur_score = sc;
        cur.swap(cand);
        scorer.Accept();
        focus = scorer.focus;
      } else {
        ++stale;
      }
    }
  }
  if (stats) {
    stats->evaluations += scorer.evaluations;
    stats->confirmations += confirmations;
    stats->ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }
  return found;
}

}  // namespace rbs::solver
