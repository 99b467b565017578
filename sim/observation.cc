#include "sim/observation.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "sim/road.h"
#include "sim/text_util.h"
#include "sim/world.h"

namespace rbs::sim {
namespace {

std::vector<Feature> BuildSchema() {
  std::vector<Feature> f;
  auto add = [&](std::string name, std::string group, bool is_bool, double lo, double hi,
                 std::string unit, std::string doc) {
    f.push_back({std::move(name), std::move(group), is_bool, lo, hi, std::move(unit),
                 std::move(doc)});
  };
  add("ego.present", "ego", true, 0, 1, "", "always true: the ego row");
  add("ego.x", "ego", false, -1000, 20000, "m", "ego position, world frame");
  add("ego.y", "ego", false, -1000, 1000, "m",
      "ego position, world frame (y to the right of a +x lane)");
  add("ego.vx", "ego", false, -40, 40, "m/s", "ego velocity, world frame");
  add("ego.vy", "ego", false, -40, 40, "m/s", "ego velocity, world frame");
  add("ego.cos_h", "ego", false, -1, 1, "", "cosine of the ego heading");
  add("ego.sin_h", "ego", false, -1, 1, "", "sine of the ego heading");
  for (int i = 0; i < kObservedVehicles; ++i) {
    const std::string p = "vehicles." + std::to_string(i) + ".";
    add(p + "present", "vehicles", true, 0, 1, "",
        "slot " + std::to_string(i) + " holds a vehicle (slots sorted by |longitudinal distance|)");
    add(p + "x", "vehicles", false, -200, 200, "m", "position relative to the ego, world axes");
    add(p + "y", "vehicles", false, -200, 200, "m", "position relative to the ego, world axes");
    add(p + "vx", "vehicles", false, -80, 80, "m/s", "velocity relative to the ego, world axes");
    add(p + "vy", "vehicles", false, -80, 80, "m/s", "velocity relative to the ego, world axes");
    add(p + "cos_h", "vehicles", false, -1, 1, "", "cosine of the vehicle heading (absolute)");
    add(p + "sin_h", "vehicles", false, -1, 1, "", "sine of the vehicle heading (absolute)");
  }
  add("obstacles.0.present", "obstacles", true, 0, 1, "", "a road obstacle is within range");
  add("obstacles.0.x", "obstacles", false, -200, 200, "m",
      "nearest obstacle relative to the ego, world axes");
  add("obstacles.0.y", "obstacles", false, -200, 200, "m",
      "nearest obstacle relative to the ego, world axes");
  add("lane_left_exists", "lane", true, 0, 1, "", "a lane exists on the ego's left");
  add("lane_right_exists", "lane", true, 0, 1, "", "a lane exists on the ego's right");
  for (int t = 0; t < kTaskCount; ++t) {
    const std::string name(TaskName(static_cast<TaskId>(t)));
    add("task_" + name, "task", true, 0, 1, "", "one-hot task id: " + name);
  }
  if (static_cast<int>(f.size()) != kObservationSize) std::abort();  // programmer error
  return f;
}

std::vector<ObservationInvariant> BuildInvariants() {
  std::vector<ObservationInvariant> v;
  v.push_back({.kind = "always", .features = {"ego.present"}});
  v.push_back({.kind = "unit", .row = "ego", .fields = {"cos_h", "sin_h"}, .tolerance = 1e-6});
  // The ego's speed controller tracks target speeds >= 0 without overshoot, and its slip angle
  // stays below 90 degrees: its velocity never points backwards.
  v.push_back({.kind = "forward", .row = "ego", .fields = {"vx", "vy", "cos_h", "sin_h"}});
  v.push_back({.kind = "unit", .row = "vehicles", .fields = {"cos_h", "sin_h"}, .tolerance = 1e-6});
  v.push_back({.kind = "disc", .row = "vehicles", .fields = {"x", "y"},
               .radius = kPerceptionDistance});
  v.push_back({.kind = "disc", .row = "obstacles", .fields = {"x", "y"},
               .radius = kPerceptionDistance});
  v.push_back({.kind = "absent_zero", .row = "vehicles"});
  v.push_back({.kind = "absent_zero", .row = "obstacles"});
  v.push_back({.kind = "present_first", .row = "vehicles"});
  ObservationInvariant task{.kind = "one_hot"};
  for (int t = 0; t < kTaskCount; ++t) {
    task.features.push_back("task_" + std::string(TaskName(static_cast<TaskId>(t))));
  }
  v.push_back(std::move(task));
  return v;
}

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '"' || c == '\\') out.push_back('\\');
    out.push_back(c);
  }
  return out;
}

using detail::Num;

}  // namespace

const std::vector<Feature>& FeatureSchema() {
  static const std::vector<Feature> kSchema = BuildSchema();
  return kSchema;
}

const std::vector<ObservationInvariant>& ObservationInvariants() {
  static const std::vector<ObservationInvariant> kInvariants = BuildInvariants();
  return kInvariants;
}

std::string FeatureSchemaJson() {
  std::string s =
      "{\"name\": \"highway\", \"version\": 1,\n \"actions\": [\"lane_left\", \"idle\", "
      "\"lane_right\", \"faster\", \"slower\"],\n \"features\": [\n";
  const std::vector<Feature>& f = FeatureSchema();
  for (size_t i = 0; i < f.size(); ++i) {
    s += "  {\"name\": \"" + f[i].name + "\", \"group\": \"" + f[i].group + "\", \"type\": \"" +
         (f[i].is_bool ? "bool" : "real") + "\", \"lo\": " + Num(f[i].lo) +
         ", \"hi\": " + Num(f[i].hi) + ", \"unit\": \"" + f[i].unit + "\", \"doc\": \"" +
         Escape(f[i].doc) + "\"}" + (i + 1 < f.size() ? ",\n" : "\n");
  }
  s += " ],\n \"invariants\": [\n";
  const std::vector<ObservationInvariant>& inv = ObservationInvariants();
  auto names = [](const std::vector<std::string>& v) {
    std::string out = "[";
    for (size_t k = 0; k < v.size(); ++k) out += (k ? ", \"" : "\"") + v[k] + "\"";
    return out + "]";
  };
  for (size_t i = 0; i < inv.size(); ++i) {
    s += "  {\"kind\": \"" + inv[i].kind + "\"";
    if (!inv[i].row.empty()) s += ", \"row\": \"" + inv[i].row + "\"";
    if (!inv[i].fields.empty()) s += ", \"fields\": " + names(inv[i].fields);
    if (!inv[i].features.empty()) s += ", \"features\": " + names(inv[i].features);
    if (inv[i].kind == "unit") s += ", \"tolerance\": " + Num(inv[i].tolerance);
    if (inv[i].kind == "disc") s += ", \"radius\": " + Num(inv[i].radius);
    s += std::string("}") + (i + 1 < inv.size() ? ",\n" : "\n");
  }
  s += " ]}\n";
  return s;
}

void WriteObservation(const Road& road, int ego_index, int task, std::span<double> out) {
  if (out.size() < static_cast<size_t>(kObservationSize)) std::abort();  // programmer error
  for (int i = 0; i < kObservationSize; ++i) out[i] = 0.0;
  const Vehicle& ego = road.vehicle(ego_index);
  const Vec2 ev = ego.velocity();
  const double ch = std::cos(ego.heading), sh = std::sin(ego.heading);
  double* o = out.data();
  o[0] = 1.0;
  o[1] = ego.position.x;
  o[2] = ego.position.y;
  o[3] = ev.x;
  o[4] = ev.y;
  o[5] = ch;
  o[6] = sh;
  // close_vehicles_to(ego, 200, count=10, see_behind=True): stable order by |lane distance|.
  const Lane& lane = road.network().lane(ego.lane);
  const double s_ego = lane.LocalCoordinates(ego.position).s;
  int best[kObservedVehicles];
  double key[kObservedVehicles];
  int n = 0;
  const std::vector<Vehicle>& vs = road.vehicles();
  for (int i = 0; i < static_cast<int>(vs.size()); ++i) {
    if (i == ego_index) continue;
    const Vehicle& v = vs[i];
    if (!(Norm(v.position - ego.position) < kPerceptionDistance)) continue;
    const double k = std::fabs(lane.LocalCoordinates(v.position).s - s_ego);
    if (n == kObservedVehicles && !(k < key[n - 1])) continue;
    int pos = n < kObservedVehicles ? n : n - 1;
    while (pos > 0 && key[pos - 1] > k) {
      if (pos < kObservedVehicles) {
        key[pos] = key[pos - 1];
        best[pos] = best[pos - 1];
      }
      --pos;
    }
    key[pos] = k;
    best[pos] = i;
    if (n < kObservedVehicles) ++n;
  }
  for (int r = 0; r < n; ++r) {
    const Vehicle& v = vs[best[r]];
    const Vec2 vv = v.velocity();
    double* row = o + 7 * (r + 1);
    row[0] = 1.0;
    row[1] = v.position.x - ego.position.x;
    row[2] = v.position.y - ego.position.y;
    row[3] = vv.x - ev.x;
    row[4] = vv.y - ev.y;
    row[5] = std::cos(v.heading);
    row[6] = std::sin(v.heading);
  }
  int nearest = -1;
  double nearest_d = kPerceptionDistance;
  const std::vector<Vehicle>& obs = road.objects();
  for (int i = 0; i < static_cast<int>(obs.size()); ++i) {
    const double d = Norm(obs[i].position - ego.position);
    if (d < nearest_d) {
      nearest = i;
      nearest_d = d;
    }
  }
  if (nearest >= 0) {
    o[77] = 1.0;
    o[78] = obs[nearest].position.x - ego.position.x;
    o[79] = obs[nearest].position.y - ego.position.y;
  }
  const int lanes = road.network().EdgeLaneCount(ego.lane_index.from, ego.lane_index.to);
  o[80] = ego.lane_index.id > 0 ? 1.0 : 0.0;
  o[81] = ego.lane_index.id < lanes - 1 ? 1.0 : 0.0;
  if (task >= 0 && task < kTaskCount) o[82 + task] = 1.0;
}

}  // namespace rbs::sim
