#pragma once
// Helpers shared by the rulebase tests: the highway schema from examples/, a toy schema.
#include <string>

#include <catch2/catch.hpp>

#include "rulebase/rules.h"
#include "rulebase/schema.h"
#include "rulebase/schema_json.h"

namespace rbs::test {

inline const rulebase::Schema& HighwaySchema() {
  static const rulebase::Schema schema = [] {
    std::string error;
    auto s = rulebase::LoadSchemaFile(std::string(RBS_SOURCE_DIR) +
                                          "/examples/schemas/highway.json", &error);
    if (!s) FAIL(error);
    return *s;
  }();
  return schema;
}

// A toy schema: record `me` (x, speed), group `cars` with 3 slots (present, x, v, fast),
// scalars `wet` (bool) and `limit` (real); actions go, stop, turn.
inline const rulebase::Schema& ToySchema() {
  static const rulebase::Schema schema = [] {
    using rulebase::FeatureType;
    std::vector<rulebase::FlatFeature> f;
    auto add = [&f](const std::string& n, FeatureType t, double lo, double hi) {
      f.push_back({n, "", t, lo, hi, "", ""});
    };
    add("me.x", FeatureType::kReal, -100, 100);
    add("me.speed", FeatureType::kReal, 0, 50);
    for (int s = 0; s < 3; ++s) {
      const std::string p = "cars." + std::to_string(s) + ".";
      add(p + "present", FeatureType::kBool, 0, 1);
      add(p + "x", FeatureType::kReal, -100, 100);
      add(p + "v", FeatureType::kReal, -30, 30);
      add(p + "fast", FeatureType::kBool, 0, 1);
    }
    add("wet", FeatureType::kBool, 0, 1);
    add("limit", FeatureType::kReal, 0, 40);
    std::string error;
    auto s = rulebase::Schema::FromFlat("toy", {"go", "stop", "turn"}, f, &error);
    if (!s) FAIL(error);
    return *s;
  }();
  return schema;
}

inline std::string ReadSource(const std::string& rel) {
  std::string error;
  auto text = rulebase::ReadTextFile(std::string(RBS_SOURCE_DIR) + "/" + rel, &error);
  if (!text) FAIL(error);
  return *text;
}

// Parses and requires success.
inline std::vector<rulebase::Rule> MustParse(const std::string& text,
                                             const rulebase::Schema& schema) {
  rulebase::RuleParseResult r = rulebase::ParseRules(text, "test.rules", schema);
  INFO(r.ErrorText());
  REQUIRE(r.ok());
  return r.rules;
}

// The first diagnostic's full text, or "" when the text parses.
inline std::string FirstError(const std::string& text, const rulebase::Schema& schema) {
  rulebase::RuleParseResult r = rulebase::ParseRules(text, "t.rules", schema);
  return r.ok() ? std::string() : r.diagnostics.front().ToString();
}

}  // namespace rbs::test
