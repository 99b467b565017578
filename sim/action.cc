#include "sim/action.h"

#include <algorithm>
#include <cctype>
#include <string>

namespace rbs::sim {
namespace {

constexpr std::array<std::string_view, kActionCount> kNames = {"LANE_LEFT", "IDLE", "LANE_RIGHT",
                                                               "FASTER", "SLOWER"};
constexpr std::array<std::string_view, kActionCount> kRuleNames = {"lane_left", "idle",
                                                                   "lane_right", "faster", "slower"};

}  // namespace

std::string_view ActionName(Action action) { return kNames[static_cast<int>(action)]; }

std::string_view ActionRuleName(Action action) { return kRuleNames[static_cast<int>(action)]; }

std::optional<Action> ParseAction(std::string_view name) {
  for (int i = 0; i < kActionCount; ++i) {
    if (name == kNames[i] || name == kRuleNames[i]) return static_cast<Action>(i);
  }
  return std::nullopt;
}

}  // namespace rbs::sim
