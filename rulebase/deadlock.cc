#include "rulebase/deadlock.h"

#include <algorithm>
#include <array>

namespace rbs::rulebase {

DeadlockChoice ChooseInDeadlock(const std::vector<Rule>& rules, std::span<const int> fired,
                                std::uint32_t valid) {
  std::array<int, 32> worst;
  worst.fill(-1);
  for (int i : fired) {
    const Rule& r = rules.at(static_cast<std::size_t>(i));
    for (int a : r.actions) {
      if (a >= 0 && a < 32) worst[static_cast<std::size_t>(a)] = std::max(worst[a], r.severity);
    }
  }
  DeadlockChoice c;
  c.valid = valid;
  for (int a = 0; a < 32; ++a) {
    if ((valid >> a & 1u) == 0) continue;
    const int s = worst[static_cast<std::size_t>(a)];
    if (c.allowed == 0 || s < c.severity) {
      c.allowed = std::uint32_t{1} << a;
      c.severity = s;
    } else if (s == c.severity) {
      c.allowed |= std::uint32_t{1} << a;
    }
  }
  return c;
}

std::string DescribeChoice(const DeadlockChoice& choice, const Schema& schema) {
  std::string out;
  for (int a = 0; a < schema.action_count() && a < 32; ++a) {
    if ((choice.allowed >> a & 1u) == 0) continue;
    out += (out.empty() ? "" : ", ") + schema.actions()[static_cast<std::size_t>(a)];
  }
  if (out.empty()) return "no action";
  return out + " (severity " + std::to_string(choice.severity) + ")";
}

}  // namespace rbs::rulebase
