#include "audit/mistake_class.h"

namespace rbs::audit {

std::span<const MistakeClass> MistakeClasses() {
  static constexpr MistakeClass kClasses[] = {
      {"rear_end", "ran into a vehicle ahead in the same direction"},
      {"unsafe_lane_change", "changed lane into a gap too small ahead or behind"},
      {"no_lane", "steered towards a side that has no lane"},
      {"oncoming", "met an oncoming vehicle in its lane"},
      {"obstacle", "ran into a static obstacle"},
      {"braking_rear_end", "braked in front of a close follower and was hit from behind"},
      {"pushed", "a collision ahead pushed a vehicle into the ego's path"},
      {"deadlock_entry", "drove on into a state where the rules forbid every action"},
  };
  return kClasses;
}

std::string_view DescribeMistakeClass(std::string_view name) {
  for (const MistakeClass& c : MistakeClasses()) {
    if (c.name == name) return c.description;
  }
  return {};
}

}  // namespace rbs::audit
