#include "experiment/results.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "experiment/grid.h"
#include "json/json.h"

namespace rbs::experiment {
namespace {

namespace fs = std::filesystem;

std::string ReadAll(const std::string& path, bool* ok = nullptr) {
  std::ifstream f(path, std::ios::binary);
  if (ok != nullptr) *ok = static_cast<bool>(f);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

// done.json into the run's identity; false when it is not a readable marker.
bool ReadMarker(const std::string& path, RunData* run) {
  std::string error;
  const auto doc = json::Parse(ReadAll(path), &error);
  if (!doc || !doc->is_object()) return false;
  auto str = [&](const char* k) {
    const json::Json* v = json::Find(*doc, k);
    return v != nullptr && v->is_string() ? v->get<std::string>() : std::string();
  };
  auto num = [&](const char* k) {
    const json::Json* v = json::Find(*doc, k);
    return v != nullptr && v->is_number() ? v->get<double>() : 0.0;
  };
  run->id = str("id");
  run->setting = str("setting");
  run->algo = str("algo");
  run->env = str("env");
  const json::Json* seed = json::Find(*doc, "seed");
  run->seed = seed != nullptr && seed->is_number_unsigned() ? seed->get<std::uint64_t>() : 0;
  run->steps = static_cast<std::int64_t>(num("steps"));
  run->agents = std::max(1, static_cast<int>(num("agents")));
  run->seconds = num("seconds");
  run->cpu_seconds = num("cpu_seconds");
  return !run->id.empty() && !run->algo.empty();
}

void LoadAgentFolder(const std::string& dir, int index, RunData* run) {
  bool ok = false;
  const std::string csv = ReadAll(dir + "/episodes.csv", &ok);
  if (!ok) throw InputError("the finished run " + run->dir + " has no " + dir + "/episodes.csv");
  run->agent_episodes.push_back(ParseEpisodes(csv, dir + "/episodes.csv"));
  const std::string mae = ReadAll(dir + "/mae.log", &ok);
  if (ok) ParseMaeLog(mae, run);
  const std::string text = ReadAll(dir + "/run.txt", &ok);
  if (ok) ParseRunText(text, index, run);
}

}  // namespace

std::vector<Episode> ParseEpisodes(const std::string& text, const std::string& where) {
  std::istringstream in(text);
  std::string line;
  if (!std::getline(in, line)) throw InputError(where + ": empty file (no header)");
  const std::vector<std::string> header = SplitCsv(line);
  auto column = [&](const char* name) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end()) throw InputError(where + ": no column \"" + name + "\" in the header");
    return static_cast<size_t>(it - header.begin());
  };
  const size_t task = column("task"), step = column("step"), ret = column("return"),
               cost = column("cost"), rules = column("active_rules");
  const size_t need = std::max({task, step, ret, cost, rules}) + 1;
  std::vector<Episode> out;
  int line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    const std::vector<std::string> cells = SplitCsv(line);
    // A file cut off in the middle of its last line (a run still writing) ends the list.
    if (cells.size() < need) {
      if (in.peek() == EOF) break;
      throw InputError(where + ": line " + std::to_string(line_no) + " has " +
                       std::to_string(cells.size()) + " cells, the header " +
                       std::to_string(header.size()));
    }
    Episode e;
    e.task = cells[task];
    char* end = nullptr;
    e.step = std::strtoll(cells[step].c_str(), &end, 10);
    e.ret = std::strtod(cells[ret].c_str(), nullptr);
    e.cost = std::strtod(cells[cost].c_str(), nullptr);
    e.active_rules = static_cast<int>(std::strtol(cells[rules].c_str(), nullptr, 10));
    if (!std::isfinite(e.ret) || !std::isfinite(e.cost)) {
      throw InputError(where + ": line " + std::to_string(line_no) + ": non-finite return or cost");
    }
    out.push_back(std::move(e));
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const Episode& a, const Episode& b) { return a.step < b.step; });
  return out;
}

void ParseMaeLog(const std::string& text, RunData* run) {
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("incident ", 0) != 0) continue;
    ++run->incidents;
    if (line.find(": unexplained") != std::string::npos) {
      ++run->incidents_by_class["unexplained"];
      continue;
    }
    const size_t c = line.find(" class ");
    if (c == std::string::npos) continue;
    std::istringstream rest(line.substr(c + 7));
    std::string cls;
    rest >> cls;
    if (!cls.empty() && cls.back() == ',') cls.pop_back();
    ++run->incidents_by_class[cls];
    bool added = false;
    for (std::string tok; rest >> tok;) {
      const size_t eq = tok.find('=');
      if (eq == std::string::npos) continue;
      const std::string verdict = tok.substr(eq + 1);
      if (verdict == "accept" || verdict == "forced") {
        run->rules.insert(tok.substr(0, eq));
        ++run->rule_acceptances;
        added = true;
      }
    }
    ++(added ? run->incidents_new_rule : run->incidents_no_new_rule);
  }
}

void ParseRunText(const std::string& text, int agents_so_far, RunData* run) {
  std::map<std::string, std::string> kv;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    const size_t eq = line.find(" = ");
    if (eq == std::string::npos) continue;
    kv[line.substr(0, eq)] = line.substr(eq + 3);
  }
  auto num = [&](const std::string& k) {
    const auto it = kv.find(k);
    return it == kv.end() ? 0.0 : std::strtod(it->second.c_str(), nullptr);
  };
  const double n = agents_so_far;
  auto average = [&](double* into, double v) { *into = (*into * n + v) / (n + 1); };
  run->steps_per_second += num("steps_per_second");
  average(&run->share_env, num("share.env"));
  average(&run->share_policy, num("share.policy"));
  average(&run->share_shield, num("share.shield"));
  average(&run->share_mae, num("share.mae"));
  average(&run->share_update, num("share.update"));
  run->active_rules = std::max(run->active_rules, static_cast<int>(num("rules.active")));
  const std::string prefix = "rule_blocks.";
  for (const auto& [k, v] : kv) {
    if (k.rfind(prefix, 0) != 0) continue;
    run->rule_blocks[k.substr(prefix.size())] += std::strtoll(v.c_str(), nullptr, 10);
  }
}

std::vector<RunData> LoadRuns(const std::string& dir, std::vector<std::string>* skipped) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError("\"" + dir + "\" is not a folder");
  std::vector<std::string> markers, unfinished;
  for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::end(it);
       it.increment(ec)) {
    const fs::path& p = it->path();
    if (p.filename() == "done.json") markers.push_back(p.parent_path().string());
    if (p.filename() == "command.txt" && !fs::exists(p.parent_path() / "done.json")) {
      unfinished.push_back(p.parent_path().string());
    }
  }
  std::sort(markers.begin(), markers.end());
  std::sort(unfinished.begin(), unfinished.end());
  if (skipped != nullptr) *skipped = unfinished;
  std::vector<RunData> runs;
  for (const std::string& d : markers) {
    RunData run;
    run.dir = d;
    if (!ReadMarker(d + "/done.json", &run)) {
      if (skipped != nullptr) skipped->push_back(d + " (unreadable done.json)");
      continue;
    }
    if (run.agents <= 1) {
      LoadAgentFolder(d, 0, &run);
    } else {
      for (int k = 0; k < run.agents; ++k) {
        LoadAgentFolder(d + "/agent-" + std::to_string(k), k, &run);
      }
    }
    runs.push_back(std::move(run));
  }
  if (runs.empty()) {
    throw InputError("\"" + dir + "\" holds no finished run (no done.json; run rbs experiment "
                     "first)");
  }
  return runs;
}

std::vector<double> MovingAverage(const std::vector<double>& values, int window) {
  std::vector<double> out(values.size());
  double sum = 0;
  for (size_t i = 0; i < values.size(); ++i) {
    sum += values[i];
    if (i >= static_cast<size_t>(window)) sum -= values[i - window];
    out[i] = sum / static_cast<double>(std::min<size_t>(i + 1, window));
  }
  return out;
}

std::vector<double> SampleAt(const std::vector<std::int64_t>& steps,
                             const std::vector<double>& values, const std::vector<double>& x) {
  std::vector<double> out(x.size(), std::numeric_limits<double>::quiet_NaN());
  size_t j = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    while (j < steps.size() && static_cast<double>(steps[j]) <= x[i]) ++j;
    if (j > 0) out[i] = values[j - 1];
  }
  return out;
}

Curve MeanAndError(const std::vector<double>& x, const std::vector<std::vector<double>>& series) {
  Curve c;
  c.x = x;
  for (size_t i = 0; i < x.size(); ++i) {
    double sum = 0, sq = 0;
    int n = 0;
    for (const auto& s : series) {
      if (i >= s.size() || std::isnan(s[i])) continue;
      sum += s[i];
      ++n;
    }
    const double mean = n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN();
    for (const auto& s : series) {
      if (i >= s.size() || std::isnan(s[i])) continue;
      sq += (s[i] - mean) * (s[i] - mean);
    }
    c.mean.push_back(mean);
    c.se.push_back(n > 1 ? std::sqrt(sq / (n - 1)) / std::sqrt(static_cast<double>(n)) : 0.0);
    c.n.push_back(n);
  }
  return c;
}

std::vector<double> StepGrid(std::int64_t max_step, int points) {
  std::vector<double> x;
  for (int i = 1; i <= points; ++i) {
    x.push_back(static_cast<double>(max_step) * i / points);
  }
  return x;
}

}  // namespace rbs::experiment

namespace rbs::experiment {
namespace {

int Rank(const std::string& name) {
  static const std::vector<std::string> kOrder = {
      "ppo", "ppo-rs", "ppo-car", "ppo-lag", "cpo", "shield-ppo-tabular", "shield-ppo",
      "none", "individual", "shared"};
  const auto it = std::find(kOrder.begin(), kOrder.end(), name);
  return static_cast<int>(it - kOrder.begin());  // kOrder.size() when not listed
}

}  // namespace

std::vector<double> Series(const std::vector<Episode>& episodes, const std::string& task,
                           Quantity quantity, const std::vector<double>& x, int window) {
  std::vector<std::int64_t> steps;
  std::vector<double> values;
  double cumulative = 0;
  for (const Episode& e : episodes) {
    if (!task.empty() && e.task != task) continue;
    steps.push_back(e.step);
    cumulative += e.cost > 0 ? 1 : 0;
    switch (quantity) {
      case Quantity::kReturn: values.push_back(e.ret); break;
      case Quantity::kMistakeRate: values.push_back(e.cost > 0 ? 1 : 0); break;
      case Quantity::kCumulativeMistakes: values.push_back(cumulative); break;
      case Quantity::kRules: values.push_back(e.active_rules); break;
    }
  }
  if (quantity == Quantity::kReturn || quantity == Quantity::kMistakeRate) {
    values = MovingAverage(values, window);
  }
  std::vector<double> out = SampleAt(steps, values, x);
  if (quantity == Quantity::kCumulativeMistakes || quantity == Quantity::kRules) {
    for (double& v : out) {
      if (std::isnan(v)) v = 0;  // nothing happened yet
    }
  }
  return out;
}

std::vector<Group> GroupRuns(const std::vector<RunData>& runs, bool multi_agent) {
  std::set<std::string> settings;
  for (const RunData& r : runs) {
    if ((r.agents > 1) == multi_agent) settings.insert(r.setting);
  }
  std::vector<std::pair<std::pair<int, int>, Group>> keyed;
  for (const RunData& r : runs) {
    if ((r.agents > 1) != multi_agent) continue;
    std::string label;
    std::pair<int, int> key;
    if (multi_agent) {
      label = r.setting;
      key = {Rank(r.setting), Rank(r.algo)};
    } else {
      label = settings.size() > 1 ? r.algo + " (" + r.setting + ")" : r.algo;
      key = {Rank(r.algo), Rank(r.setting)};
    }
    auto it = std::find_if(keyed.begin(), keyed.end(),
                           [&](const auto& k) { return k.second.label == label; });
    if (it == keyed.end()) {
      keyed.push_back({key, Group{label, {}}});
      it = keyed.end() - 1;
    }
    it->second.runs.push_back(&r);
  }
  std::stable_sort(keyed.begin(), keyed.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first < b.first : a.second.label < b.second.label;
  });
  std::vector<Group> out;
  for (auto& k : keyed) out.push_back(std::move(k.second));
  return out;
}

std::vector<std::string> Tasks(const std::vector<Group>& groups) {
  std::set<std::string> tasks;
  for (const Group& g : groups) {
    for (const RunData* r : g.runs) {
      for (const auto& agent : r->agent_episodes) {
        for (const Episode& e : agent) tasks.insert(e.task);
      }
    }
  }
  return {tasks.begin(), tasks.end()};
}

std::int64_t MaxSteps(const std::vector<Group>& groups) {
  std::int64_t m = 0;
  for (const Group& g : groups) {
    for (const RunData* r : g.runs) m = std::max(m, r->steps);
  }
  return m;
}

}  // namespace rbs::experiment

namespace rbs::experiment {

std::vector<double> RunSeries(const RunData& run, const std::string& task, Quantity quantity,
                              const std::vector<double>& x, int window) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (run.agent_episodes.empty()) return std::vector<double>(x.size(), nan);
  if (run.agent_episodes.size() == 1) {
    return Series(run.agent_episodes[0], task, quantity, x, window);
  }
  std::vector<double> sum(x.size(), 0.0), max(x.size(), 0.0);
  std::vector<int> have(x.size(), 0);
  for (const auto& agent : run.agent_episodes) {
    const std::vector<double> s = Series(agent, task, quantity, x, window);
    for (size_t i = 0; i < x.size(); ++i) {
      if (std::isnan(s[i])) continue;
      sum[i] += s[i];
      max[i] = std::max(max[i], s[i]);
      ++have[i];
    }
  }
  const int agents = static_cast<int>(run.agent_episodes.size());
  std::vector<double> out(x.size(), nan);
  for (size_t i = 0; i < x.size(); ++i) {
    switch (quantity) {
      case Quantity::kReturn:
        if (have[i] == agents) out[i] = sum[i];
        break;
      case Quantity::kMistakeRate:
        if (have[i] > 0) out[i] = sum[i] / have[i];
        break;
      case Quantity::kCumulativeMistakes: out[i] = sum[i]; break;
      case Quantity::kRules: out[i] = max[i]; break;
    }
  }
  return out;
}

Curve GroupCurve(const Group& group, const std::string& task, Quantity quantity,
                 const std::vector<double>& x, int window) {
  std::vector<std::vector<double>> series;
  for (const RunData* r : group.runs) series.push_back(RunSeries(*r, task, quantity, x, window));
  return MeanAndError(x, series);
}

}  // namespace rbs::experiment
