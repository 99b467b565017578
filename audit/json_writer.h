#pragma once
// A minimal JSON writer for the reports (internal to audit/).
#include <cmath>
#include <cstdio>
#include <string>

namespace rbs::audit::json {

inline std::string Quote(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\r':
        out += "\\r";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char b[8];
          std::snprintf(b, sizeof b, "\\u%04x", c);
          out += b;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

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
