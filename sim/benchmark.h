#pragma once
// Speed measurement shared by bench/sim_bench.cc and `rbs sim bench`: a random valid policy,
// auto-reset, observation written every step, rendering off.
#include <cstdint>
#include <string>
#include <vector>

#include "sim/world.h"

namespace rbs::sim {

struct BenchCase {
  std::string name;  // "highway-fast-v0", "merge (paper task)", ...
  TaskId task = TaskId::kHighway;
  Config config;
  double python = 0;   // highway-env policy steps/s on this machine type (reference 4.2), 0: n/a
  double envpool = 0;  // envpool's C++ port, -O3 (envpool-highway.md), 0: n/a
  double target = 0;   // issue 3's target, 0: none
};

// The stock highway-env configurations of the table, then the paper's task variants.
std::vector<BenchCase> StandardBenchCases();

struct BenchResult {
  double steps_per_second = 0;   // policy steps / wall second, over all threads
  double steps_per_cpu_second = 0;  // policy steps / CPU second of the process (std::clock);
                                    // robust when other jobs share the machine
  double frames_per_second = 0;  // simulation frames / wall second
  double mean_episode_length = 0;
  double crash_fraction = 0;
  long steps = 0;
  long episodes = 0;
};

// Runs `steps` policy steps split over `threads` threads (each with its own World copy and
// seeds), resets included in the time.
BenchResult RunBenchmark(const BenchCase& c, long steps, int threads, std::uint64_t seed = 0);

// The table `rbs sim bench` and bench/sim_bench print: the header line, and one line per case
// from its 1-thread and K-thread results (both end with a newline).
std::string BenchTableHeader();
std::string BenchTableRow(const BenchCase& c, const BenchResult& one, const BenchResult& many);

}  // namespace rbs::sim
