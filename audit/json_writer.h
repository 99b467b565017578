#pragma once
// A minimal JSON writer for the reports (internal to audit/).
#include <cmath>
#include <cstdio>
#include <string>

#include "rulebase/json.h"

namespace rbs::audit::json {

inline std::string Quote(const std::string& s) { return rulebase::JsonQuote(s); }

// Shortest round-trip representation; JSON has no NaN/inf (null).
inline std::string Number(double v) {
  if (!std::isfinite(v)) return "null";
  char b[40];
  for (int p = 1; p <= 17; ++p) {
    std::snprintf(b, sizeof b, "%.*g", p, v);
    if (std::strtod(b, nullptr) == v) break;
  }
  return b;
}

inline std::string Number(std::int64_t v) { return std::to_string(v); }

}  // namespace rbs::audit::json
