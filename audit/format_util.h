// Internal to audit/: small text helpers shared by the report and audit renderings.
#pragma once
#include <string>
#include <vector>

#include "json/json.h"
#include "rulebase/schema.h"

namespace rbs::audit::detail {

// The names of `actions` in the schema, joined by `sep`.
inline std::string ActionNames(const rulebase::Schema& schema, const std::vector<int>& actions,
                               const char* sep) {
  std::string s;
  for (int a : actions) s += (s.empty() ? "" : sep) + schema.actions()[a];
  return s;
}

inline std::string Join(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

// A JSON array of the strings, on one line: ["a", "b"].
inline std::string JsonStrings(const std::vector<std::string>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + json::Quote(v[i]);
  return s + "]";
}

}  // namespace rbs::audit::detail
