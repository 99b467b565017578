#pragma once
// The scenario space of `rbs falsify` (issue 26): per task, a vector of start parameters (the
// ego's start position and speed, every other vehicle's lane, position, speed, IDM target
// speed, IDM exponent delta and MOBIL timer) with documented ranges, and the map from a point of
// the unit cube [0, 1]^d to a scene file (scene-format.md) that pins that start exactly.
//
//   const ScenarioSpace space(sim::TaskId::kMerge);
//   std::vector<double> u(space.size(), 0.5);               // the centre of the space
//   std::string scene_json = space.SceneText(u, {});        // parse with sim::ParseScene
//
// Where the ranges come from (highway-env v1.5 with the paper authors' variants, world.cc):
//   * a value the task draws has the support of that draw: uniform draws their interval
//     (delta ~ U[3.5, 4.5], highway traffic speed ~ U[0.7, 0.8] x 30 m/s, merge s +- 5 m and
//     v +- 1 m/s), normal draws their mean +- 3 standard deviations (two_way, u_turn,
//     intersection), clipped to the lane and to speeds in [0, 40] m/s;
//   * a value the task fixes (the merge ego's s = 30 m and 30 m/s, the u_turn ego's 16 m/s)
//     gets the jitter the merge tasks give their traffic: +- 5 m and +- 1 m/s;
//   * a vehicle's lane is a dimension where the task draws it (highway ego and traffic, merge
//     traffic, intersection entries and exits), else the task's lane;
//   * the IDM target speed is the start speed + an offset in [-1, 1] m/s (the task sets the one
//     to the other: a fixed relation, with the fixed values' jitter), the merging vehicles'
//     fixed 30 m/s target 30 +- 1 m/s;
//   * the MOBIL timer is in [0, 1) s (IDMVehicle.__init__: (x + y) * pi mod LANE_CHANGE_DELAY);
//     MOBIL's politeness and thresholds are highway-env class constants, never drawn, so they
//     are not dimensions.
// Each range holds per dimension; a combination (e.g. every highway gap at its minimum) may be
// one the task's shared draws (the highway density) make unlikely, never one outside them.
//
// Scene differences from the task's own episodes, by the scene format: the intersection spawns
// no traffic during a scene, and its start skips the 3 s warm-up (the traffic starts anywhere on
// its entry lane instead). Like the task, the intersection leaves out a vehicle starting within
// 20 m of the ego or within 15 m of an earlier one.
//
// Choices (a lane, an entry) read u in [k / n, (k + 1) / n) as choice k. Deterministic: the same
// point gives the same text, byte for byte.
#include <span>
#include <string>
#include <vector>

#include "sim/config.h"

namespace rbs::loop {

struct ScenarioDim {
  std::string name;     // "ego.s", "vehicles.3.speed", "vehicles.0.target_offset"
  double lo = 0, hi = 0;  // the range in physical units (a choice: 0 .. choices - 1)
  int choices = 0;      // > 0: an integer choice among this many values
  std::string unit;     // "m", "m/s", "s", "" (a choice or delta)
  std::string source;   // where the range comes from, one line
};

class ScenarioSpace {
 public:
  // The space of one task (not multi_task: falsify searches each task of it apart).
  explicit ScenarioSpace(sim::TaskId task);

  sim::TaskId task() const { return task_; }
  int size() const { return static_cast<int>(dims_.size()); }
  const std::vector<ScenarioDim>& dims() const { return dims_; }

  // The parameter values of point `u` (size() coordinates, each clamped to [0, 1]): a real
  // dimension lo + u (hi - lo), a choice floor(u n) (u = 1 is the last choice). Precondition:
  // u.size() == size().
  std::vector<double> Values(std::span<const double> u) const;

  // The scene of point `u` (scene-format.md), the ego's `actions` (schema indices) appended:
  // scenario, the task's full config (randomize off), the vehicles in order. One line of JSON.
  std::string SceneText(std::span<const double> u, const std::vector<int>& actions) const;

  // A table of the dimensions (name, range, unit, source), one per line, for --help and docs.
  std::string Describe() const;

 private:
  sim::TaskId task_;
  std::vector<ScenarioDim> dims_;
};

}  // namespace rbs::loop
