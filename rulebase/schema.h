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

// A fact every real observation satisfies (a domain invariant). The verifier assumes the
// invariants of its schema in every check, so its witnesses and counter-examples satisfy them;
// CheckInvariants (invariants.h) tests one observation. Declared by the schema's producer
// (the simulator for the built-in highway schema, or the "invariants" list of a schema JSON).
enum class InvariantKind : std::uint8_t {
  kAlways,        // bool `features[0]` is 1 in every observation ("ego.present")
  kUnitPair,      // in every present slot of `row` (every observation for a record):
                  // fields[0]^2 + fields[1]^2 = 1 within `tolerance` (a heading cos/sin pair)
  kDisc,          // in every present slot of group `row`: fields[0]^2 + fields[1]^2 <= radius^2
  kAbsentZero,    // in every slot of group `row` whose `present` is 0, every field is 0
  kPresentFirst,  // the present slots of group `row` come first (present_j >= present_{j+1})
  kOneHot,        // exactly one of the bool `features` (>= 2 flat names) is 1
  kForward,       // record `row` moves forward: fields[0] * fields[2] + fields[1] * fields[3] >= 0
                  // (its velocity (vx, vy) has a non-negative component along its heading
                  // (cos_h, sin_h))
};

// "always", "unit", "disc", "absent_zero", "present_first", "one_hot", "forward" (the JSON
// "kind").
const char* InvariantKindName(InvariantKind kind);
// The kind with that name; std::nullopt for an unknown name.
std::optional<InvariantKind> InvariantKindFromName(const std::string& name);

struct Invariant {
  InvariantKind kind = InvariantKind::kAlways;
  std::string row;                    // kUnitPair, kDisc, kAbsentZero, kPresentFirst
  std::vector<std::string> fields;    // kUnitPair, kDisc: the two real fields of `row`;
                                      // kForward: vx, vy, cos_h, sin_h
  std::vector<std::string> features;  // kAlways: one flat name; kOneHot: two or more
  double tolerance = 0.0;             // kUnitPair: |x^2 + y^2 - 1| <= tolerance, in [0, 0.5)
  double radius = 0.0;                // kDisc: > 0

  // Resolved by Schema::AddInvariant: the row index, the fields' indices in the row, the
  // features' flat offsets.
  int row_index = -1;
  std::vector<int> field_index;
  std::vector<int> offsets;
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
  // Invariants are not part of it: they narrow the verifier's domain to the real observations
  // but do not change what a rule means on an observation.
  std::uint64_t Digest() const;

  // The domain invariants, in declaration order.
  const std::vector<Invariant>& invariants() const { return invariants_; }
  // Checks `inv` against the schema (names exist, types fit, numbers in range), resolves its
  // indices and appends it. On bad input returns false and sets *error naming the bad value;
  // the schema is unchanged then.
  bool AddInvariant(Invariant inv, std::string* error);
  // The invariant in one line: "vehicles: cos_h^2 + sin_h^2 = 1 (within 1e-06) when present".
  std::string InvariantText(const Invariant& inv) const;

 private:
  std::string name_;
  std::vector<std::string> actions_;
  std::vector<RowSpec> rows_;
  std::vector<FieldSpec> scalars_;
  std::vector<FlatFeature> flat_;
  std::vector<int> row_offset_;     // flat offset of slot 0, field 0 of each row
  std::vector<int> scalar_offset_;  // flat offset of each scalar
  std::vector<Invariant> invariants_;
};

}  // namespace rbs::rulebase
