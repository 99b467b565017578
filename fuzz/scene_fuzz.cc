// libFuzzer target for scene files (sim/scene.h, scene-format.md): any bytes as a scene, then
// a short replay of an accepted scene.
//
// Properties checked on every input:
//  * ParseScene returns; a refusal is one line, "$..." (the JSON path) or "line L, column C";
//  * an accepted scene replays its first policy steps (no crash, no undefined behaviour in the
//    dynamics) and yields one trace row per scene vehicle per state.
#include <cstdint>
#include <string>

#include "fuzz/fuzz_util.h"
#include "sim/scene.h"

namespace {

using rbs::fuzz::Violated;

constexpr std::size_t kMaxReplaySteps = 3;
// A replay step costs frames-per-step times (vehicles + objects) squared, about; inputs over
// this budget are only parsed, to keep the search fast.
constexpr long kMaxReplayWork = 200000;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 16 * 1024) return 0;
  const std::string text(reinterpret_cast<const char*>(data), size);
  rbs::sim::Scene scene;
  std::string error;
  if (!rbs::sim::ParseScene(text, &scene, &error)) {
    if (!rbs::fuzz::OneLine(error) || (error.rfind("$", 0) != 0 && error.rfind("line ", 0) != 0)) {
      Violated("scene_fuzz", "refusal is not one line naming the JSON path or position", error);
    }
    return 0;
  }
  const long frames = scene.config.simulation_frequency / scene.config.policy_frequency;
  const long n = static_cast<long>(scene.vehicles.size());
  if (frames * (n + 1) * (n + 1) > kMaxReplayWork) return 0;
  if (scene.actions.size() > kMaxReplaySteps) scene.actions.resize(kMaxReplaySteps);
  const std::string header = rbs::sim::TraceHeader();
  std::size_t states = 0, rows = 0;
  rbs::sim::ReplayScene(&scene, false, [&](int step, const rbs::sim::World& world) {
    const std::string t = rbs::sim::TraceRows(scene, step, world);
    for (char c : t) rows += c == '\n';
    ++states;
  });
  if (states != scene.actions.size() + 1 || rows != states * scene.vehicles.size()) {
    Violated("scene_fuzz", "trace rows do not match the scene", text);
  }
  return 0;
}
