// What `rbs falsify` writes: the crash scenes, report.json and report.md (issue 26).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <map>

#include "json/json.h"
#include "loop/errors.h"
#include "loop/falsify.h"
#include "loop/versions.h"
#include "rl/ppo_config.h"
#include "sim/action.h"

namespace rbs::loop {
namespace {

using json::Json;

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  if (!out) throw InputError("--out: cannot write " + path.string());
}

std::string CrashFile(const FoundCrash& c) {
  char buf[64];
  // A --method seeds crash is a (task, seed, actions) record, not a scene.
  std::snprintf(buf, sizeof buf, "crashes/%s-%05d%s.json", c.task.c_str(), c.episode,
                c.point.empty() ? "-seed" : "");
  return buf;
}

Json Robustness(double r) { return std::isfinite(r) ? Json(r) : Json(nullptr); }

Json ConfigJson(const FalsifyConfig& c) {
  Json o = Json::object();
  o["policy"] = c.policy;
  o["db"] = c.db;
  o["task"] = c.task;
  o["method"] = FalsifyMethodName(c.method);
  o["objective"] = FalsifyObjectiveName(c.objective);
  o["budget"] = c.budget;
  o["seed"] = c.seed;
  o["jobs"] = c.jobs;
  o["population"] = c.population;
  o["elite_fraction"] = c.elite_fraction;
  o["smoothing"] = c.smoothing;
  o["fallback"] = rl::FallbackName(c.fallback);
  o["fallback_action"] = c.fallback_action;
  o["explain_horizon"] = c.explain.horizon;
  o["explain_budget"] = c.explain.max_rollout_steps;
  return o;
}

}  // namespace

std::vector<CrashGroup> GroupCrashes(const FalsifyResult& result) {
  std::map<std::string, CrashGroup> by_key;
  for (int i = 0; i < static_cast<int>(result.crashes.size()); ++i) {
    const FoundCrash& c = result.crashes[i];
    CrashGroup& g = by_key[c.group];
    if (g.crashes.empty()) {
      g.key = c.group;
      g.task = c.task;
      g.leak_class = c.leak.leak_class;
      g.rules = c.rules;
    }
    g.crashes.push_back(i);
  }
  std::vector<CrashGroup> out;
  for (auto& [key, g] : by_key) out.push_back(std::move(g));
  std::stable_sort(out.begin(), out.end(), [](const CrashGroup& a, const CrashGroup& b) {
    return a.crashes.size() > b.crashes.size();
  });
  return out;
}

std::string FalsifyReportJson(const FalsifyConfig& config, const FalsifyResult& result) {
  const std::vector<CrashGroup> groups = GroupCrashes(result);
  Json doc = Json::object();
  doc["config"] = ConfigJson(config);
  doc["versions"] = VersionText();
  doc["rules"] = result.rules;
  doc["episodes"] = result.episodes;
  doc["crashes"] = static_cast<int>(result.crashes.size());
  doc["groups"] = static_cast<int>(groups.size());
  doc["crashes_per_1000_episodes"] =
      result.episodes > 0 ? 1000.0 * static_cast<double>(result.crashes.size()) / result.episodes
                          : 0.0;
  double best = 1e300;
  for (const TaskSearch& t : result.tasks) best = std::min(best, t.best_robustness);
  doc["best_robustness"] = Robustness(result.tasks.empty() ? kFarSeparation : best);
  std::array<int, kLeakClassCount> classes{};
  int replayed = 0;
  for (const FoundCrash& c : result.crashes) {
    ++classes[static_cast<int>(c.leak.leak_class)];
    replayed += c.replayed ? 1 : 0;
  }
  doc["replayed"] = replayed;
  Json by_class = Json::object();
  for (int k = 0; k < kLeakClassCount; ++k) {
    by_class[LeakClassName(static_cast<LeakClass>(k))] = classes[k];
  }
  doc["classes"] = std::move(by_class);
  doc["seconds"] = result.seconds;
  Json tasks = Json::array();
  for (const TaskSearch& t : result.tasks) {
    Json o = Json::object();
    o["task"] = t.task;
    o["dims"] = t.dims;
    o["episodes"] = t.episodes;
    o["crashes"] = t.crashes;
    int g = 0;
    for (const CrashGroup& cg : groups) g += cg.task == t.task ? 1 : 0;
    o["groups"] = g;
    o["generations"] = t.generations;
    o["restarts"] = t.restarts;
    o["best_robustness"] = Robustness(t.best_robustness);
    tasks.push_back(std::move(o));
  }
  doc["tasks"] = std::move(tasks);
  Json gs = Json::array();
  for (const CrashGroup& g : groups) {
    Json o = Json::object();
    o["key"] = g.key;
    o["task"] = g.task;
    o["class"] = LeakClassName(g.leak_class);
    o["rules"] = g.rules;
    Json files = Json::array();
    for (int i : g.crashes) files.push_back(CrashFile(result.crashes[i]));
    o["crashes"] = std::move(files);
    o["example"] = DescribeLeak(result.crashes[g.crashes.front()].leak);
    gs.push_back(std::move(o));
  }
  doc["crash_groups"] = std::move(gs);
  Json cs = Json::array();
  for (const FoundCrash& c : result.crashes) {
    Json o = Json::object();
    o["file"] = CrashFile(c);
    o["task"] = c.task;
    o["episode"] = c.episode;
    o["generation"] = c.generation;
    o["steps"] = c.run.length;
    o["fallback_steps"] = c.run.fallback_steps;
    o["crashed_on_fallback"] = c.run.crashed_on_fallback;
    o["replayed"] = c.replayed;
    o["class"] = LeakClassName(c.leak.leak_class);
    o["leak"] = DescribeLeak(c.leak);
    o["group"] = c.group;
    cs.push_back(std::move(o));
  }
  doc["crash_list"] = std::move(cs);
  return json::Dump(doc) + "\n";
}

void WriteFalsifyReport(const FalsifyConfig& config, FalsifyResult* result,
                        const std::string& dir) {
  const std::filesystem::path root(dir);
  std::error_code ec;
  std::filesystem::create_directories(root / "crashes", ec);
  if (ec) throw InputError("--out " + dir + ": cannot create the directory: " + ec.message());
  for (FoundCrash& c : result->crashes) {
    c.file = CrashFile(c);
    WriteText(root / c.file, c.scene_text + "\n");
  }
  WriteText(root / "report.json", FalsifyReportJson(config, *result));
  const std::vector<CrashGroup> groups = GroupCrashes(*result);
  std::string md = "# rbs falsify report\n\n";
  md += "policy `" + config.policy + "`, base `" + config.db + "` (" +
        std::to_string(result->rules) + " active rules), task " + config.task + ", method " +
        FalsifyMethodName(config.method) + ", objective " +
        FalsifyObjectiveName(config.objective) + ", seed " + std::to_string(config.seed) + ", " +
        std::to_string(result->episodes) + " episodes.\n\n";
  md += std::string("| task | dims | episodes | crashes | groups | best robustness (") +
        (config.objective == FalsifyObjective::kSeparation ? "m" : "s") + ") |\n";
  md += "|---|---|---|---|---|---|\n";
  char buf[256];
  for (const TaskSearch& t : result->tasks) {
    int g = 0;
    for (const CrashGroup& cg : groups) g += cg.task == t.task ? 1 : 0;
    std::snprintf(buf, sizeof buf, "| %s | %d | %d | %d | %d | %.3f |\n", t.task.c_str(), t.dims,
                  t.episodes, t.crashes, g, t.best_robustness);
    md += buf;
  }
  md += "\nGroups (task, leak class, root-cause action -> surviving alternative, the rules that\n"
        "forbid either at the root-cause step), largest first. Unavoidable crashes say the\n"
        "scenario space is too wide there, not that the shield has a hole.\n\n";
  md += "| crashes | group | example | first scene |\n|---|---|---|---|\n";
  for (const CrashGroup& g : groups) {
    const FoundCrash& first = result->crashes[g.crashes.front()];
    md += "| " + std::to_string(g.crashes.size()) + " | " + g.key + " | " +
          DescribeLeak(first.leak) + " | `" + first.file + "` |\n";
  }
  md += "\nReplay a scene: `rbs sim replay DIR/crashes/FILE.json` (the recorded actions), or\n"
        "`rbs sim replay FILE --policy POLICY --db DB` (the policy chooses again). A `-seed`\n"
        "file (--method seeds) is the task, the World::Reset seed and the actions instead.\n";
  WriteText(root / "report.md", md);
}

std::vector<SavedCrashReplay> ReplaySavedCrashes(const std::string& dir,
                                                 const ShieldedPolicy& policy,
                                                 rl::ShieldFallback fallback,
                                                 int fallback_action) {
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    const fs::path& p = it->path();
    if (p.extension() == ".json" && p.parent_path().filename() == "crashes") files.push_back(p);
  }
  if (ec) throw InputError("--replay " + dir + ": " + ec.message());
  if (files.empty()) throw InputError("--replay " + dir + ": no crashes/*.json under it");
  std::sort(files.begin(), files.end());
  const std::unique_ptr<rl::Shield> shield = policy.MakeShield();
  std::vector<SavedCrashReplay> out;
  for (const fs::path& p : files) {
    std::ifstream in(p, std::ios::binary);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string rel = fs::relative(p, dir).string();
    std::string error;
    const std::optional<Json> doc = json::Parse(text, &error);
    if (!doc) throw InputError(rel + ": " + error);
    std::optional<sim::World> start;
    std::vector<int> recorded;
    const Json* actions = json::Find(*doc, "actions");
    if (actions != nullptr && actions->is_array()) {
      for (const Json& a : *actions) {
        const std::optional<sim::Action> act =
            a.is_string() ? sim::ParseAction(a.get<std::string>()) : std::nullopt;
        recorded.push_back(act ? static_cast<int>(*act) : -1);
      }
    }
    const Json* task = json::Find(*doc, "task");
    const Json* seed = json::Find(*doc, "seed");
    if (task != nullptr && seed != nullptr && task->is_string() && seed->is_number_unsigned()) {
      const std::optional<sim::TaskId> id = sim::ParseTask(task->get<std::string>());
      if (!id) {
        throw InputError(rel + ": $.task: unknown task " + json::Quote(task->get<std::string>()));
      }
      start.emplace(*id, sim::DefaultConfig(*id));
      start->Reset(seed->get<std::uint64_t>());
    } else {
      try {
        start.emplace(SceneWorld(text));
      } catch (const InputError& e) {
        throw InputError(rel + ": " + e.what());
      }
    }
    const ScenarioEpisode run = policy.Run(*start, shield.get(), fallback, fallback_action);
    out.push_back({rel, run.crashed, run.actions == recorded, run.length});
  }
  return out;
}

}  // namespace rbs::loop
