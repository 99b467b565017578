#include "rulebase/schema.h"

#include "json/json.h"

#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

namespace rbs::rulebase {
namespace {

std::vector<std::string> SplitDots(const std::string& s) {
  std::vector<std::string> parts;
  std::string cur;
  for (const char c : s) {
    if (c == '.') {
      parts.push_back(cur);
      cur.clear();
    } else {
      cur.push_back(c);
    }
  }
  parts.push_back(cur);
  return parts;
}

bool IsIdentifier(const std::string& s) {
  if (s.empty() || !(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  for (const char c : s) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  }
  return true;
}

bool IsSlotIndex(const std::string& s) {
  if (s.empty() || s.size() > 4) return false;
  for (const char c : s) {
    if (c < '0' || c > '9') return false;
  }
  return s == "0" || s[0] != '0';
}

bool Fail(std::string* error, const std::string& message) {
  if (error != nullptr) *error = message;
  return false;
}

struct RowState {
  int slot = 0;  // slot being filled
  int k = 0;     // fields of that slot seen so far
};

// Appends a field of `slot` to row `r`: slot 0 declares the fields, later slots repeat them.
bool AddRowField(RowSpec& r, int slot, const FieldSpec& f, const std::string& full,
                 RowState& st, std::string* error) {
  const int nf = static_cast<int>(r.fields.size());
  if (slot == st.slot + 1 && st.k == nf && nf > 0) {
    ++st.slot;
    ++r.slots;
    st.k = 0;
  }
  if (slot != st.slot) {
    return Fail(error, "feature \"" + full + "\": slot " + std::to_string(slot) +
                           " out of order (expected slot " + std::to_string(st.slot) + " or " +
                           std::to_string(st.slot + 1) + ")");
  }
  if (slot == 0) {
    for (const FieldSpec& g : r.fields) {
      if (g.name == f.name) return Fail(error, "feature \"" + full + "\" is listed twice");
    }
    r.fields.push_back(f);
    ++st.k;
    return true;
  }
  if (st.k >= nf || r.fields[static_cast<std::size_t>(st.k)].name != f.name) {
    return Fail(error, "feature \"" + full + "\": every slot of \"" + r.name +
                           "\" must list the fields of slot 0 in the same order");
  }
  const FieldSpec& g = r.fields[static_cast<std::size_t>(st.k)];
  if (g.type != f.type || g.lo != f.lo || g.hi != f.hi) {
    return Fail(error, "feature \"" + full + "\": type or range differs from slot 0");
  }
  ++st.k;
  return true;
}

}  // namespace

std::optional<Schema> Schema::FromFlat(std::string name, std::vector<std::string> actions,
                                       const std::vector<FlatFeature>& features,
                                       std::string* error) {
  Schema s;
  s.name_ = std::move(name);
  if (actions.empty()) {
    Fail(error, "a schema needs at least one action");
    return std::nullopt;
  }
  if (actions.size() > 32) {
    Fail(error, "a schema has at most 32 actions, got " + std::to_string(actions.size()));
    return std::nullopt;
  }
  for (std::size_t i = 0; i < actions.size(); ++i) {
    if (!IsIdentifier(actions[i])) {
      Fail(error, "action " + json::Quote(actions[i]) + " is not a name ([A-Za-z_][A-Za-z0-9_]*)");
      return std::nullopt;
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (actions[j] == actions[i]) {
        Fail(error, "action \"" + actions[i] + "\" is listed twice");
        return std::nullopt;
      }
    }
  }
  s.actions_ = std::move(actions);
  std::vector<RowState> states;
  std::vector<bool> row_grouped;
  for (const FlatFeature& ff : features) {
    const std::vector<std::string> parts = SplitDots(ff.name);
    for (const std::string& p : parts) {
      if (!IsIdentifier(p) && !(parts.size() == 3 && &p == &parts[1])) {
        Fail(error, "feature " + json::Quote(ff.name) + ": " + json::Quote(p) + " is not a name");
        return std::nullopt;
      }
    }
    if (!(ff.lo <= ff.hi)) {
      Fail(error, "feature \"" + ff.name + "\": range [" + std::to_string(ff.lo) + ", " +
                      std::to_string(ff.hi) + "] is empty");
      return std::nullopt;
    }
    if (ff.type == FeatureType::kBool && (ff.lo != 0.0 || ff.hi != 1.0)) {
      Fail(error, "feature \"" + ff.name + "\": a bool feature must have range [0, 1]");
      return std::nullopt;
    }
    const FieldSpec field{parts.back(), ff.type, ff.lo, ff.hi, ff.unit, ff.doc};
    if (parts.size() == 1) {
      if (s.ScalarIndex(ff.name) >= 0 || s.RowIndex(ff.name) >= 0) {
        Fail(error, "feature \"" + ff.name + "\" is listed twice or clashes with a row name");
        return std::nullopt;
      }
      s.scalars_.push_back(field);
      s.scalar_offset_.push_back(static_cast<int>(s.flat_.size()));
    } else if (parts.size() == 2 || parts.size() == 3) {
      if (parts.size() == 3 && !IsSlotIndex(parts[1])) {
        Fail(error, "feature \"" + ff.name + "\": the middle part must be a slot number");
        return std::nullopt;
      }
      const int slot = parts.size() == 3 ? std::atoi(parts[1].c_str()) : 0;
      int r = s.RowIndex(parts[0]);
      if (r < 0) {
        if (s.ScalarIndex(parts[0]) >= 0) {
          Fail(error, "feature \"" + ff.name + "\": row name clashes with a scalar");
          return std::nullopt;
        }
        if (slot != 0) {
          Fail(error, "feature \"" + ff.name + "\": the first slot of a group must be 0");
          return std::nullopt;
        }
        RowSpec row;
        row.name = parts[0];
        s.rows_.push_back(row);
        s.row_offset_.push_back(static_cast<int>(s.flat_.size()));
        states.emplace_back();
        row_grouped.push_back(parts.size() == 3);
        r = static_cast<int>(s.rows_.size()) - 1;
      } else if (row_grouped[static_cast<std::size_t>(r)] != (parts.size() == 3)) {
        Fail(error, "feature \"" + ff.name + "\": row \"" + parts[0] +
                        "\" mixes record and group features");
        return std::nullopt;
      }
      RowSpec& row = s.rows_[static_cast<std::size_t>(r)];
      const RowState& st = states[static_cast<std::size_t>(r)];
      const int seen = st.slot * static_cast<int>(row.fields.size()) + st.k;
      if (s.row_offset_[static_cast<std::size_t>(r)] + seen != static_cast<int>(s.flat_.size())) {
        Fail(error, "feature \"" + ff.name + "\": the features of row \"" + parts[0] +
                        "\" must be contiguous");
        return std::nullopt;
      }
      if (!AddRowField(row, slot, field, ff.name, states[static_cast<std::size_t>(r)], error)) {
        return std::nullopt;
      }
    } else {
      Fail(error, "feature \"" + ff.name + "\": a name has 1, 2 or 3 dot-separated parts");
      return std::nullopt;
    }
    s.flat_.push_back(ff);
  }
  for (std::size_t r = 0; r < s.rows_.size(); ++r) {
    RowSpec& row = s.rows_[r];
    if (states[r].k != static_cast<int>(row.fields.size())) {
      Fail(error, "row \"" + row.name + "\": the last slot is missing fields");
      return std::nullopt;
    }
    row.quantifiable = row_grouped[r];
    if (row.quantifiable) {
      const int p = s.FieldIndex(static_cast<int>(r), "present");
      if (p < 0 || row.fields[static_cast<std::size_t>(p)].type != FeatureType::kBool) {
        Fail(error, "group \"" + row.name + "\" needs a bool field \"present\"");
        return std::nullopt;
      }
      if (row.slots > 32) {
        Fail(error, "group \"" + row.name + "\" has " + std::to_string(row.slots) +
                        " slots; at most 32 are allowed");
        return std::nullopt;
      }
    }
  }
  if (s.flat_.empty()) {
    Fail(error, "a schema needs at least one feature");
    return std::nullopt;
  }
  return s;
}

int Schema::ActionIndex(const std::string& action) const {
  for (std::size_t i = 0; i < actions_.size(); ++i) {
    if (actions_[i] == action) return static_cast<int>(i);
  }
  return -1;
}

int Schema::RowIndex(const std::string& row) const {
  for (std::size_t i = 0; i < rows_.size(); ++i) {
    if (rows_[i].name == row) return static_cast<int>(i);
  }
  return -1;
}

int Schema::FieldIndex(int row, const std::string& field) const {
  if (row < 0 || row >= static_cast<int>(rows_.size())) return -1;
  const RowSpec& r = rows_[static_cast<std::size_t>(row)];
  for (std::size_t i = 0; i < r.fields.size(); ++i) {
    if (r.fields[i].name == field) return static_cast<int>(i);
  }
  return -1;
}

int Schema::ScalarIndex(const std::string& scalar) const {
  for (std::size_t i = 0; i < scalars_.size(); ++i) {
    if (scalars_[i].name == scalar) return static_cast<int>(i);
  }
  return -1;
}

int Schema::FlatIndex(const std::string& full_name) const {
  for (std::size_t i = 0; i < flat_.size(); ++i) {
    if (flat_[i].name == full_name) return static_cast<int>(i);
  }
  return -1;
}

int Schema::Offset(int row, int slot, int field) const {
  const RowSpec& r = rows_.at(static_cast<std::size_t>(row));
  if (slot < 0 || slot >= r.slots || field < 0 || field >= static_cast<int>(r.fields.size())) {
    throw std::out_of_range("Schema::Offset: slot or field out of range");
  }
  return row_offset_[static_cast<std::size_t>(row)] +
         slot * static_cast<int>(r.fields.size()) + field;
}

int Schema::ScalarOffset(int scalar) const {
  return scalar_offset_.at(static_cast<std::size_t>(scalar));
}

std::uint64_t Schema::Digest() const {
  // FNV-1a over a canonical text of the schema.
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&h](const std::string& s) {
    for (const char c : s) {
      h ^= static_cast<unsigned char>(c);
      h *= 1099511628211ull;
    }
    h ^= 0xff;
    h *= 1099511628211ull;
  };
  auto mix_double = [&mix](double d) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", d);
    mix(buf);
  };
  mix(name_);
  for (const std::string& a : actions_) mix(a);
  for (const FlatFeature& f : flat_) {
    mix(f.name);
    mix(f.type == FeatureType::kBool ? "bool" : "real");
    mix_double(f.lo);
    mix_double(f.hi);
  }
  return h;
}

}  // namespace rbs::rulebase
