#pragma once
// Shared by the libFuzzer targets in fuzz/: the highway schema and the way a broken property
// is reported (abort, which libFuzzer records as a crash with the input that caused it).
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>

#include "rulebase/schema_json.h"

namespace rbs::fuzz {

[[noreturn]] inline void Violated(const char* target, const char* what, const std::string& detail) {
  std::fprintf(stderr, "%s: %s\n%s\n", target, what, detail.c_str());
  std::abort();
}

// examples/schemas/highway.json, read once.
inline const rulebase::Schema& HighwaySchema() {
  static const rulebase::Schema schema = [] {
    std::string error;
    std::optional<rulebase::Schema> s = rulebase::LoadSchemaFile(
        std::string(RBS_SOURCE_DIR) + "/examples/schemas/highway.json", &error);
    if (!s) Violated("fuzz", "cannot read the highway schema", error);
    return *s;
  }();
  return schema;
}

// A message must be one non-empty line (the house style's error format).
inline bool OneLine(const std::string& message) {
  return !message.empty() && message.find('\n') == std::string::npos;
}

}  // namespace rbs::fuzz
