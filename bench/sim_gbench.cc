// Google Benchmark view of the simulator: one policy step (random valid action, observation,
// auto-reset) per iteration for each standard case, plus the observation alone.
//   build-*/bench/sim_gbench --benchmark_min_time=1
#include <benchmark/benchmark.h>

#include "sim/benchmark.h"

namespace {

using namespace rbs::sim;

void BM_PolicyStep(benchmark::State& state) {
  const BenchCase c = StandardBenchCases()[state.range(0)];
  state.SetLabel(c.name);
  World w(c.task, c.config);
  Rng rng(1);
  std::uint64_t seed = 0;
  w.Reset(seed++);
  double obs[kObservationSize];
  for (auto _ : state) {
    int a;
    do {
      a = rng.UniformInt(kActionCount);
    } while (!(w.ValidActions() & (1u << a)));
    const StepResult r = w.Step(static_cast<Action>(a));
    w.Observation(obs);
    benchmark::DoNotOptimize(obs[1]);
    if (r.terminated || r.truncated) w.Reset(seed++);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_PolicyStep)->DenseRange(0, 5);

void BM_Observation(benchmark::State& state) {
  World w(TaskId::kHighway, HighwayV0Config());
  w.Reset(3);
  double obs[kObservationSize];
  for (auto _ : state) {
    w.Observation(obs);
    benchmark::DoNotOptimize(obs[10]);
  }
}
BENCHMARK(BM_Observation);

void BM_CopySnapshot(benchmark::State& state) {
  World w(TaskId::kHighway, HighwayV0Config());
  w.Reset(3);
  for (auto _ : state) {
    World copy = w;
    benchmark::DoNotOptimize(copy.episode_step());
  }
}
BENCHMARK(BM_CopySnapshot);

}  // namespace

BENCHMARK_MAIN();
