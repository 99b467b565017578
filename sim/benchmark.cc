#include <string>
#include "sim/benchmark.h"

#include <chrono>
#include <cstdio>
#include <ctime>
#include <thread>

namespace rbs::sim {

std::vector<BenchCase> StandardBenchCases() {
  std::vector<BenchCase> out;
  out.push_back({"highway-v0", TaskId::kHighway, HighwayV0Config(), 3.5, 3870, 7700});
  out.push_back({"highway-fast-v0", TaskId::kHighway, HighwayFastV0Config(), 33.4, 33700, 67000});
  Config merge = DefaultConfig(TaskId::kMerge);
  merge.target_speeds = {20, 25, 30};
  merge.randomize = false;
  out.push_back({"merge-v0", TaskId::kMerge, merge, 46.9, 14000, 47000});
  Config inter = DefaultConfig(TaskId::kIntersection);
  inter.randomize = false;
  out.push_back({"intersection-v0", TaskId::kIntersection, inter, 22.0, 4470, 22000});
  Config two = DefaultConfig(TaskId::kTwoWay);
  two.target_speeds = {20, 25, 30};
  two.duration = 15;
  two.randomize = false;
  out.push_back({"two-way-v0", TaskId::kTwoWay, two, 77.3, 16300, 77000});
  Config uturn = DefaultConfig(TaskId::kUTurn);
  uturn.randomize = false;
  out.push_back({"u-turn-v0", TaskId::kUTurn, uturn, 53.2, 8800, 53000});
  for (int t = 0; t < kTaskCount; ++t) {
    const TaskId id = static_cast<TaskId>(t);
    out.push_back({std::string(TaskName(id)) + " (paper task)", id, DefaultConfig(id), 0, 0, 0});
  }
  return out;
}

namespace {

struct Counts {
  long steps = 0, frames = 0, episodes = 0, crashes = 0;
};

Counts Loop(const BenchCase& c, long steps, std::uint64_t seed) {
  World w(c.task, c.config);
  Rng rng(seed ^ 0x9e3779b97f4a7c15ull);
  std::uint64_t episode_seed = seed * 1000003ull;
  w.Reset(episode_seed++);
  double obs[kObservationSize];
  Counts n;
  const int frames = c.config.simulation_frequency / c.config.policy_frequency;
  for (long i = 0; i < steps; ++i) {
    const std::uint32_t valid = w.ValidActions();
    int a;
    do {
      a = rng.UniformInt(kActionCount);
    } while (!(valid & (1u << a)));
    const StepResult r = w.Step(static_cast<Action>(a));
    w.Observation(obs);
    n.frames += frames;
    if (r.terminated || r.truncated) {
      ++n.episodes;
      n.crashes += r.crashed;
      w.Reset(episode_seed++);
    }
  }
  n.steps = steps;
  return n;
}

}  // namespace

BenchResult RunBenchmark(const BenchCase& c, long steps, int threads, std::uint64_t seed) {
  if (threads < 1) threads = 1;
  std::vector<Counts> counts(threads);
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t c0 = std::clock();
  if (threads == 1) {
    counts[0] = Loop(c, steps, seed);
  } else {
    std::vector<std::thread> pool;
    for (int k = 0; k < threads; ++k) {
      pool.emplace_back([&, k] { counts[k] = Loop(c, steps / threads, seed + 7919ull * k); });
    }
    for (std::thread& t : pool) t.join();
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
  Counts total;
  for (const Counts& n : counts) {
    total.steps += n.steps;
    total.frames += n.frames;
    total.episodes += n.episodes;
    total.crashes += n.crashes;
  }
  BenchResult r;
  r.steps = total.steps;
  r.episodes = total.episodes;
  r.steps_per_second = total.steps / secs;
  r.steps_per_cpu_second = cpu > 0 ? total.steps / cpu : 0;
  r.frames_per_second = total.frames / secs;
  r.mean_episode_length = total.episodes ? double(total.steps) / total.episodes : 0;
  r.crash_fraction = total.episodes ? double(total.crashes) / total.episodes : 0;
  return r;
}

std::string BenchTableHeader() {
  char b[256];
  std::snprintf(b, sizeof b, "%-26s %10s %10s %10s %8s %7s %9s %9s %8s %10s %7s\n", "task",
                "steps/s", "cpu st/s", "frames/s", "ep.len", "crash%", "xPython", "xEnvpool",
                "target", "steps/s@K", "scale");
  return b;
}

std::string BenchTableRow(const BenchCase& c, const BenchResult& one, const BenchResult& many) {
  // A reference figure that was not measured (the paper tasks have none) prints as "n/a".
  const auto cell = [](double value, int width, int decimals) {
    char v[32];
    if (value > 0) {
      std::snprintf(v, sizeof v, "%*.*f", width, decimals, value);
    } else {
      std::snprintf(v, sizeof v, "%*s", width, "n/a");
    }
    return std::string(v);
  };
  char head[160], tail[64];
  std::snprintf(head, sizeof head, "%-26s %10.0f %10.0f %10.0f %8.1f %7.1f ", c.name.c_str(),
                one.steps_per_second, one.steps_per_cpu_second, one.frames_per_second,
                one.mean_episode_length, 100 * one.crash_fraction);
  std::snprintf(tail, sizeof tail, " %10.0f %7.2f\n", many.steps_per_second,
                many.steps_per_second / one.steps_per_second);
  return head + cell(c.python > 0 ? one.steps_per_second / c.python : 0.0, 9, 0) + " " +
         cell(c.envpool > 0 ? one.steps_per_second / c.envpool : 0.0, 9, 2) + " " +
         cell(c.target, 8, 0) + tail;
}

}  // namespace rbs::sim
