// libFuzzer target for the config readers: the `rbs train --config FILE` format
// (rl::ApplyConfigText, "key = value" lines) and the simulator's `key=value` settings read as
// JSON values (sim::SetConfigText, used by the CLI's --config and by scene files).
//
// Properties checked on every input:
//  * ApplyConfigText returns; every problem is one line "line N: ..."; on any problem the
//    config is unchanged; an accepted config written by ConfigToText reads back to the same
//    text (the run's config.txt reproduces the run);
//  * each line "key=value" given to SetConfigText either sets the key or returns one line,
//    leaving the config unchanged; Validate() of the result returns (no crash on any values).
#include <cstdint>
#include <sstream>
#include <string>

#include "fuzz/fuzz_util.h"
#include "rl/ppo_config.h"
#include "sim/config.h"

namespace {

using rbs::fuzz::Violated;

void FuzzPpoConfig(const std::string& text) {
  rbs::rl::PpoConfig config;
  const std::string before = rbs::rl::ConfigToText(config);
  const std::vector<std::string> problems = rbs::rl::ApplyConfigText(text, &config);
  if (!problems.empty()) {
    for (const std::string& p : problems) {
      if (!rbs::fuzz::OneLine(p) || p.rfind("line ", 0) != 0) {
        Violated("config_fuzz", "problem is not one line 'line N: ...'", p);
      }
    }
    if (rbs::rl::ConfigToText(config) != before) {
      Violated("config_fuzz", "a refused config text changed the config", text);
    }
    return;
  }
  (void)config.Validate();
  const std::string printed = rbs::rl::ConfigToText(config);
  rbs::rl::PpoConfig again;
  const std::vector<std::string> p2 = rbs::rl::ApplyConfigText(printed, &again);
  if (!p2.empty()) Violated("config_fuzz", "ConfigToText output is refused", printed + p2[0]);
  if (rbs::rl::ConfigToText(again) != printed) {
    Violated("config_fuzz", "ConfigToText does not round-trip", printed);
  }
}

bool Same(const rbs::sim::Config& a, const rbs::sim::Config& b) {
  return a.lanes_count == b.lanes_count && a.vehicles_count == b.vehicles_count &&
         a.vehicles_density == b.vehicles_density && a.ego_spacing == b.ego_spacing &&
         a.initial_lane_id == b.initial_lane_id &&
         a.initial_vehicle_count == b.initial_vehicle_count &&
         a.spawn_probability == b.spawn_probability && a.destination == b.destination &&
         a.other_vehicles_check_collisions == b.other_vehicles_check_collisions &&
         a.simulation_frequency == b.simulation_frequency &&
         a.policy_frequency == b.policy_frequency && a.duration == b.duration &&
         a.collision_reward == b.collision_reward && a.right_lane_reward == b.right_lane_reward &&
         a.high_speed_reward == b.high_speed_reward &&
         a.lane_change_reward == b.lane_change_reward &&
         a.merging_speed_reward == b.merging_speed_reward &&
         a.left_lane_reward == b.left_lane_reward && a.arrived_reward == b.arrived_reward &&
         a.reward_speed_range == b.reward_speed_range &&
         a.normalize_reward == b.normalize_reward && a.offroad_terminal == b.offroad_terminal &&
         a.target_speeds == b.target_speeds && a.randomize == b.randomize;
}

void FuzzSimConfig(const std::string& text) {
  rbs::sim::Config config = rbs::sim::HighwayV0Config();
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    const std::size_t eq = line.find('=');
    if (eq == std::string::npos) continue;
    const rbs::sim::Config before = config;
    const std::string err =
        rbs::sim::SetConfigText(&config, line.substr(0, eq), line.substr(eq + 1));
    if (!err.empty()) {
      if (!rbs::fuzz::OneLine(err)) Violated("config_fuzz", "error is not one line", err);
      if (!Same(config, before)) {
        Violated("config_fuzz", "a refused key changed the config", line);
      }
    }
  }
  for (const std::string& p : config.Validate()) {
    if (!rbs::fuzz::OneLine(p)) Violated("config_fuzz", "Validate problem is not one line", p);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 16 * 1024) return 0;
  const std::string text(reinterpret_cast<const char*>(data), size);
  FuzzPpoConfig(text);
  FuzzSimConfig(text);
  return 0;
}
