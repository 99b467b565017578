#include "sim/config.h"

#include <cmath>

#include "sim/config_json.h"
#include "sim/text_util.h"

namespace rbs::sim {
namespace {

constexpr std::array<std::string_view, kTaskCount> kTaskNames = {
    "highway", "merge", "ego_merge", "intersection", "two_way", "u_turn"};

using detail::Num;

std::string Show(const json::Json& v) {
  if (v.is_number()) return Num(v.get<double>());
  if (v.is_string()) return json::Dump(v);
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  return std::string(json::TypeName(v));
}

}  // namespace

std::string_view TaskName(TaskId task) { return kTaskNames[static_cast<int>(task)]; }

std::optional<TaskId> ParseTask(std::string_view name) {
  for (int i = 0; i < kTaskCount; ++i) {
    if (kTaskNames[i] == name) return static_cast<TaskId>(i);
  }
  return std::nullopt;
}

std::vector<std::string> Config::Validate() const {
  std::vector<std::string> p;
  auto need = [&](bool ok, const std::string& msg) {
    if (!ok) p.push_back(msg);
  };
  need(lanes_count >= 1 && lanes_count <= 8,
       "lanes_count must be in [1, 8], got " + std::to_string(lanes_count));
  need(vehicles_count >= 0 && vehicles_count <= 200,
       "vehicles_count must be in [0, 200], got " + std::to_string(vehicles_count));
  // Spacing and density place vehicles along the road (Road::CreateRandom): beyond these, the
  // positions leave the road and the observation's ranges (ego.x at most 20 km).
  need(vehicles_density >= 0.05 && vehicles_density <= 20,
       "vehicles_density must be in [0.05, 20], got " + Num(vehicles_density));
  need(ego_spacing > 0 && ego_spacing <= 10,
       "ego_spacing must be in (0, 10], got " + Num(ego_spacing));
  need(initial_lane_id >= -1 && initial_lane_id < lanes_count,
       "initial_lane_id must be -1 (random) or in [0, lanes_count), got " +
           std::to_string(initial_lane_id));
  need(initial_vehicle_count >= 0 && initial_vehicle_count <= 50,
       "initial_vehicle_count must be in [0, 50], got " + std::to_string(initial_vehicle_count));
  need(spawn_probability >= 0 && spawn_probability <= 1,
       "spawn_probability must be in [0, 1], got " + Num(spawn_probability));
  need(destination == "o1" || destination == "o2" || destination == "o3",
       "destination must be \"o1\", \"o2\" or \"o3\", got " + json::Quote(destination));
  need(simulation_frequency >= 1 && simulation_frequency <= 1000,
       "simulation_frequency must be in [1, 1000], got " + std::to_string(simulation_frequency));
  need(policy_frequency >= 1 && policy_frequency <= simulation_frequency &&
           simulation_frequency % policy_frequency == 0,
       "policy_frequency must divide simulation_frequency, got " +
           std::to_string(policy_frequency));
  need(duration > 0, "duration must be > 0, got " + Num(duration));
  need(reward_speed_range[1] > reward_speed_range[0],
       "reward_speed_range must be increasing, got [" + Num(reward_speed_range[0]) + ", " +
           Num(reward_speed_range[1]) + "]");
  bool speeds_ok = target_speeds.size() >= 2 && target_speeds.size() <= 16;
  for (size_t i = 1; speeds_ok && i < target_speeds.size(); ++i) {
    speeds_ok = target_speeds[i] > target_speeds[i - 1];
  }
  need(speeds_ok, "target_speeds must be 2 to 16 increasing speeds");
  return p;
}

Config DefaultConfig(TaskId task) {
  Config c;
  switch (task) {
    case TaskId::kHighway:  // HighwayEnvFastNoNormalization: highway-fast + 50 s, 20 cars, density 2
      break;
    case TaskId::kMerge:
    case TaskId::kEgoMerge:
      c.simulation_frequency = 15;
      c.duration = 500;  // no limit in highway-env; the authors' trainer caps episodes at 500
      c.collision_reward = -1;
      c.right_lane_reward = 0.1;
      c.high_speed_reward = 0.2;
      c.merging_speed_reward = -0.5;
      c.lane_change_reward = -0.05;
      break;
    case TaskId::kIntersection:
      c.simulation_frequency = 15;
      c.duration = 13;
      c.collision_reward = -5;
      c.high_speed_reward = 1;
      c.arrived_reward = 1;
      c.reward_speed_range = {7.0, 9.0};
      c.normalize_reward = false;
      c.target_speeds = {0, 4.5, 9};
      break;
    case TaskId::kTwoWay:
      c.simulation_frequency = 15;
      c.duration = 500;  // the authors' two-way ends on a crash only (trainer cap 500)
      c.collision_reward = 0;
      c.high_speed_reward = 0.8;
      c.left_lane_reward = 0.2;
      break;
    case TaskId::kUTurn:
      c.simulation_frequency = 15;
      c.duration = 10;
      c.collision_reward = -1;
      c.left_lane_reward = 0.1;
      c.high_speed_reward = 0.4;
      c.reward_speed_range = {8.0, 24.0};
      c.target_speeds = {8, 16, 24};
      break;
  }
  return c;
}

Config HighwayV0Config() {
  Config c;
  c.lanes_count = 4;
  c.vehicles_count = 50;
  c.vehicles_density = 1.0;
  c.ego_spacing = 2.0;
  c.simulation_frequency = 15;
  c.duration = 40;
  c.target_speeds = {20, 25, 30};
  c.other_vehicles_check_collisions = true;
  c.randomize = false;
  return c;
}

Config HighwayFastV0Config() {
  Config c = HighwayV0Config();
  c.lanes_count = 3;
  c.vehicles_count = 20;
  c.simulation_frequency = 5;
  c.duration = 30;
  c.ego_spacing = 1.5;
  c.other_vehicles_check_collisions = false;
  return c;
}

const std::vector<std::string>& ConfigKeys() {
  static const std::vector<std::string> kKeys = {
      "lanes_count", "vehicles_count", "vehicles_density", "ego_spacing", "initial_lane_id",
      "initial_vehicle_count", "spawn_probability", "destination",
      "other_vehicles_check_collisions", "simulation_frequency", "policy_frequency", "duration",
      "collision_reward", "right_lane_reward", "high_speed_reward", "lane_change_reward",
      "merging_speed_reward", "left_lane_reward", "arrived_reward", "reward_speed_range",
      "normalize_reward", "offroad_terminal", "target_speeds", "randomize"};
  return kKeys;
}

std::string SetConfigKey(Config* config, std::string_view key, const json::Json& value) {
  Config c = *config;
  const std::string k(key);
  auto want_int = [&](int* field) -> std::string {
    if (!value.is_number() || value.get<double>() != std::floor(value.get<double>()) ||
        std::fabs(value.get<double>()) > 1e9) {
      return k + " must be an integer, got " + Show(value);
    }
    *field = static_cast<int>(value.get<double>());
    return "";
  };
  auto want_num = [&](double* field) -> std::string {
    if (!value.is_number()) return k + " must be a number, got " + Show(value);
    // A JSON number such as 1e400 reads as infinity, which no setting allows.
    if (!std::isfinite(value.get<double>())) return k + " must be a finite number, got " + Show(value);
    *field = value.get<double>();
    return "";
  };
  auto want_bool = [&](bool* field) -> std::string {
    if (!value.is_boolean()) return k + " must be true or false, got " + Show(value);
    *field = value.get<bool>();
    return "";
  };
  auto want_list = [&](std::vector<double>* field) -> std::string {
    if (!value.is_array()) return k + " must be an array of numbers, got " + Show(value);
    std::vector<double> out;
    for (const json::Json& e : value) {
      if (!e.is_number() || !std::isfinite(e.get<double>())) {
        return k + " must be an array of finite numbers, got an element " + Show(e);
      }
      out.push_back(e.get<double>());
    }
    *field = out;
    return "";
  };
  std::string err;
  if (k == "lanes_count") err = want_int(&c.lanes_count);
  else if (k == "vehicles_count") err = want_int(&c.vehicles_count);
  else if (k == "vehicles_density") err = want_num(&c.vehicles_density);
  else if (k == "ego_spacing") err = want_num(&c.ego_spacing);
  else if (k == "initial_lane_id") {
    if (value.is_null()) c.initial_lane_id = -1;
    else err = want_int(&c.initial_lane_id);
  } else if (k == "initial_vehicle_count") err = want_int(&c.initial_vehicle_count);
  else if (k == "spawn_probability") err = want_num(&c.spawn_probability);
  else if (k == "destination") {
    if (!value.is_string()) err = k + " must be a string, got " + Show(value);
    else c.destination = value.get<std::string>();
  } else if (k == "other_vehicles_check_collisions") err = want_bool(&c.other_vehicles_check_collisions);
  else if (k == "simulation_frequency") err = want_int(&c.simulation_frequency);
  else if (k == "policy_frequency") err = want_int(&c.policy_frequency);
  else if (k == "duration") err = want_num(&c.duration);
  else if (k == "collision_reward") err = want_num(&c.collision_reward);
  else if (k == "right_lane_reward") err = want_num(&c.right_lane_reward);
  else if (k == "high_speed_reward") err = want_num(&c.high_speed_reward);
  else if (k == "lane_change_reward") err = want_num(&c.lane_change_reward);
  else if (k == "merging_speed_reward") err = want_num(&c.merging_speed_reward);
  else if (k == "left_lane_reward") err = want_num(&c.left_lane_reward);
  else if (k == "arrived_reward") err = want_num(&c.arrived_reward);
  else if (k == "reward_speed_range") {
    std::vector<double> r;
    err = want_list(&r);
    if (err.empty() && r.size() != 2) err = k + " must have 2 numbers, got " + std::to_string(r.size());
    if (err.empty()) c.reward_speed_range = {r[0], r[1]};
  } else if (k == "normalize_reward") err = want_bool(&c.normalize_reward);
  else if (k == "offroad_terminal") err = want_bool(&c.offroad_terminal);
  else if (k == "target_speeds") err = want_list(&c.target_speeds);
  else if (k == "randomize") err = want_bool(&c.randomize);
  else {
    std::string all;
    for (const std::string& name : ConfigKeys()) all += (all.empty() ? "" : ", ") + name;
    return "unknown config key " + json::Quote(k) + " (known: " + all + ")";
  }
  if (!err.empty()) return err;
  *config = c;
  return "";
}

std::string SetConfigText(Config* config, std::string_view key, std::string_view text) {
  std::optional<json::Json> v = json::Parse(text, nullptr, {.max_depth = 64});
  if (!v) v = json::Json(std::string(text));
  return SetConfigKey(config, key, *v);
}

}  // namespace rbs::sim
