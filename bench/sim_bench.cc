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
  std::fputs(BenchTableHeader().c_str(), stdout);
  for (const BenchCase& c : StandardBenchCases()) {
    const BenchResult one = RunBenchmark(c, steps, 1);
    const BenchResult many = RunBenchmark(c, steps, threads);
    std::fputs(BenchTableRow(c, one, many).c_str(), stdout);
  }
  std::printf("(K = %d threads)\n", threads);
  return 0;
}
