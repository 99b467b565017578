// Speed of the compiled shield (rules.md section 7) and of the safe-transition scan, against a
// 64-64 MLP forward pass measured in the same run.
//
//   build-bench/bench/rulebase_bench [--quick]
//
// Figures (printed): per-observation evaluation of all 5 actions for the expert library and
// for 1,000 generated rules (single and batched), the evaluation with every fired rule, the
// scan of logged transitions from SQLite with one rule (rows/s), and one MLP forward pass.
// Observations are random highway scenes inside the schema's ranges (rule_gen.h); a real
// driving stream is temporally correlated and evaluates at least as fast.
#include <chrono>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "rulebase/compiled.h"
#include "rulebase/rule_gen.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"
#include "rulebase/store.h"

using namespace rbs::rulebase;
using Clock = std::chrono::steady_clock;

namespace {

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Wall-clock figures of the last NsPerCall, for the report (the machine may be shared, so the
// main figures are thread CPU time).
double g_last_wall_ns = 0;

// Runs `body(i)` for i = 0, 1, ... until at least `min_s` seconds of thread CPU time passed;
// CPU ns per call (wall ns in g_last_wall_ns).
template <class F>
double NsPerCall(double min_s, F body) {
  long n = 0;
  const auto start = Clock::now();
  const double cpu0 = ThreadCpuSeconds();
  double cpu = cpu0;
  do {
    for (int k = 0; k < 256; ++k) body(n++);
    cpu = ThreadCpuSeconds();
  } while (cpu - cpu0 < min_s);
  g_last_wall_ns = Seconds(start, Clock::now()) * 1e9 / static_cast<double>(n);
  return (cpu - cpu0) * 1e9 / static_cast<double>(n);
}

// A plain C++ MLP 88 -> 64 -> 64 -> 5 with tanh (the policy's shape), float weights.
class Mlp {
 public:
  Mlp(int in, std::mt19937_64& rng) : in_(in) {
    for (auto* layer : {&w1_, &w2_, &w3_}) {
      const int rows = layer == &w1_ ? in : 64;
      const int cols = layer == &w3_ ? 5 : 64;
      layer->resize(static_cast<std::size_t>(rows * cols));
      for (float& w : *layer) w = static_cast<float>(UniformDouble(rng, -0.2, 0.2));
    }
  }
  void Forward(const double* x, float* out) {
    for (int i = 0; i < in_; ++i) x_[i] = static_cast<float>(x[i]);
    Layer(x_, in_, w1_.data(), h1_, 64, true);
    Layer(h1_, 64, w2_.data(), h2_, 64, true);
    Layer(h2_, 64, w3_.data(), out, 5, false);
  }

 private:
  static void Layer(const float* in, int n, const float* w, float* out, int m, bool act) {
    for (int j = 0; j < m; ++j) out[j] = 0;
    for (int i = 0; i < n; ++i) {
      const float xi = in[i];
      const float* row = w + static_cast<std::size_t>(i) * m;
      for (int j = 0; j < m; ++j) out[j] += xi * row[j];
    }
    if (act) {
      for (int j = 0; j < m; ++j) out[j] = std::tanh(out[j]);
    }
  }
  int in_;
  std::vector<float> w1_, w2_, w3_;
  float x_[256] = {}, h1_[64] = {}, h2_[64] = {};
};

std::vector<double> Observations(const Schema& s, int count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<double> all;
  for (int i = 0; i < count; ++i) {
    const std::vector<double> o = RandomObservation(s, rng, 0.0);
    all.insert(all.end(), o.begin(), o.end());
  }
  return all;
}

struct ShieldFigures {
  double single_ns, single_wall_ns, batch_ns, all_fired_ns, fired_per_obs;
};

ShieldFigures MeasureShield(const Schema& s, const std::vector<Rule>& rules,
                            const std::vector<double>& obs, int count, double min_s) {
  ShieldEvaluator eval(CompiledShield::Compile(s, rules));
  const std::size_t dim = static_cast<std::size_t>(s.size());
  std::uint32_t sink = 0;
  ShieldFigures f{};
  f.single_ns = NsPerCall(min_s, [&](long i) {
    sink ^= eval.Forbidden(std::span<const double>(obs.data() + (i % count) * dim, dim));
  });
  f.single_wall_ns = g_last_wall_ns;
  const int batch = 64;
  std::vector<std::uint32_t> out(batch);
  const double per_batch = NsPerCall(min_s, [&](long i) {
    const long first = (i * batch) % (count - batch);
    eval.ForbiddenBatch(std::span<const double>(obs.data() + first * dim, dim * batch), batch,
                        out);
    sink ^= out[0];
  });
  f.batch_ns = per_batch / batch;
  long fired = 0, calls = 0;
  f.all_fired_ns = NsPerCall(min_s, [&](long i) {
    fired += static_cast<long>(
        eval.Evaluate(std::span<const double>(obs.data() + (i % count) * dim, dim), true)
            .fired.size());
    ++calls;
  });
  f.fired_per_obs = static_cast<double>(fired) / static_cast<double>(calls);
  if (sink == 0xdeadbeef) std::puts("");  // keep the work observable
  return f;
}

void PrintShield(const char* what, const ShieldFigures& f, double mlp_ns) {
  std::printf("%-34s single %8.1f ns (wall %8.1f)  batch(64) %8.1f ns/obs  all-fired %8.1f ns"
              "  (%.2f rules fire/obs)  single/MLP = %.2f\n",
              what, f.single_ns, f.single_wall_ns, f.batch_ns, f.all_fired_ns, f.fired_per_obs,
              f.single_ns / mlp_ns);
}

// Writes `rows` transitions into a fresh store and scans them with one rule.
void MeasureScan(const Schema& s, const Rule& rule, int rows, const std::string& dir) {
  const std::string path = dir + "/rulebase_bench_scan.db";
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(path + suffix);
  StoreOptions opt;
  opt.transition_cap = rows;
  auto store = Store::Open(path, s, opt);
  std::mt19937_64 rng(3);
  const int per_call = 16 * kTransitionChunkRows;
  double insert_s = 0;
  for (int done = 0; done < rows; done += per_call) {
    TransitionRows r;
    r.run_id = "bench";
    r.task = "highway";
    for (int i = 0; i < per_call && done + i < rows; ++i) {
      const std::vector<double> o = RandomObservation(s, rng, 0.0);
      r.observations.insert(r.observations.end(), o.begin(), o.end());
      r.actions.push_back(static_cast<int>(rng() % 5));
    }
    const auto t0 = Clock::now();
    store->AppendTransitions(r);
    insert_s += Seconds(t0, Clock::now());
  }
  ShieldEvaluator eval(CompiledShield::Compile(s, {rule}));
  const std::size_t dim = static_cast<std::size_t>(s.size());
  const int action = rule.actions.at(0);
  for (int pass = 0; pass < 2; ++pass) {  // the first pass warms the page cache
    long evaluated = 0, hits = 0;
    const auto t1 = Clock::now();
    const double c1 = ThreadCpuSeconds();
    // Rows of other actions are skipped undecoded (the false-positive check needs only these).
    store->ForEachTransitionChunk(1u << action, [&](const TransitionChunk& c) {
      for (int i = 0; i < c.rows; ++i) {
        ++evaluated;
        hits += eval.Forbidden(std::span<const double>(c.observations.data() + i * dim, dim)) !=
                0;
      }
    });
    const double scan_wall_s = Seconds(t1, Clock::now());
    const double scan_s = ThreadCpuSeconds() - c1;
    const long scanned = rows;
    if (pass == 1) {
      std::printf("safe-transition scan, one rule:    %ld rows in %.3f s CPU (%.3f s wall) = "
                  "%.2f M rows/s "
                  "(%ld with its action decoded and evaluated, %ld forbidden); insert %.2f M rows/s, "
                  "%.1f MB\n",
                  scanned, scan_s, scan_wall_s, static_cast<double>(scanned) / scan_s / 1e6,
                  evaluated, hits,
                  rows / insert_s / 1e6,
                  static_cast<double>(std::filesystem::file_size(path) +
                                      (std::filesystem::exists(path + "-wal")
                                           ? std::filesystem::file_size(path + "-wal") : 0)) /
                      1e6);
    }
  }
  store.reset();
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(path + suffix);
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  const double min_s = quick ? 0.05 : 0.4;
  const std::string root = RBS_SOURCE_DIR;
  std::string error;
  const auto schema = LoadSchemaFile(root + "/examples/schemas/highway.json", &error);
  const auto text = ReadTextFile(root + "/examples/rules/highway.rules", &error);
  if (!schema || !text) {
    std::fprintf(stderr, "error: %s\n", error.c_str());
    return 2;
  }
  const RuleParseResult library = ParseRules(*text, "highway.rules", *schema);
  RuleGenOptions gen;
  gen.rules = 1000;
  gen.seed = 42;
  gen.shared_atoms = 24;
  gen.selective = true;
  const RuleParseResult generated = ParseRules(GenerateRuleText(*schema, gen), "gen", *schema);
  if (!library.ok() || !generated.ok()) {
    std::fprintf(stderr, "%s%s", library.ErrorText().c_str(), generated.ErrorText().c_str());
    return 2;
  }
  const int count = 4096;
  const std::vector<double> obs = Observations(*schema, count, 9);
  const std::size_t dim = static_cast<std::size_t>(schema->size());

  std::mt19937_64 rng(1);
  Mlp mlp(schema->size(), rng);
  float out[5];
  float acc = 0;
  const double mlp_ns = NsPerCall(min_s, [&](long i) {
    mlp.Forward(obs.data() + (i % count) * dim, out);
    acc += out[0];
  });
  std::printf("times are thread CPU time per call (wall time in parentheses; the machine may "
              "be shared)\n");
  std::printf("MLP %d-64-64-5 tanh forward (plain C++, float): %.1f ns (wall %.1f)%s\n",
              schema->size(), mlp_ns, g_last_wall_ns, acc == 12345.f ? " " : "");

  const auto lib = CompiledShield::Compile(*schema, library.rules);
  const auto big = CompiledShield::Compile(*schema, generated.rules);
  std::printf("expert library: %zu rules, %d nodes, max margin %.3g; generated: %zu rules, "
              "%d nodes, %d on the pairwise path\n",
              library.rules.size(), lib->node_count(), lib->max_margin(), generated.rules.size(),
              big->node_count(), big->slow_rule_count());
  PrintShield("expert library (5 actions):", MeasureShield(*schema, library.rules, obs, count,
                                                          min_s), mlp_ns);
  PrintShield("1000 generated rules (5 actions):",
              MeasureShield(*schema, generated.rules, obs, count, min_s), mlp_ns);

  const std::string dir = std::filesystem::temp_directory_path().string();
  MeasureScan(*schema, library.rules.front(), quick ? 50000 : 300000, dir);
  return 0;
}
