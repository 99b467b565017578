// Simulator speed: policy steps per second per task with a random valid policy, rendering off,
// auto-reset included, observation written every step; one thread, then `threads` threads.
//   build-*/bench/sim_bench [steps_per_case] [threads]
// The Python highway-env and envpool columns are the figures measured on this machine type
// (../shared/reference/highway-env.md 4.2, envpool-highway.md); ratios are against them.
#include <cstdio>
#include <cstdlib>

#include "sim/benchmark.h"

int main(int argc, char** argv) {
  using namespace rbs::sim;
  const long steps = argc > 1 ? std::atol(argv[1]) : 20000;
  const int threads = argc > 2 ? std::atoi(argv[2]) : 2;
  std::printf("%-26s %10s %10s %10s %8s %7s %9s %9s %8s %10s %7s\n", "task", "steps/s",
              "cpu st/s", "frames/s",
              "ep.len", "crash%", "xPython", "xEnvpool", "target", "steps/s@K", "scale");
  for (const BenchCase& c : StandardBenchCases()) {
    const BenchResult one = RunBenchmark(c, steps, 1);
    const BenchResult many = RunBenchmark(c, steps, threads);
    std::printf("%-26s %10.0f %10.0f %10.0f %8.1f %7.1f %9.0f %9.2f %8.0f %10.0f %7.2f\n",
                c.name.c_str(), one.steps_per_second, one.steps_per_cpu_second, one.frames_per_second,
                one.mean_episode_length, 100 * one.crash_fraction,
                c.python > 0 ? one.steps_per_second / c.python : 0.0,
                c.envpool > 0 ? one.steps_per_second / c.envpool : 0.0, c.target,
                many.steps_per_second, many.steps_per_second / one.steps_per_second);
  }
  std::printf("(K = %d threads)\n", threads);
  return 0;
}
