#pragma once
// The five meta-actions of highway-env's DiscreteMetaAction (highway_env/envs/common/action.py),
// with the same indices in every task (sim.md, "Actions").
#include <array>
#include <optional>
#include <string_view>

namespace rbs::sim {

enum class Action : int { kLaneLeft = 0, kIdle = 1, kLaneRight = 2, kFaster = 3, kSlower = 4 };

inline constexpr int kActionCount = 5;

// "LANE_LEFT", "IDLE", "LANE_RIGHT", "FASTER", "SLOWER" (highway-env's names).
std::string_view ActionName(Action action);

// The rule language's lower-case names: "lane_left", "idle", ...
std::string_view ActionRuleName(Action action);

// Parses either spelling; std::nullopt for anything else.
std::optional<Action> ParseAction(std::string_view name);

}  // namespace rbs::sim
