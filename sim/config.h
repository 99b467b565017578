#pragma once
// Tasks and their configuration. Config keys are named exactly as highway-env's config keys
// (`lanes_count`, `vehicles_count`, `simulation_frequency`, `policy_frequency`, `duration`, ...)
// and mean the same; `randomize` and `other_vehicles_check_collisions` are ours (the latter is
// envpool's name for highway-fast's `check_collisions = False` on traffic).
#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>


namespace rbs::sim {

// The six tasks, in the order of the observation's one-hot task id.
enum class TaskId : int {
  kHighway = 0,
  kMerge = 1,
  kEgoMerge = 2,
  kIntersection = 3,
  kTwoWay = 4,
  kUTurn = 5
};
inline constexpr int kTaskCount = 6;

// "highway", "merge", "ego_merge", "intersection", "two_way", "u_turn".
std::string_view TaskName(TaskId task);
std::optional<TaskId> ParseTask(std::string_view name);

struct Config {
  // Road and traffic.
  int lanes_count = 3;            // highway: number of lanes (1..8)
  int vehicles_count = 20;        // highway: IDM vehicles besides the ego (0..200)
  double vehicles_density = 2.0;  // highway: traffic density (spacing = 1/density), > 0
  double ego_spacing = 1.5;       // highway: spacing factor of the ego's placement, > 0
  int initial_lane_id = -1;       // highway: the ego's lane id, -1 = random
  int initial_vehicle_count = 10;   // intersection: spawn attempts at reset (the last is skipped)
  double spawn_probability = 0.6;   // intersection: spawn probability after every step, [0, 1]
  std::string destination = "o1";  // intersection: the ego's destination node ("o1": left turn)
  bool other_vehicles_check_collisions = false;  // highway: traffic-traffic collisions checked
  // Time. simulation_frequency must be a multiple of policy_frequency.
  int simulation_frequency = 5;  // Hz, 1..1000
  int policy_frequency = 1;      // Hz, 1..simulation_frequency
  double duration = 50.0;        // s; truncation when policy steps / policy_frequency >= duration
  // Rewards (each task uses the terms it defines; see world.h).
  double collision_reward = -1.0;
  double right_lane_reward = 0.1;
  double high_speed_reward = 0.4;
  double lane_change_reward = 0.0;
  double merging_speed_reward = -0.5;
  double left_lane_reward = 0.1;
  double arrived_reward = 1.0;
  std::array<double, 2> reward_speed_range = {20.0, 30.0};  // m/s
  bool normalize_reward = true;
  bool offroad_terminal = false;
  // The ego's target speeds (m/s, uniform grid, 2..16 values, increasing).
  std::vector<double> target_speeds = {0, 5, 10, 15, 20, 25, 30};
  // Per-episode randomized control parameters (world.h lists them per task).
  bool randomize = true;

  // Every problem, one line each ("duration must be > 0, got -1"); empty when valid.
  std::vector<std::string> Validate() const;
};

// The paper's task variants (safe-rl.md section 1.2) on highway-env v1.5 semantics.
Config DefaultConfig(TaskId task);
// Stock highway-env configurations of the highway task.
Config HighwayV0Config();      // 4 lanes, 50 vehicles, 15 Hz, 40 s, target speeds 20/25/30
Config HighwayFastV0Config();  // 3 lanes, 20 vehicles, 5 Hz, 30 s, target speeds 20/25/30

// Every key SetConfigText accepts, in Config order.
const std::vector<std::string>& ConfigKeys();
// Sets one key from command-line text, read as JSON when it parses ("3", "true", "[20,25]")
// and as a string otherwise: numbers, booleans, strings, arrays of numbers. Returns an error
// message naming the key, the value and what is allowed; `config` is unchanged then. Ranges
// and cross-key constraints are checked by Config::Validate (World::Create calls it).
std::string SetConfigText(Config* config, std::string_view key, std::string_view text);

}  // namespace rbs::sim
