#pragma once
// Shared fixtures of the solver tests: a small toy schema and rule parsing.
#include <catch2/catch.hpp>
#include <string>
#include <vector>

#include "rulebase/rules.h"
#include "rulebase/schema.h"
#include "rulebase/schema_json.h"

namespace rbs::solver::testing {

// Five actions, an ego record, 4 vehicle slots, one bool scalar.
inline const rulebase::Schema& ToySchema() {
  static const rulebase::Schema schema = [] {
    std::string json =
        R"({"name": "toy", "actions": ["left", "idle", "right", "faster", "slower"], "features": [
        {"name": "ego.x", "type": "real", "lo": -100, "hi": 100},
        {"name": "ego.vx", "type": "real", "lo": 0, "hi": 40})";
    for (int s = 0; s < 4; ++s) {
      const std::string p = "vehicles." + std::to_string(s) + ".";
      json += R"(, {"name": ")" + p + R"(present", "type": "bool", "lo": 0, "hi": 1})";
      json += R"(, {"name": ")" + p + R"(x", "type": "real", "lo": -100, "hi": 100})";
      json += R"(, {"name": ")" + p + R"(y", "type": "real", "lo": -10, "hi": 10})";
      json += R"(, {"name": ")" + p + R"(vx", "type": "real", "lo": -20, "hi": 20})";
    }
    json += R"(, {"name": "flag", "type": "bool", "lo": 0, "hi": 1}]})";
    std::string error;
    auto s = rulebase::ParseSchemaJson(json, "toy.json", &error);
    if (!s) FAIL("toy schema: " << error);
    return *s;
  }();
  return schema;
}

// Parses rule text against `schema`; fails the test on a diagnostic.
inline std::vector<rulebase::Rule> Parse(const std::string& text,
                                         const rulebase::Schema& schema = ToySchema()) {
  rulebase::RuleParseResult r = rulebase::ParseRules(text, "test.rules", schema);
  if (!r.ok()) FAIL("rule text did not parse: " << r.ErrorText() << "\n" << text);
  return r.rules;
}

inline rulebase::Rule One(const std::string& text, const rulebase::Schema& schema = ToySchema()) {
  auto rules = Parse(text, schema);
  REQUIRE(rules.size() == 1);
  return rules[0];
}

}  // namespace rbs::solver::testing
