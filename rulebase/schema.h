#pragma once
// Feature schemas: the vocabulary rules are written against (rules.md section 3).
//
// A schema names the discrete actions and the features of one flat observation vector.
// Features come in three kinds:
//   * records: a named row with exactly one slot, accessed as `ego.vx`;
//   * groups: a named row repeated over `slots` slots (`vehicles` has 10), quantified with
//     `exists v in vehicles:` / `forall v in vehicles:`. Every group has a bool field `present`;
//     a quantifier ranges over the present slots only;
//   * scalars: a single named feature (`lane_left_exists`, `task_merge`).
// The flat layout is the order in which the features are listed (see FlatFeature below).
//
// Every feature has a type and a closed range [lo, hi]; the range is the verifier's domain and
// the source of the compiled evaluator's error margins. Bool features have range [0, 1] and are
// 1.0 (true) or 0.0 (false) in an observation.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace rbs::rulebase {

enum class FeatureType : std::uint8_t { kReal, kBool };

// One field of a record or group row, or one scalar feature.
struct FieldSpec {
  std::string name;          // "vx", "present", "lane_left_exists"
  FeatureType type = FeatureType::kReal;
  double lo = 0.0;           // inclusive lower bound of the domain
  double hi = 0.0;           // inclusive upper bound of the domain
  std::string unit;          // "m", "m/s", "" for dimensionless
  std::string doc;           // one line
};

// A record (slots == 1, not quantifiable) or a group (quantifiable, has `present`).
struct RowSpec {
  std::string name;              // "ego", "vehicles", "obstacles"
  int slots = 1;                 // number of slots in the flat layout
  bool quantifiable = false;     // true for groups, false for records
  std::vector<FieldSpec> fields; // same fields for every slot
};

// One feature of the flat observation, by its full name. This is the exchange format between
// a producer of observations (the simulator, a CSV file) and the rule base:
//   "ego.vx"            record `ego`, field `vx`
//   "vehicles.3.x"      group `vehicles`, slot 3, field `x`
//   "lane_left_exists"  scalar
struct FlatFeature {
  std::string name;
  std::string group;             // informational grouping for display ("ego", "vehicles", "lane")
  FeatureType type = FeatureType::kReal;
  double lo = 0.0;
  double hi = 0.0;
  std::string unit;
  std::string doc;
};

class Schema {
 public:
  Schema() = default;

  // Builds a schema from a flat feature list in observation order. Names with two parts are
  // record fields, three parts (middle one an integer slot) are group fields, one part scalars.
  // A row whose features have a slot index becomes a quantifiable group; it must have a bool
  // field `present`, the same fields in every slot, and slots numbered 0..n-1 contiguously.
  // Returns std::nullopt and sets *error (naming the offending feature) on malformed input.
  static std::optional<Schema> FromFlat(std::string name, std::vector<std::string> actions,
                                        const std::vector<FlatFeature>& features,
                                        std::string* error);

  const std::string& name() const { return name_; }
  const std::vector<std::string>& actions() const { return actions_; }
  const std::vector<RowSpec>& rows() const { return rows_; }
  const std::vector<FieldSpec>& scalars() const { return scalars_; }
  const std::vector<FlatFeature>& flat() const { return flat_; }

  // Number of doubles in one observation.
  int size() const { return static_cast<int>(flat_.size()); }
  int action_count() const { return static_cast<int>(actions_.size()); }

  // Lookups; -1 when absent.
  int ActionIndex(const std::string& action) const;
  int RowIndex(const std::string& row) const;
  int FieldIndex(int row, const std::string& field) const;
  int ScalarIndex(const std::string& scalar) const;
  int FlatIndex(const std::string& full_name) const;

  // Flat offset of (row, slot, field) and of a scalar.
  int Offset(int row, int slot, int field) const;
  int ScalarOffset(int scalar) const;

  // A stable 64-bit digest of names, types, ranges and actions (stored with every rule).
  std::uint64_t Digest() const;

 private:
  std::string name_;
  std::vector<std::string> actions_;
  std::vector<RowSpec> rows_;
  std::vector<FieldSpec> scalars_;
  std::vector<FlatFeature> flat_;
  std::vector<int> row_offset_;     // flat offset of slot 0, field 0 of each row
  std::vector<int> scalar_offset_;  // flat offset of each scalar
};

}  // namespace rbs::rulebase
