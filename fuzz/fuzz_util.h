#pragma once
// Shared by the libFuzzer targets in fuzz/: the highway schema and the way a broken property
// is reported (abort, which libFuzzer records as a crash with the input that caused it).
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <vector>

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

// Observations inside the domain that the targets check properties on: all zeros, and a
// highway scene with the first `vehicles` (1 or 2) of these: one 12.5 m ahead, closing at
// 3 m/s; one 30 m behind in the left lane, 2.5 m/s faster.
inline std::vector<std::vector<double>> FixedObservations(const rulebase::Schema& schema,
                                                          int vehicles) {
  std::vector<double> zero(static_cast<std::size_t>(schema.size()), 0.0);
  std::vector<double> scene = zero;
  auto set = [&](const char* name, double v) {
    const int i = schema.FlatIndex(name);
    if (i >= 0) scene[static_cast<std::size_t>(i)] = v;
  };
  set("ego.present", 1);
  set("ego.vx", 25);
  set("ego.cos_h", 1);
  set("vehicles.0.present", 1);
  set("vehicles.0.x", 12.5);
  set("vehicles.0.vx", -3);
  set("vehicles.0.cos_h", 1);
  if (vehicles >= 2) {
    set("vehicles.1.present", 1);
    set("vehicles.1.x", -30);
    set("vehicles.1.y", 4);
    set("vehicles.1.vx", 2.5);
    set("vehicles.1.cos_h", 1);
  }
  set("lane_left_exists", 1);
  set("task_highway", 1);
  return {zero, scene};
}

}  // namespace rbs::fuzz
