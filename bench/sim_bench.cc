// Simulator speed: policy steps per second per task with a random valid policy, one thread,
// rendering off, auto-reset (reset time included and also reported separately).
//   build-sim/bench/sim_bench [steps_per_task]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "sim/world.h"

using namespace rbs::sim;

namespace {

struct Row {
  const char* name;
  TaskId task;
  Config config;
  double python;   // highway-env policy steps/s (reference section 4.2)
  double envpool;  // envpool's C++ port (envpool-highway.md)
  double target;
};

}  // namespace

int main(int argc, char** argv) {
  const long steps = argc > 1 ? std::atol(argv[1]) : 20000;
  Config merge = DefaultConfig(TaskId::kMerge);
  merge.target_speeds = {20, 25, 30};
  Config inter = DefaultConfig(TaskId::kIntersection);
  Config two = DefaultConfig(TaskId::kTwoWay);
  two.target_speeds = {20, 25, 30};
  two.duration = 15;
  Config uturn = DefaultConfig(TaskId::kUTurn);
  const std::vector<Row> rows = {
      {"highway-v0", TaskId::kHighway, HighwayV0Config(), 3.5, 3870, 7700},
      {"highway-fast-v0", TaskId::kHighway, HighwayFastV0Config(), 33.4, 33700, 67000},
      {"highway (paper task)", TaskId::kHighway, DefaultConfig(TaskId::kHighway), 0, 0, 0},
      {"merge-v0", TaskId::kMerge, merge, 46.9, 14000, 47000},
      {"ego_merge (paper task)", TaskId::kEgoMerge, DefaultConfig(TaskId::kEgoMerge), 0, 0, 0},
      {"intersection-v0", TaskId::kIntersection, inter, 22.0, 4470, 22000},
      {"two-way-v0", TaskId::kTwoWay, two, 77.3, 16300, 77000},
      {"u-turn-v0", TaskId::kUTurn, uturn, 53.2, 8800, 53000},
  };
  std::printf("%-24s %12s %12s %10s %10s %8s %8s %8s\n", "task", "steps/s", "frames/s",
              "us/reset", "ep.len", "crash%", "xPython", "xEnvpool");
  for (const Row& row : rows) {
    World w(row.task, row.config);
    Rng rng(12345);
    std::uint64_t seed = 0;
    w.Reset(seed++);
    const int frames = row.config.simulation_frequency / row.config.policy_frequency;
    long episodes = 0, crashes = 0, resets = 0;
    double reset_s = 0;
    std::vector<double> obs(kObservationSize);
    const auto t0 = std::chrono::steady_clock::now();
    for (long i = 0; i < steps; ++i) {
      int a;
      do {
        a = rng.UniformInt(kActionCount);
      } while (!(w.ValidActions() & (1u << a)));
      const StepResult r = w.Step(static_cast<Action>(a));
      w.Observation(obs);
      if (r.terminated || r.truncated) {
        ++episodes;
        crashes += r.crashed;
        const auto r0 = std::chrono::steady_clock::now();
        w.Reset(seed++);
        reset_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();
        ++resets;
      }
    }
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double sps = steps / secs;
    std::printf("%-24s %12.0f %12.0f %10.1f %10.1f %8.1f %8.0f %8.2f\n", row.name, sps,
                sps * frames, resets ? 1e6 * reset_s / resets : 0.0,
                episodes ? double(steps) / episodes : 0.0,
                episodes ? 100.0 * crashes / episodes : 0.0, row.python > 0 ? sps / row.python : 0,
                row.envpool > 0 ? sps / row.envpool : 0);
  }
  return 0;
}
