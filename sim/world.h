#pragma once
// sim::World: one driving environment (a task, its road, its vehicles, its random state).
//
//   rbs::sim::World world = rbs::sim::World::Create("merge", {}).value();
//   world.Reset(42);
//   std::vector<double> obs(rbs::sim::kObservationSize);
//   while (true) {
//     world.Observation(obs);
//     const rbs::sim::StepResult r = world.Step(rbs::sim::Action::kIdle);
//     if (r.terminated || r.truncated) break;
//   }
//
// World is a copyable value: a copy is a snapshot, assignment restores it (the road network is
// immutable and shared between copies). Everything random comes from the world's own
// std::mt19937_64 seeded by Reset(seed): the same seed and actions give bit-identical
// observations, rewards and Digest(). Not thread-safe; use one World per thread (VectorWorld).
//
// Tasks (highway-env v1.5 semantics with the paper authors' variants, safe-rl.md 1.2):
//   highway       3 lanes, 20 IDM vehicles, density 2, 5 Hz, 50 s (highway-fast-v0 + overrides);
//                 reward lmap(-1 crash + 0.1 right lane + 0.4 forward speed in [20, 30]) x on_road
//   merge         merge-v0: a ramp vehicle merges in front of the ego; ends at ego x > 370
//   ego_merge     the ego starts on the ramp ("j","k",0) at s = 110, 30 m/s, must merge
//   intersection  intersection-v0 left turn with spawning; -5 crash, +1 speed in [7, 9] m/s,
//                 1 on arrival; 13 s; no lane changes (ValidActions)
//   two_way       two-way-v0: 0.8 speed index + 0.2 opposing lane; ends on a crash only
//   u_turn        u-turn-v0: -1 crash, 0.1 left lane, 0.4 speed in [8, 24]; 10 s
//   multi_task    one of the six drawn uniformly at every Reset (each with DefaultConfig)
// A collision of the ego terminates the episode and is its cost (StepResult::crashed).
// With Config::randomize (default), per episode: every IDM vehicle's delta ~ U[3.5, 4.5];
// highway density x U[0.75, 1.25]; merge traffic lanes {0,1}, s +- U(5), v +- U(1) (as
// highway-env v1.9+); ego_merge traffic and ego s +- U(5), v +- U(1).
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "sim/action.h"
#include "sim/config.h"
#include "sim/road.h"

namespace rbs::sim {

inline constexpr int kObservationSize = 88;
inline constexpr int kObservedVehicles = 10;
inline constexpr double kPerceptionDistance = 200.0;  // m (5 x MAX_SPEED)

struct StepResult {
  double reward = 0.0;
  bool crashed = false;     // the ego collided (the cost)
  bool terminated = false;  // crash, arrival, or the merge end (x > 370 m)
  bool truncated = false;   // the time limit (duration)
};

class World {
 public:
  // `task`: one of TaskName()s or "multi_task". `config`: the single task's config (nullopt:
  // DefaultConfig(task)); ignored for multi_task. Returns nullopt and sets `error` (every
  // problem, "; "-separated) for an unknown task or an invalid config.
  static std::optional<World> Create(std::string_view task, const std::optional<Config>& config,
                                     std::string* error = nullptr);
  // A single-task world (precondition: config.Validate() is empty).
  World(TaskId task, const Config& config);

  // Starts an episode. Same seed, same episode.
  void Reset(std::uint64_t seed);
  // One policy step: the action is applied on the first of simulation_frequency /
  // policy_frequency frames. Precondition: Reset was called. Invalid actions (see
  // ValidActions) act as highway-env does: a lane change with no lane is a no-op.
  StepResult Step(Action action);
  // The same, calling `on_frame(frame)` after every simulation frame (frame = 1..frames).
  template <typename OnFrame>
  StepResult StepWithFrames(Action action, OnFrame&& on_frame);

  // Writes the kObservationSize features of FeatureSchema() (sim/observation.h) into `out`
  // (preconditions: Reset was called; out.size() >= kObservationSize; both abort otherwise).
  void Observation(std::span<double> out) const;
  // Bit a set when action a exists in this task (intersection: IDLE, FASTER, SLOWER).
  std::uint32_t ValidActions() const;
  // 64-bit hash of the full dynamic state (vehicles, obstacles, counters, random state).
  std::uint64_t Digest() const;

  TaskId task() const { return task_; }
  bool multi_task() const { return multi_; }
  int episode_step() const { return steps_; }  // policy steps since Reset
  const Config& config() const { return configs_[static_cast<int>(task_)]; }
  const Road& road() const { return road_; }
  Road& mutable_road() { return road_; }
  int ego_index() const { return ego_; }
  const Vehicle& ego() const { return road_.vehicle(ego_); }
  bool ego_arrived() const;  // intersection: on an exit lane with s >= 25 m

  // Scene support (sim/scene.h): replaces the episode's vehicles by `road`'s (which must use a
  // network of this world); no random traffic is spawned afterwards (also not at the
  // intersection). The world's task decides rewards. The next Reset returns to random scenes.
  void LoadScene(Road road);

 private:
  World() = default;
  void Build(TaskId task, Rng* rng);
  void MakeHighway(const Config& c);
  void MakeMerge(const Config& c, bool ego_on_ramp);
  void MakeIntersection(const Config& c);
  void MakeTwoWay(const Config& c);
  void MakeUTurn(const Config& c);
  void SpawnIntersectionVehicle(double s, double position_dev, double speed_dev,
                                double probability, bool go_straight);
  void ClearIntersectionVehicles();
  void FindEgo();
  double Reward(Action action) const;
  bool Terminal() const;
  TargetSpeeds EgoSpeeds(const Config& c) const;

  TaskId task_ = TaskId::kHighway;
  bool multi_ = false;
  std::array<Config, kTaskCount> configs_{};
  std::array<std::shared_ptr<const RoadNetwork>, kTaskCount> networks_{};
  Road road_;
  int ego_ = 0;
  int steps_ = 0;
  bool pending_spawn_ = false;  // intersection: clear + spawn before the next step
  bool scene_ = false;          // a loaded scene: no spawning
  void BeginStep();
  StepResult EndStep(Action action);
};

template <typename OnFrame>
StepResult World::StepWithFrames(Action action, OnFrame&& on_frame) {
  BeginStep();
  const Config& c = config();
  const int frames = c.simulation_frequency / c.policy_frequency;
  const double dt = 1.0 / c.simulation_frequency;
  for (int f = 0; f < frames; ++f) {
    if (f == 0) road_.ActEgo(ego_, action);
    road_.Act();
    road_.Step(dt);
    on_frame(f + 1);
  }
  return EndStep(action);
}

// Builds the road network of a scenario: "straight" (lanes along +x, 10 km, lane i at y = 4i,
// speed limit 30), "highway" (the same, speed limit 30), "merge", "ego_merge", "intersection",
// "two_way", "u_turn". `lanes` is used by straight/highway. nullptr for an unknown name.
std::shared_ptr<const RoadNetwork> MakeNetwork(std::string_view scenario, int lanes = 3);
// IDM parameters per scenario (the intersection's 7 m, 6, -3).
IdmParams ScenarioIdm(std::string_view scenario);

}  // namespace rbs::sim
