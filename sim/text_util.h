// Internal to sim/: number formatting shared by the config and observation messages.
#pragma once
#include <cstdio>
#include <string>

namespace rbs::sim::detail {

// `v` in printf's %g (six significant digits), as error messages show values.
inline std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

}  // namespace rbs::sim::detail
