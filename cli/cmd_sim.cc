// `rbs sim run | replay | bench`: the driving simulator from the command line (sim/).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cli/args.h"
#include "cli/commands.h"
#include "json/json.h"
#include "loop/falsify.h"
#include "sim/benchmark.h"
#include "sim/render.h"
#include "sim/scene.h"
#include "sim/world.h"

namespace rbs::cli {
namespace {

const std::vector<std::string> kTaskChoices = {"highway", "merge",  "ego_merge", "intersection",
                                               "two_way", "u_turn", "multi_task"};

// --preset and --config "key=value;key=value" on top of the task's defaults.
std::optional<sim::Config> BuildConfig(const Options& opts, const std::string& task) {
  std::optional<sim::Config> config;
  const std::string preset = opts.Get("preset");
  if (!preset.empty()) {
    if (task != "highway") throw UsageError("--preset needs --task highway, got --task " + task);
    config = preset == "highway-v0" ? sim::HighwayV0Config() : sim::HighwayFastV0Config();
  }
  const std::string text = opts.Get("config");
  if (text.empty()) return config;
  if (task == "multi_task") throw UsageError("--config does not apply to multi_task");
  if (!config) config = sim::DefaultConfig(*sim::ParseTask(task));
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ';')) {
    if (item.empty()) continue;
    const size_t eq = item.find('=');
    if (eq == std::string::npos) {
      throw UsageError("--config takes key=value items separated by ';', got \"" + item + "\"");
    }
    const std::string err = sim::SetConfigText(&*config, item.substr(0, eq), item.substr(eq + 1));
    if (!err.empty()) throw UsageError("--config: " + err);
  }
  return config;
}

sim::World MakeWorld(const Options& opts, const std::string& task) {
  std::string error;
  std::optional<sim::World> w = sim::World::Create(task, BuildConfig(opts, task), &error);
  if (!w) throw UsageError("--config: " + error);
  return *w;
}

void WriteFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out) throw UsageError("cannot write " + path);
}

int SimRun(int argc, char** argv) {
  Options opts("rbs sim run", "run episodes of a driving task and print return, length, crash");
  opts.Flag("task", "highway", "highway | merge | ego_merge | intersection | two_way | u_turn | "
                               "multi_task");
  opts.Flag("episodes", "10", "number of episodes");
  opts.Flag("seed", "0", "seed of the first episode (episode k uses seed + k)");
  opts.Flag("policy", "random", "random (uniform over valid actions) | idle");
  opts.Flag("preset", "", "highway only: highway-v0 | highway-fast-v0 (stock configurations)");
  opts.Flag("config", "", "highway-env config keys, \"key=value;key=value\"");
  opts.Flag("render", "", "write the first episode as an SVG strip of frames");
  opts.Switch("json", "one JSON object per episode, then a summary object");
  opts.Epilog("Example:\n  rbs sim run --task merge --episodes 5 --seed 1 --render merge.svg");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const std::string task = opts.GetChoice("task", kTaskChoices);
  if (opts.Has("preset")) opts.GetChoice("preset", {"highway-v0", "highway-fast-v0"});
  const int episodes = static_cast<int>(opts.GetInt("episodes", 1, 1000000));
  const std::uint64_t seed = opts.GetSeed("seed");
  const bool idle = opts.GetChoice("policy", {"random", "idle"}) == "idle";
  const bool json = opts.Has("json");
  sim::World world = MakeWorld(opts, task);
  sim::Rng policy_rng(seed ^ 0x5eedull);
  std::vector<sim::World> frames;
  double sum_return = 0, sum_length = 0;
  int crashes = 0;
  for (int e = 0; e < episodes; ++e) {
    world.Reset(seed + e);
    if (e == 0 && opts.Has("render")) frames.push_back(world);
    double ret = 0;
    sim::StepResult r;
    while (true) {
      int a = static_cast<int>(sim::Action::kIdle);
      if (!idle) {
        do {
          a = policy_rng.UniformInt(sim::kActionCount);
        } while (!(world.ValidActions() & (1u << a)));
      }
      r = world.Step(static_cast<sim::Action>(a));
      ret += r.reward;
      if (e == 0 && opts.Has("render")) frames.push_back(world);
      if (r.terminated || r.truncated) break;
    }
    const std::string task_name(sim::TaskName(world.task()));
    if (json) {
      // The one JSON writer (json/json.h); the return to 7 significant digits.
      const json::Json row = {{"episode", e},
                              {"seed", seed + static_cast<std::uint64_t>(e)},
                              {"task", task_name},
                              {"return", json::Rounded(ret, 7)},
                              {"length", world.episode_step()},
                              {"crash", r.crashed ? 1 : 0}};
      std::printf("%s\n", json::Dump(row).c_str());
    } else {
      std::printf("episode %d  seed %llu  task %-12s  return %8.3f  length %4d  crash %d\n", e,
                  static_cast<unsigned long long>(seed + e), task_name.c_str(), ret,
                  world.episode_step(), r.crashed ? 1 : 0);
    }
    sum_return += ret;
    sum_length += world.episode_step();
    crashes += r.crashed;
  }
  if (json) {
    const json::Json summary = {{"episodes", episodes},
                                {"mean_return", json::Rounded(sum_return / episodes, 7)},
                                {"mean_length", json::Rounded(sum_length / episodes, 6)},
                                {"crash_rate", json::Rounded(double(crashes) / episodes, 4)}};
    std::printf("%s\n", json::Dump(summary).c_str());
  } else {
    std::printf("summary: %d episodes  mean return %.3f  mean length %.2f  crashes %d (%.1f%%)\n",
                episodes, sum_return / episodes, sum_length / episodes, crashes,
                100.0 * crashes / episodes);
  }
  if (opts.Has("render")) WriteFile(opts.Get("render"), sim::RenderEpisodeSvg(frames));
  return kOk;
}

int SimReplay(int argc, char** argv) {
  Options opts("rbs sim replay", "replay a scene file and write its trace (docs/scene-format.md)");
  opts.Positional("SCENE", "scene file (JSON)");
  opts.Flag("trace", "", "write the trace CSV here (step,index,role,x,y,heading,speed,...)");
  opts.Switch("frames", "one trace block per simulation frame instead of per policy step");
  opts.Flag("render", "", "write an SVG strip of the policy steps");
  opts.Flag("compare", "", "a reference trace (e.g. from highway-env v1.5): exit 1 at the first "
                           "difference (x, y, heading, speed within --tolerance; labels exact)");
  opts.Flag("tolerance", "0.01", "tolerance of --compare (m, rad, m/s)");
  opts.Flag("policy", "", "let this policy (rbs train's policy.bin) choose the actions instead, "
                          "greedy, as rbs eval runs it; exit 1 when they differ from the scene's");
  opts.Flag("db", "", "--policy: shield it with this rule base's active rules (fallback declared)");
  opts.Epilog("Errors in the scene name the JSON path, e.g. \"$.vehicles[1].speed: must be a "
              "number\" (exit 2).");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const std::string path = opts.Positional(0);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw UsageError("cannot read scene file " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  sim::Scene scene;
  std::string error;
  if (!sim::ParseScene(ss.str(), &scene, &error)) throw UsageError(path + ": " + error);
  if (opts.Has("db") && !opts.Has("policy")) throw UsageError("--db needs --policy");
  // --policy: the shielded policy's actions from the scene's start (rbs falsify's episode).
  int policy_differs_at = -1;
  std::size_t policy_steps = 0;
  const bool scene_had_actions = !scene.actions.empty();
  if (opts.Has("policy")) {
    const loop::ShieldedPolicy policy(opts.Get("policy"), opts.Get("db"));
    const std::unique_ptr<rl::Shield> shield = policy.MakeShield();
    const loop::ScenarioEpisode run =
        policy.Run(scene.world, shield.get(), rl::ShieldFallback::kDeclared, 4);
    std::vector<sim::Action> chosen;
    for (int a : run.actions) chosen.push_back(static_cast<sim::Action>(a));
    if (!scene.actions.empty() && chosen != scene.actions) {
      std::size_t k = 0;
      while (k < std::min(chosen.size(), scene.actions.size()) && chosen[k] == scene.actions[k]) {
        ++k;
      }
      policy_differs_at = static_cast<int>(k);
    }
    policy_steps = chosen.size();
    scene.actions = std::move(chosen);
  }
  // The reference is read before anything is written: a bad one is an input error (exit 2),
  // not a difference (exit 1).
  std::string reference;
  if (opts.Has("compare")) {
    const std::string ref_path = opts.Get("compare");
    std::error_code ec;
    if (std::filesystem::is_directory(ref_path, ec)) {
      throw UsageError("--compare " + ref_path + ": is a directory, not a trace file");
    }
    std::ifstream ref(ref_path, std::ios::binary);
    if (!ref) throw UsageError("cannot read reference trace " + ref_path);
    std::stringstream rs;
    rs << ref.rdbuf();
    reference = rs.str();
    if (reference.find_first_not_of(" \t\r\n") == std::string::npos) {
      throw UsageError("--compare " + ref_path + ": the reference trace is empty (expected a "
                       "header row, then one row per vehicle per step, as --trace writes)");
    }
  }
  std::string csv = sim::TraceHeader();
  std::vector<sim::World> frames;
  const bool render = opts.Has("render");
  sim::ReplayScene(&scene, opts.Has("frames"), [&](int step, const sim::World& w) {
    csv += sim::TraceRows(scene, step, w);
    if (render && (!opts.Has("frames") || step == 0 ||
                   w.road().frame_count() % (scene.config.simulation_frequency /
                                             scene.config.policy_frequency) == 0)) {
      frames.push_back(w);
    }
  });
  if (opts.Has("trace")) WriteFile(opts.Get("trace"), csv);
  if (render) WriteFile(opts.Get("render"), sim::RenderEpisodeSvg(frames));
  if (opts.Has("compare")) {
    const std::string diff =
        sim::CompareTraces(reference, csv, opts.GetDouble("tolerance", 0.0, 1e9));
    if (!diff.empty()) throw NoError("trace differs from " + opts.Get("compare") + ": " + diff);
    std::printf("trace agrees with %s\n", opts.Get("compare").c_str());
  }
  if (opts.Has("policy")) {
    if (policy_differs_at >= 0) {
      std::printf("the policy's actions differ from the scene's at step %d\n", policy_differs_at);
    } else if (scene_had_actions) {
      std::printf("the policy chose the scene's actions (%zu steps)\n", policy_steps);
    } else {
      std::printf("the policy chose %zu actions\n", policy_steps);
    }
  }
  const sim::Vehicle& ego = scene.world.ego();
  std::printf("replayed %s: scenario %s, %zu vehicles, %zu steps, ego at (%.3f, %.3f) %.3f m/s%s\n",
              path.c_str(), scene.scenario.c_str(), scene.vehicles.size(), scene.actions.size(),
              ego.position.x, ego.position.y, ego.speed, ego.crashed ? ", crashed" : "");
  return policy_differs_at >= 0 ? kNo : kOk;
}

int SimBench(int argc, char** argv) {
  Options opts("rbs sim bench", "policy steps/s per task, random policy, 1 thread and K threads");
  opts.Flag("task", "all", "all | a case name (highway-v0, highway-fast-v0, merge-v0, ...) | a task");
  opts.Flag("steps", "20000", "policy steps per case and thread count");
  opts.Flag("threads", "2", "K for the multi-thread column");
  opts.Epilog("Python highway-env and envpool figures are the reference measurements on this\n"
              "machine type (2-core Xeon); ratios are against them, \"n/a\" where there is none\n"
              "(the paper tasks). Resets are included.");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const long steps = static_cast<long>(opts.GetInt("steps", 1, 100000000));
  const int threads = static_cast<int>(opts.GetInt("threads", 1, 256));
  const std::string which = opts.Get("task");
  std::vector<sim::BenchCase> cases;
  for (const sim::BenchCase& c : sim::StandardBenchCases()) {
    if (which == "all" || c.name == which || c.name == which + " (paper task)") cases.push_back(c);
  }
  if (cases.empty()) throw UsageError("--task: unknown case \"" + which + "\"");
  std::fputs(sim::BenchTableHeader().c_str(), stdout);
  for (const sim::BenchCase& c : cases) {
    const sim::BenchResult one = sim::RunBenchmark(c, steps, 1);
    const sim::BenchResult many = sim::RunBenchmark(c, steps, threads);
    std::fputs(sim::BenchTableRow(c, one, many).c_str(), stdout);
    std::fflush(stdout);
  }
  std::printf("(K = %d threads)\n", threads);
  return kOk;
}

}  // namespace

int RunSim(int argc, char** argv) {
  static const std::vector<Subcommand> kSubcommands = {
      {"run", "", "run episodes of a task (return, length, crash; --render FILE.svg)", SimRun},
      {"replay", "SCENE", "replay a scene file, write its trace (--trace OUT.csv, --frames)",
       SimReplay},
      {"bench", "", "policy steps/s per task, 1 and K threads", SimBench},
  };
  return RunGroup("rbs sim", kSubcommands, "options: see rbs sim <subcommand> --help\n", argc,
                  argv);
}

}  // namespace rbs::cli
