// Domain invariants: declaration checks (Schema::AddInvariant), their text, and the test of an
// observation against them.
#include "rulebase/invariants.h"

#include <cmath>
#include <cstdio>

namespace rbs::rulebase {
namespace {

std::string Num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

bool Fail(std::string* error, const std::string& message) {
  if (error != nullptr) *error = message;
  return false;
}

bool IsBoolOffset(const Schema& s, int offset) {
  return s.flat()[static_cast<std::size_t>(offset)].type == FeatureType::kBool;
}

// Resolves the row and, for pair kinds, the two real fields.
bool ResolveRow(const Schema& s, Invariant& inv, bool group_only, std::size_t field_count,
                std::string* error) {
  const std::string what = std::string("invariant ") + InvariantKindName(inv.kind);
  inv.row_index = s.RowIndex(inv.row);
  if (inv.row_index < 0) return Fail(error, what + ": no row \"" + inv.row + "\"");
  const RowSpec& row = s.rows()[static_cast<std::size_t>(inv.row_index)];
  if (group_only && !row.quantifiable) {
    return Fail(error, what + ": \"" + inv.row + "\" is a record, not a group");
  }
  if (inv.fields.size() != field_count) {
    return Fail(error, what + ": needs " + std::to_string(field_count) + " fields, got " +
                           std::to_string(inv.fields.size()));
  }
  inv.field_index.clear();
  for (const std::string& f : inv.fields) {
    const int k = s.FieldIndex(inv.row_index, f);
    if (k < 0) return Fail(error, what + ": row \"" + inv.row + "\" has no field \"" + f + "\"");
    if (row.fields[static_cast<std::size_t>(k)].type != FeatureType::kReal) {
      return Fail(error, what + ": field \"" + inv.row + "." + f + "\" is not real");
    }
    inv.field_index.push_back(k);
  }
  return true;
}

bool ResolveFeatures(const Schema& s, Invariant& inv, std::size_t at_least, std::string* error) {
  const std::string what = std::string("invariant ") + InvariantKindName(inv.kind);
  if (inv.features.size() < at_least) {
    return Fail(error, what + ": needs at least " + std::to_string(at_least) + " features, got " +
                           std::to_string(inv.features.size()));
  }
  inv.offsets.clear();
  for (const std::string& f : inv.features) {
    const int o = s.FlatIndex(f);
    if (o < 0) return Fail(error, what + ": no feature \"" + f + "\"");
    if (!IsBoolOffset(s, o)) return Fail(error, what + ": feature \"" + f + "\" is not bool");
    inv.offsets.push_back(o);
  }
  return true;
}

// Slot `j` of row `r` is present (records always are).
bool Present(const Schema& s, int r, int j, std::span<const double> obs) {
  const RowSpec& row = s.rows()[static_cast<std::size_t>(r)];
  if (!row.quantifiable) return true;
  // `present` is usually the first field (the simulator's and the schema files' layout).
  const int present = row.fields.front().name == "present" ? 0 : s.FieldIndex(r, "present");
  return obs[static_cast<std::size_t>(s.Offset(r, j, present))] > 0.5;
}

std::string SlotName(const Schema& s, int r, int j) {
  const RowSpec& row = s.rows()[static_cast<std::size_t>(r)];
  return row.quantifiable ? row.name + "." + std::to_string(j) : row.name;
}

std::optional<std::string> CheckPairs(const Schema& s, const Invariant& inv,
                                      std::span<const double> obs) {
  const int r = inv.row_index;
  for (int j = 0; j < s.rows()[static_cast<std::size_t>(r)].slots; ++j) {
    if (!Present(s, r, j, obs)) continue;
    const double x = obs[static_cast<std::size_t>(s.Offset(r, j, inv.field_index[0]))];
    const double y = obs[static_cast<std::size_t>(s.Offset(r, j, inv.field_index[1]))];
    const double n = x * x + y * y;
    // The message only on failure: this runs on every observation the shield evaluates.
    const auto pair = [&] {
      return inv.fields[0] + "^2 + " + inv.fields[1] + "^2 = " + Num(n);
    };
    if (inv.kind == InvariantKind::kUnitPair && !(std::fabs(n - 1.0) <= inv.tolerance)) {
      return SlotName(s, r, j) + ": " + pair() + ", not 1 within " + Num(inv.tolerance);
    }
    if (inv.kind == InvariantKind::kDisc && !(n <= inv.radius * inv.radius)) {
      return SlotName(s, r, j) + ": " + pair() + ", more than " + Num(inv.radius) + "^2";
    }
  }
  return std::nullopt;
}

std::optional<std::string> CheckOne(const Schema& s, const Invariant& inv,
                                    std::span<const double> obs) {
  switch (inv.kind) {
    case InvariantKind::kAlways:
      if (obs[static_cast<std::size_t>(inv.offsets[0])] != 1.0) {
        return inv.features[0] + " = " + Num(obs[static_cast<std::size_t>(inv.offsets[0])]) +
               ", but it is always 1";
      }
      return std::nullopt;
    case InvariantKind::kUnitPair:
    case InvariantKind::kDisc:
      return CheckPairs(s, inv, obs);
    case InvariantKind::kAbsentZero: {
      const int r = inv.row_index;
      const RowSpec& row = s.rows()[static_cast<std::size_t>(r)];
      for (int j = 0; j < row.slots; ++j) {
        if (Present(s, r, j, obs)) continue;
        for (std::size_t k = 0; k < row.fields.size(); ++k) {
          const double v = obs[static_cast<std::size_t>(s.Offset(r, j, static_cast<int>(k)))];
          if (v != 0.0) {
            return SlotName(s, r, j) + "." + row.fields[k].name + " = " + Num(v) +
                   " in an absent slot (absent slots are all 0)";
          }
        }
      }
      return std::nullopt;
    }
    case InvariantKind::kPresentFirst: {
      const int r = inv.row_index;
      bool gap = false;
      for (int j = 0; j < s.rows()[static_cast<std::size_t>(r)].slots; ++j) {
        const bool p = Present(s, r, j, obs);
        if (p && gap) return SlotName(s, r, j) + " is present after an absent slot";
        gap = gap || !p;
      }
      return std::nullopt;
    }
    case InvariantKind::kForward: {
      const int r = inv.row_index;
      auto f = [&](int k) {
        return obs[static_cast<std::size_t>(
            s.Offset(r, 0, inv.field_index[static_cast<std::size_t>(k)]))];
      };
      const double along = f(0) * f(2) + f(1) * f(3);
      if (!(along >= 0.0)) {
        return inv.row + ": " + inv.fields[0] + " * " + inv.fields[2] + " + " + inv.fields[1] +
               " * " + inv.fields[3] + " = " + Num(along) + ", but it never moves backwards";
      }
      return std::nullopt;
    }
    case InvariantKind::kOneHot: {
      int hot = 0;
      for (int o : inv.offsets) hot += obs[static_cast<std::size_t>(o)] > 0.5 ? 1 : 0;
      if (hot != 1) {
        std::string names;
        for (const auto& f : inv.features) names += (names.empty() ? "" : ", ") + f;
        return std::to_string(hot) + " of " + names + " are 1; exactly one must be";
      }
      return std::nullopt;
    }
  }
  return std::nullopt;
}

}  // namespace

const char* InvariantKindName(InvariantKind kind) {
  switch (kind) {
    case InvariantKind::kAlways:
      return "always";
    case InvariantKind::kUnitPair:
      return "unit";
    case InvariantKind::kDisc:
      return "disc";
    case InvariantKind::kAbsentZero:
      return "absent_zero";
    case InvariantKind::kPresentFirst:
      return "present_first";
    case InvariantKind::kOneHot:
      return "one_hot";
    case InvariantKind::kForward:
      return "forward";
  }
  return "?";
}

std::optional<InvariantKind> InvariantKindFromName(const std::string& name) {
  for (InvariantKind k : {InvariantKind::kAlways, InvariantKind::kUnitPair, InvariantKind::kDisc,
                          InvariantKind::kAbsentZero, InvariantKind::kPresentFirst,
                          InvariantKind::kOneHot, InvariantKind::kForward}) {
    if (name == InvariantKindName(k)) return k;
  }
  return std::nullopt;
}

bool Schema::AddInvariant(Invariant inv, std::string* error) {
  const std::string what = std::string("invariant ") + InvariantKindName(inv.kind);
  switch (inv.kind) {
    case InvariantKind::kAlways:
      if (!ResolveFeatures(*this, inv, 1, error)) return false;
      if (inv.features.size() != 1) return Fail(error, what + ": needs exactly one feature");
      break;
    case InvariantKind::kOneHot:
      if (!ResolveFeatures(*this, inv, 2, error)) return false;
      break;
    case InvariantKind::kUnitPair:
      if (!ResolveRow(*this, inv, false, 2, error)) return false;
      if (!(inv.tolerance >= 0.0 && inv.tolerance < 0.5)) {
        return Fail(error, what + ": tolerance must be in [0, 0.5), got " + Num(inv.tolerance));
      }
      break;
    case InvariantKind::kDisc:
      if (!ResolveRow(*this, inv, true, 2, error)) return false;
      if (!(inv.radius > 0.0 && std::isfinite(inv.radius))) {
        return Fail(error, what + ": radius must be a positive number, got " + Num(inv.radius));
      }
      break;
    case InvariantKind::kAbsentZero:
    case InvariantKind::kPresentFirst:
      if (!ResolveRow(*this, inv, true, 0, error)) return false;
      break;
    case InvariantKind::kForward:
      if (!ResolveRow(*this, inv, false, 4, error)) return false;
      if (rows()[static_cast<std::size_t>(inv.row_index)].quantifiable) {
        return Fail(error, what + ": \"" + inv.row + "\" is a group; forward is for records");
      }
      break;
  }
  invariants_.push_back(std::move(inv));
  return true;
}

std::string Schema::InvariantText(const Invariant& inv) const {
  switch (inv.kind) {
    case InvariantKind::kAlways:
      return inv.features[0] + " is always true";
    case InvariantKind::kUnitPair:
      return inv.row + ": " + inv.fields[0] + "^2 + " + inv.fields[1] + "^2 = 1 (within " +
             Num(inv.tolerance) + ")" +
             (rows()[static_cast<std::size_t>(inv.row_index)].quantifiable ? " when present" : "");
    case InvariantKind::kDisc:
      return inv.row + ": " + inv.fields[0] + "^2 + " + inv.fields[1] + "^2 <= " + Num(inv.radius) +
             "^2 when present";
    case InvariantKind::kAbsentZero:
      return inv.row + ": every feature of an absent slot is 0";
    case InvariantKind::kPresentFirst:
      return inv.row + ": present slots come first";
    case InvariantKind::kOneHot: {
      std::string names;
      for (const auto& f : inv.features) names += (names.empty() ? "" : ", ") + f;
      return "exactly one of " + names + " is true";
    }
    case InvariantKind::kForward:
      return inv.row + ": " + inv.fields[0] + " * " + inv.fields[2] + " + " + inv.fields[1] +
             " * " + inv.fields[3] + " >= 0 (it never moves backwards)";
  }
  return "?";
}

std::optional<std::string> CheckInvariants(const Schema& schema, std::span<const double> obs) {
  if (static_cast<int>(obs.size()) != schema.size()) {
    return "the observation has " + std::to_string(obs.size()) + " features, the schema " +
           std::to_string(schema.size());
  }
  for (const Invariant& inv : schema.invariants()) {
    if (auto why = CheckOne(schema, inv, obs)) return why;
  }
  return std::nullopt;
}

std::optional<std::string> CheckObservation(const Schema& schema, std::span<const double> obs) {
  if (static_cast<int>(obs.size()) != schema.size()) return CheckInvariants(schema, obs);
  for (int i = 0; i < schema.size(); ++i) {
    const FlatFeature& f = schema.flat()[static_cast<std::size_t>(i)];
    const double v = obs[static_cast<std::size_t>(i)];
    if (!std::isfinite(v)) return f.name + " = " + Num(v) + " is not a finite number";
    if (f.type == FeatureType::kBool && v != 0.0 && v != 1.0) {
      return f.name + " = " + Num(v) + ", but a bool feature is 0 or 1";
    }
    if (v < f.lo || v > f.hi) {
      return f.name + " = " + Num(v) + " is outside its range [" + Num(f.lo) + ", " + Num(f.hi) +
             "]";
    }
  }
  return CheckInvariants(schema, obs);
}

}  // namespace rbs::rulebase
