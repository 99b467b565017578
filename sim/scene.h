#pragma once
// Scene files and traces (spec: scene-format.md). A scene pins a situation exactly: the road
// network (`scenario`), highway-env config keys, the vehicles in order, and the ego's actions.
//
//   rbs::sim::Scene scene;
//   std::string error;
//   if (!rbs::sim::ParseScene(text, &scene, &error)) { /* error names the JSON path */ }
//   std::string csv = rbs::sim::TraceHeader();
//   rbs::sim::ReplayScene(&scene, /*frames=*/false, [&](int step, const World& w) {
//     csv += rbs::sim::TraceRows(scene, step, w);
//   });
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "sim/action.h"
#include "sim/world.h"

namespace rbs::sim {

struct SceneVehicle {
  VehicleKind kind = VehicleKind::kIdm;
  bool is_object = false;  // obstacles live in Road::objects()
  int index = 0;           // index in Road::vehicles() or Road::objects()
};

struct Scene {
  std::string scenario;
  Config config;
  World world = World(TaskId::kHighway, HighwayV0Config());  // holds the scene's road
  std::vector<SceneVehicle> vehicles;                          // in scene order
  std::vector<Action> actions;
};

// A vehicle's `route` (node names, scene-format.md) must start with the road of its lane and
// means what highway-env's `plan_route_to` builds: its first hop is the vehicle's own lane index
// (with its lane id), the later hops have lane id -1 (None). While that first hop is ahead,
// MOBIL keeps the vehicle in that lane (behavior.py's "planned route for a specific lane").
//
// Parses and validates a scene. On failure returns false, leaves `scene` unchanged and sets
// `error` to one line: "$.vehicles[1].speed: must be a number, got a string" (the JSON path of
// the offending value, what is wrong, what is allowed), or "line L, column C: ..." for bad JSON.
bool ParseScene(std::string_view json_text, Scene* scene, std::string* error);

// Runs the scene's actions from its initial state (never stops at a crash). Calls
// `on_state(step, world)` for the initial state (step 0) and after every policy step, or, with
// `frames`, after every simulation frame (step counts frames then).
void ReplayScene(Scene* scene, bool frames,
                 const std::function<void(int step, const World& world)>& on_state);

// "step,index,role,x,y,heading,speed,lane_from,lane_to,lane_id,crashed\n".
std::string TraceHeader();
// One row per scene vehicle, in scene order, 6 decimals.
std::string TraceRows(const Scene& scene, int step, const World& world);

// Compares a trace with a reference trace (e.g. written by the Python highway-env v1.5 on the
// same scene): same rows in the same order, x, y, speed within `tolerance` (default 0.01),
// heading within `tolerance` too, role, lane labels and crash flags exactly. Returns "" when
// they agree, else the first difference ("row 17 (step 3, index 1): speed 24.31 vs 24.29").
std::string CompareTraces(std::string_view expected_csv, std::string_view actual_csv,
                          double tolerance = 0.01);

// Re-simulates an episode of `world`'s task from (seed, actions): Reset(seed), then the actions
// until the episode ends or they run out. The incident replay uses it to confirm a crash.
struct EpisodeReplay {
  std::vector<StepResult> steps;
  bool crashed = false;
  int crash_step = -1;  // 1-based policy step of the crash, -1 if none
  std::uint64_t final_digest = 0;
};
EpisodeReplay ReplayEpisode(World world, std::uint64_t seed, std::span<const Action> actions);

}  // namespace rbs::sim
