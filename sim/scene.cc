// Scene files, traces and episode re-simulation (scene-format.md).
#include "sim/scene.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "json/json.h"
#include "sim/config_json.h"
#include "sim/observation.h"
#include "sim/text_util.h"

namespace rbs::sim {
namespace {

using json::Json;

struct SceneError {
  std::string message;
};

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw SceneError{path + ": " + what};
}

// The JSON path of member `key` of the value at `path`: `$.a.speed`, or `$.a["s\n"]` (the key
// as a JSON string) when the key is not a plain name, so that a message stays one line.
std::string Member(const std::string& path, const std::string& key) {
  bool plain = !key.empty() && !std::isdigit(static_cast<unsigned char>(key[0]));
  for (const char c : key) plain &= std::isalnum(static_cast<unsigned char>(c)) || c == '_';
  return plain ? path + "." + key : path + "[" + json::Quote(key) + "]";
}

std::string Got(const Json& v) { return std::string("got ") + std::string(json::TypeName(v)); }
const std::string& Str(const Json& v) { return v.get_ref<const std::string&>(); }

// Positions, speeds, headings and the other numbers of a scene: finite and at most 1e9 in
// magnitude (a JSON number such as 1e400 reads as infinity).
constexpr double kMaxSceneNumber = 1e9;

double Number(const Json& v, const std::string& path) {
  if (!v.is_number()) Fail(path, "must be a number, " + Got(v));
  const double x = v.get<double>();
  if (!std::isfinite(x) || std::fabs(x) > kMaxSceneNumber) {
    Fail(path, "must be a finite number in [-1e9, 1e9], got " +
                   (std::isfinite(x) ? json::Number(x) : std::string("a number beyond a double")));
  }
  return x;
}

void CheckKeys(const Json& obj, const std::string& path,
               const std::vector<std::string>& known) {
  for (const auto& [key, value] : obj.items()) {
    bool ok = false;
    for (const std::string& k : known) ok |= (k == key);
    if (!ok) {
      std::string all;
      for (const std::string& k : known) all += (all.empty() ? "" : ", ") + k;
      Fail(Member(path, key), "unknown key (known: " + all + ")");
    }
  }
}

Config SceneDefaults(const std::string& scenario) {
  if (scenario == "straight" || scenario == "highway") return HighwayV0Config();
  Config c = DefaultConfig(*ParseTask(scenario));
  c.randomize = false;
  return c;
}

TaskId SceneTask(const std::string& scenario) {
  if (scenario == "straight") return TaskId::kHighway;
  return *ParseTask(scenario);
}

LaneIndex ParseLane(const Json& v, const std::string& path, const RoadNetwork& net,
                    const std::string& scenario) {
  if (!v.is_array() || v.size() != 3 || !v[0].is_string() || !v[1].is_string() ||
      !v[2].is_number()) {
    Fail(path, "must be [from, to, id] (two node names and a lane id), " + Got(v));
  }
  const std::string& from = Str(v[0]);
  const std::string& to = Str(v[1]);
  const double id = v[2].get<double>();
  // No lane id is large: one outside [-1000, 1000] is unknown (and is never cast to int).
  const bool small = std::fabs(id) <= 1000;
  const LaneIndex li{net.Node(from), net.Node(to), small ? static_cast<int>(id) : -1};
  if (!small || id != std::floor(id) || net.Flat(li) < 0 || li.from < 0 || li.to < 0) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%g", id);
    Fail(path, "unknown lane [" + json::Quote(from) + ", " + json::Quote(to) + ", " + buf +
                   "] on scenario " +
                   scenario);
  }
  return li;
}

// A position `s` along `lane` must be on the lane, and its world point inside the
// observation's declared ranges (FeatureSchema: ego.x, ego.y), or the first observation would
// leave the domain the shield can judge.
void CheckOnRoad(const Lane& lane, double s, const std::string& path) {
  if (s < 0 || s > lane.length()) {
    Fail(path, "must be on the lane, in [0, " + detail::Num(lane.length()) + "] m, got " + detail::Num(s));
  }
  const Vec2 p = lane.Position(s, 0.0);
  for (const Feature& f : FeatureSchema()) {
    const double value = f.name == "ego.x" ? p.x : f.name == "ego.y" ? p.y : 0.0;
    if ((f.name == "ego.x" || f.name == "ego.y") && !(value >= f.lo && value <= f.hi)) {
      Fail(path, "puts the vehicle at " + f.name.substr(4) + " = " + detail::Num(value) +
                     " m, outside the observation's range [" + detail::Num(f.lo) + ", " +
                     detail::Num(f.hi) + "]");
    }
  }
}

Vehicle ParseVehicle(const Json& v, const std::string& path, const Road& road,
                     const Config& config, const std::string& scenario) {
  if (!v.is_object()) Fail(path, "must be an object, " + Got(v));
  CheckKeys(v, path,
            {"role", "lane", "s", "speed", "heading", "target_speeds", "target_speed", "delta",
             "timer", "enable_lane_change", "route", "check_collisions"});
  const Json* role = json::Find(v, "role");
  if (role == nullptr) Fail(path, "missing key \"role\" (ego, idm or obstacle)");
  if (!role->is_string() ||
      (Str(*role) != "ego" && Str(*role) != "idm" && Str(*role) != "obstacle")) {
    Fail(path + ".role", "must be \"ego\", \"idm\" or \"obstacle\"");
  }
  const std::string r = Str(*role);
  const Json* lane_v = json::Find(v, "lane");
  if (lane_v == nullptr) Fail(path, "missing key \"lane\"");
  const RoadNetwork& net = road.network();
  const LaneIndex li = ParseLane(*lane_v, path + ".lane", net, scenario);
  const Lane& lane = net.GetLane(li);
  const double s = json::Find(v, "s") ? Number(*json::Find(v, "s"), path + ".s") : 0.0;
  CheckOnRoad(lane, s, path + ".s");
  if (r == "obstacle") return road.MakeObstacle(lane.Position(s, 0.0));
  const Json* speed_v = json::Find(v, "speed");
  if (speed_v == nullptr) Fail(path, "missing key \"speed\"");
  const double speed = Number(*speed_v, path + ".speed");
  if (speed < 0 || speed > Vehicle::kMaxSpeed) {
    // Vehicles do not reverse (the observation's `forward` invariant); kMaxSpeed is the
    // dynamics' clip.
    Fail(path + ".speed", "must be in [0, " + detail::Num(Vehicle::kMaxSpeed) + "] m/s, got " +
                              detail::Num(speed));
  }
  double heading = lane.HeadingAt(s);
  if (const Json* h = json::Find(v, "heading"); h != nullptr && !h->is_null()) {
    heading = Number(*h, path + ".heading");
  }
  Vehicle x = road.MakeVehicle(r == "ego" ? VehicleKind::kEgo : VehicleKind::kIdm,
                               lane.Position(s, 0.0), heading, speed);
  x.timer = 0.0;
  if (const Json* t = json::Find(v, "target_speed")) {
    x.target_speed = Number(*t, path + ".target_speed");
  }
  if (const Json* d = json::Find(v, "delta")) x.delta = Number(*d, path + ".delta");
  if (const Json* t = json::Find(v, "timer")) x.timer = Number(*t, path + ".timer");
  if (const Json* e = json::Find(v, "enable_lane_change")) {
    if (!e->is_boolean()) Fail(path + ".enable_lane_change", "must be true or false, " + Got(*e));
    x.enable_lane_change = e->get<bool>();
  }
  if (const Json* c = json::Find(v, "check_collisions")) {
    if (!c->is_boolean()) Fail(path + ".check_collisions", "must be true or false, " + Got(*c));
    x.check_collisions = c->get<bool>();
  }
  if (const Json* route = json::Find(v, "route"); route != nullptr && !route->is_null()) {
    if (!route->is_array() || route->size() < 2) {
      Fail(path + ".route", "must be a list of at least 2 node names, " + Got(*route));
    }
    std::vector<int> nodes;
    for (size_t k = 0; k < route->size(); ++k) {
      const Json& n = (*route)[k];
      const std::string p = path + ".route[" + std::to_string(k) + "]";
      if (!n.is_string()) Fail(p, "must be a node name, " + Got(n));
      if (net.Node(Str(n)) < 0) Fail(p, "unknown node " + json::Quote(Str(n)));
      nodes.push_back(net.Node(Str(n)));
    }
    // ControlledVehicle.plan_route_to: the first hop is the vehicle's own lane index (with its
    // lane id), the later hops have lane id None (-1).
    if (nodes[0] != x.lane_index.from || nodes[1] != x.lane_index.to) {
      Fail(path + ".route", "must start with the road of the vehicle's lane \"" +
                                net.NodeName(x.lane_index.from) + "\", \"" +
                                net.NodeName(x.lane_index.to) + "\", got \"" +
                                net.NodeName(nodes[0]) + "\", \"" + net.NodeName(nodes[1]) + "\"");
    }
    x.route.clear();
    x.route.push_back(x.lane_index);
    for (size_t k = 1; k + 1 < nodes.size(); ++k) {
      if (net.EdgeLaneCount(nodes[k], nodes[k + 1]) == 0) {
        Fail(path + ".route", "no road from \"" + net.NodeName(nodes[k]) + "\" to \"" +
                                  net.NodeName(nodes[k + 1]) + "\"");
      }
      x.route.push_back({nodes[k], nodes[k + 1], -1});
    }
    x.has_route = true;
  }
  if (r == "ego") {
    std::vector<double> speeds = config.target_speeds;
    if (const Json* ts = json::Find(v, "target_speeds")) {
      Config probe = config;
      const std::string err = SetConfigKey(&probe, "target_speeds", *ts);
      if (!err.empty()) Fail(path + ".target_speeds", "must be an array of numbers");
      speeds = probe.target_speeds;
      bool ok = speeds.size() >= 2 && speeds.size() <= 16;
      for (size_t k = 1; ok && k < speeds.size(); ++k) ok = speeds[k] > speeds[k - 1];
      if (!ok) Fail(path + ".target_speeds", "must be 2 to 16 increasing speeds");
    }
    TargetSpeeds t;
    t.count = static_cast<int>(speeds.size());
    for (int k = 0; k < t.count; ++k) t.values[k] = speeds[k];
    road.InitMdp(&x, t);
  }
  return x;
}

void Parse(const Json& doc, Scene* scene) {
  if (!doc.is_object()) Fail("$", "must be an object, " + Got(doc));
  CheckKeys(doc, "$", {"scenario", "config", "vehicles", "actions"});
  const Json* sc = json::Find(doc, "scenario");
  if (sc == nullptr) Fail("$", "missing key \"scenario\"");
  const std::vector<std::string> scenarios = {"straight", "highway", "merge", "ego_merge",
                                              "intersection", "two_way", "u_turn"};
  bool known = false;
  for (const std::string& s : scenarios) known |= sc->is_string() && Str(*sc) == s;
  if (!known) {
    Fail("$.scenario", "must be one of straight, highway, merge, ego_merge, intersection, "
                       "two_way, u_turn");
  }
  scene->scenario = Str(*sc);
  Config config = SceneDefaults(scene->scenario);
  if (const Json* cfg = json::Find(doc, "config")) {
    if (!cfg->is_object()) Fail("$.config", "must be an object, " + Got(*cfg));
    for (const auto& [key, value] : cfg->items()) {
      const std::string err = SetConfigKey(&config, key, value);
      if (!err.empty()) Fail(Member("$.config", key), err);
    }
    const std::vector<std::string> problems = config.Validate();
    if (!problems.empty()) Fail("$.config", problems.front());
  }
  scene->config = config;
  World world(SceneTask(scene->scenario), config);
  Road road(world.road().network_ptr(), ScenarioIdm(scene->scenario),
            scene->scenario == "intersection");
  const Json* vs = json::Find(doc, "vehicles");
  if (vs == nullptr) Fail("$", "missing key \"vehicles\"");
  if (!vs->is_array()) Fail("$.vehicles", "must be an array, " + Got(*vs));
  scene->vehicles.clear();
  int egos = 0;
  for (size_t k = 0; k < vs->size(); ++k) {
    const std::string path = "$.vehicles[" + std::to_string(k) + "]";
    const Vehicle v = ParseVehicle((*vs)[k], path, road, config, scene->scenario);
    if (v.kind == VehicleKind::kEgo && ++egos > 1) {
      Fail(path + ".role", "a second \"ego\" (exactly one vehicle must be the ego)");
    }
    if (v.is_obstacle()) {
      road.AddObject(v);
      scene->vehicles.push_back({v.kind, true, static_cast<int>(road.objects().size()) - 1});
    } else {
      const int i = road.AddVehicle(v);
      scene->vehicles.push_back({v.kind, false, i});
    }
  }
  if (egos == 0) Fail("$.vehicles", "no vehicle has role \"ego\" (exactly one must)");
  scene->actions.clear();
  if (const Json* as = json::Find(doc, "actions")) {
    if (!as->is_array()) Fail("$.actions", "must be an array of action names, " + Got(*as));
    for (size_t k = 0; k < as->size(); ++k) {
      const Json& a = (*as)[k];
      const std::string path = "$.actions[" + std::to_string(k) + "]";
      const std::optional<Action> act = a.is_string() ? ParseAction(Str(a)) : std::nullopt;
      if (!act) Fail(path, "must be LANE_LEFT, IDLE, LANE_RIGHT, FASTER or SLOWER");
      scene->actions.push_back(*act);
    }
  }
  world.LoadScene(std::move(road));
  scene->world = std::move(world);
}

}  // namespace

bool ParseScene(std::string_view json_text, Scene* scene, std::string* error) {
  const std::optional<Json> doc =
      json::Parse(json_text, error, {.max_depth = 64, .unique_keys = true});
  if (!doc) return false;
  Scene out;
  try {
    Parse(*doc, &out);
  } catch (const SceneError& e) {
    *error = e.message;
    return false;
  }
  *scene = std::move(out);
  return true;
}

void ReplayScene(Scene* scene, bool frames,
                 const std::function<void(int step, const World& world)>& on_state) {
  World& w = scene->world;
  on_state(0, w);
  int frame_count = 0;
  for (size_t k = 0; k < scene->actions.size(); ++k) {
    if (frames) {
      w.StepWithFrames(scene->actions[k], [&](int) { on_state(++frame_count, w); });
    } else {
      w.Step(scene->actions[k]);
      on_state(static_cast<int>(k) + 1, w);
    }
  }
}

std::string TraceHeader() {
  return "step,index,role,x,y,heading,speed,lane_from,lane_to,lane_id,crashed\n";
}

std::string TraceRows(const Scene& scene, int step, const World& world) {
  std::string out;
  const Road& road = world.road();
  const RoadNetwork& net = road.network();
  char buf[256];
  for (size_t k = 0; k < scene.vehicles.size(); ++k) {
    const SceneVehicle& sv = scene.vehicles[k];
    const Vehicle& v = sv.is_object ? road.objects()[sv.index] : road.vehicles()[sv.index];
    const char* role = v.kind == VehicleKind::kEgo ? "ego"
                       : v.kind == VehicleKind::kIdm ? "idm"
                                                     : "obstacle";
    // Sized from snprintf's count, so a row with huge coordinates is never cut short.
    auto row = [&](char* dst, std::size_t n) {
      return std::snprintf(dst, n, "%d,%zu,%s,%.6f,%.6f,%.6f,%.6f,%s,%s,%d,%d\n", step, k, role,
                           v.position.x, v.position.y, v.heading, v.speed,
                           net.NodeName(v.lane_index.from).c_str(),
                           net.NodeName(v.lane_index.to).c_str(), v.lane_index.id,
                           v.crashed ? 1 : 0);
    };
    const int len = row(buf, sizeof buf);
    if (len < 0) continue;
    if (static_cast<std::size_t>(len) < sizeof buf) {
      out.append(buf, static_cast<std::size_t>(len));
    } else {
      std::string big(static_cast<std::size_t>(len) + 1, '\0');
      row(big.data(), big.size());
      out.append(big.data(), static_cast<std::size_t>(len));
    }
  }
  return out;
}

namespace {

std::vector<std::vector<std::string>> CsvRows(std::string_view text) {
  std::vector<std::vector<std::string>> rows;
  size_t p = 0;
  while (p < text.size()) {
    size_t e = text.find('\n', p);
    if (e == std::string_view::npos) e = text.size();
    std::string_view line = text.substr(p, e - p);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (!line.empty()) {
      std::vector<std::string> cells;
      size_t q = 0;
      while (true) {
        const size_t c = line.find(',', q);
        cells.emplace_back(line.substr(q, c == std::string_view::npos ? line.npos : c - q));
        if (c == std::string_view::npos) break;
        q = c + 1;
      }
      rows.push_back(std::move(cells));
    }
    p = e + 1;
  }
  return rows;
}

}  // namespace

std::string CompareTraces(std::string_view expected_csv, std::string_view actual_csv,
                          double tolerance) {
  const auto want = CsvRows(expected_csv);
  const auto got = CsvRows(actual_csv);
  static const char* kColumns[] = {"step", "index", "role", "x", "y", "heading", "speed",
                                   "lane_from", "lane_to", "lane_id", "crashed"};
  for (size_t r = 0; r < want.size() && r < got.size(); ++r) {
    if (r == 0) continue;  // header
    if (want[r].size() != 11 || got[r].size() != 11) {
      return "row " + std::to_string(r) + ": expected 11 columns";
    }
    const std::string where = "row " + std::to_string(r) + " (step " + want[r][0] + ", index " +
                              want[r][1] + "): ";
    for (int c = 0; c < 11; ++c) {
      const bool numeric = c >= 3 && c <= 6;
      if (numeric) {
        char* end_a = nullptr;
        char* end_b = nullptr;
        const double a = std::strtod(want[r][c].c_str(), &end_a);
        const double b = std::strtod(got[r][c].c_str(), &end_b);
        if (std::fabs(a - b) <= tolerance) continue;
      } else if (want[r][c] == got[r][c]) {
        continue;
      }
      return where + kColumns[c] + " " + got[r][c] + " vs expected " + want[r][c];
    }
  }
  if (want.size() != got.size()) {
    return "row count " + std::to_string(got.size()) + " vs expected " +
           std::to_string(want.size());
  }
  return "";
}

EpisodeReplay ReplayEpisode(World world, std::uint64_t seed, std::span<const Action> actions) {
  EpisodeReplay out;
  world.Reset(seed);
  for (const Action a : actions) {
    const StepResult r = world.Step(a);
    out.steps.push_back(r);
    if (r.crashed && !out.crashed) {
      out.crashed = true;
      out.crash_step = static_cast<int>(out.steps.size());
    }
    if (r.terminated || r.truncated) break;
  }
  out.final_digest = world.Digest();
  return out;
}

}  // namespace rbs::sim
