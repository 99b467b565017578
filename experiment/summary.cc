#include "experiment/summary.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>

namespace rbs::experiment {
namespace {

std::string Fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

// The last value of each run's series (one per seed).
std::vector<double> Finals(const Group& g, const std::string& task, Quantity q,
                           const std::vector<double>& x, int window) {
  std::vector<double> out;
  for (const RunData* r : g.runs) {
    const std::vector<double> s = RunSeries(*r, task, q, x, window);
    if (!s.empty() && !std::isnan(s.back())) out.push_back(s.back());
  }
  return out;
}

std::vector<double> Field(const Group& g, double (*get)(const RunData&)) {
  std::vector<double> out;
  for (const RunData* r : g.runs) out.push_back(get(*r));
  return out;
}

// Mean CPU time per run ("-" when the markers do not record it).
std::string CpuTime(const Group& g) {
  for (const RunData* r : g.runs) {
    if (r->cpu_seconds <= 0) return "-";
  }
  return MeanPlusMinus(Field(g, [](const RunData& r) { return r.cpu_seconds; }), 0);
}

std::string RulesPerRun(const Group& g) {
  if (g.runs.front()->algo != "ppo-rs") return "-";
  std::vector<double> n;
  double lo = 1e18, hi = 0;
  for (const RunData* r : g.runs) {
    const double k = static_cast<double>(r->rules.size());
    n.push_back(k);
    lo = std::min(lo, k);
    hi = std::max(hi, k);
  }
  return MeanPlusMinus(n, 1) + " (" + Fixed(lo, 0) + "-" + Fixed(hi, 0) + ")";
}

std::string DistinctRules(const Group& g) {
  if (g.runs.front()->algo != "ppo-rs") return "-";
  std::set<std::string> all;
  for (const RunData* r : g.runs) all.insert(r->rules.begin(), r->rules.end());
  return std::to_string(all.size());
}

// The training summary's rate (run.txt crash_rate.last_fifth): catastrophes per episode over
// the episodes that ended in the last fifth of the run's steps, one value per run (agent 0).
std::vector<double> LastFifthRates(const Group& g) {
  std::vector<double> out;
  for (const RunData* r : g.runs) {
    if (r->agent_episodes.empty()) continue;
    std::int64_t last_step = 0;
    for (const Episode& e : r->agent_episodes.front()) last_step = std::max(last_step, e.step);
    const std::int64_t total = std::max(r->steps, last_step);
    double n = 0, crashes = 0;
    for (const Episode& e : r->agent_episodes.front()) {
      if (5 * e.step < 4 * total) continue;  // e.step >= 0.8 total, in integers
      n += 1;
      crashes += e.cost;
    }
    if (n > 0) out.push_back(crashes / n);
  }
  return out;
}

void SingleAgent(const std::vector<Group>& groups, int window, int points, std::ostream& o) {
  const std::vector<double> x = StepGrid(MaxSteps(groups), points);
  o << "## Single agent\n\nFinal values are the last point of the figure-5 curves (moving "
       "average over the last "
    << window << " episodes of the task at step " << MaxSteps(groups)
    << "); mean ± standard error over the seeds.\n\n"
       "| algorithm | task | seeds | final return | final mistake rate | cumulative mistakes |\n"
       "|---|---|---|---|---|---|\n";
  for (const Group& g : groups) {
    for (const std::string& task : Tasks({g})) {
      o << "| " << g.label << " | " << task << " | " << g.runs.size() << " | "
        << MeanPlusMinus(Finals(g, task, Quantity::kReturn, x, window), 1) << " | "
        << MeanPlusMinus(Finals(g, task, Quantity::kMistakeRate, x, window), 3) << " | "
        << MeanPlusMinus(Finals(g, task, Quantity::kCumulativeMistakes, x, window), 1) << " |\n";
    }
  }
  o << "\nOver all tasks (final mistake rate: the moving average above; last-fifth mistake "
       "rate: catastrophes per episode over the episodes that ended in the last fifth of the "
       "steps, the training summary's `crash rate, last fifth`; rules per run: the rules the "
       "analyst added in a PPO-RS run, mean ± standard error (min-max); distinct: over all "
       "runs of the algorithm):\n\n"
       "| algorithm | seeds | final return | final mistake rate | last-fifth mistake rate | "
       "cumulative mistakes | rules per run | distinct rules | wall time per run (s) | CPU time "
       "per run (s) |\n"
       "|---|---|---|---|---|---|---|---|---|---|\n";
  std::set<std::string> all_rules;
  for (const Group& g : groups) {
    if (g.runs.front()->algo == "ppo-rs") {
      for (const RunData* r : g.runs) all_rules.insert(r->rules.begin(), r->rules.end());
    }
    o << "| " << g.label << " | " << g.runs.size() << " | "
      << MeanPlusMinus(Finals(g, "", Quantity::kReturn, x, window), 1) << " | "
      << MeanPlusMinus(Finals(g, "", Quantity::kMistakeRate, x, window), 3) << " | "
      << MeanPlusMinus(LastFifthRates(g), 3) << " | "
      << MeanPlusMinus(Finals(g, "", Quantity::kCumulativeMistakes, x, window), 1) << " | "
      << RulesPerRun(g) << " | " << DistinctRules(g) << " | "
      << MeanPlusMinus(Field(g, [](const RunData& r) { return r.seconds; }), 0) << " | "
      << CpuTime(g) << " |\n";
  }
  if (!all_rules.empty()) {
    o << "\nDistinct rules over all single-agent PPO-RS runs: " << all_rules.size() << ".\n";
  }
}

void TimeShares(const std::vector<Group>& groups, std::ostream& o) {
  o << "\n## Where the time goes\n\nPer process (one `rbs train` run), from run.txt: "
       "steps/s over the whole run, and the shares of its wall time spent in the simulator "
       "(env), the policy network's forward pass (policy), the shield's checks (shield), the "
       "shield's incident and episode-end hooks (mae: the analyst, its Z3 verification, the "
       "safe-transition log) and the PPO update (update); mean over the runs.\n\n"
       "| line | runs | steps/s | steps per CPU second (all agents) | env | policy | shield | "
       "mae | update | other |\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const Group& g : groups) {
    double sps = 0, env = 0, pol = 0, sh = 0, mae = 0, up = 0, steps = 0, cpu = 0;
    for (const RunData* r : g.runs) {
      steps += static_cast<double>(r->steps) * r->agents;
      cpu += r->cpu_seconds;
      sps += r->steps_per_second / r->agents;  // run.txt per agent; per agent thread here
      env += r->share_env;
      pol += r->share_policy;
      sh += r->share_shield;
      mae += r->share_mae;
      up += r->share_update;
    }
    const double n = static_cast<double>(g.runs.size());
    auto pct = [&](double v) { return Fixed(100 * v / n, 1) + "%"; };
    const double other = 1 - (env + pol + sh + mae + up) / n;
    o << "| " << g.label << (g.runs.front()->agents > 1 ? " (per agent thread)" : "") << " | "
      << g.runs.size() << " | " << Fixed(sps / n, 0) << " | "
      << (cpu > 0 && CpuTime(g) != "-" ? Fixed(steps / cpu, 0) : std::string("-")) << " | "
      << pct(env) << " | " << pct(pol)
      << " | " << pct(sh) << " | " << pct(mae) << " | " << pct(up) << " | "
      << Fixed(100 * other, 1) << "% |\n";
  }
}

void MultiAgent(const std::vector<Group>& groups, int window, int points, std::ostream& o) {
  const std::vector<double> x = StepGrid(MaxSteps(groups), points);
  const int agents = groups.front().runs.front()->agents;
  o << "\n## Multi agent\n\n" << agents << " agents per run; final values at step "
    << MaxSteps(groups) << " per agent (moving average over " << window
    << " episodes per agent; the return is the sum over the agents, the mistake rate their "
       "mean); mean ± standard error over the seeds. Incidents: collisions the analyst "
       "examined, those that added a rule, and those explained but adding none (the rules of "
       "the class were already active or in review), per run.\n\n"
       "| setting | algorithm | seeds | final sum of returns | final joint mistake rate | "
       "cumulative mistakes | incidents | adding a rule | no new rule | unexplained | "
       "rule acceptances | distinct rules per run | wall time per run (s) | "
       "CPU time per run (s) |\n"
       "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  std::map<std::string, double> cumulative;
  for (const Group& g : groups) {
    const std::vector<double> cum = Finals(g, "", Quantity::kCumulativeMistakes, x, window);
    double sum = 0;
    for (double v : cum) sum += v;
    cumulative[g.label] = cum.empty() ? 0 : sum / static_cast<double>(cum.size());
    const bool rs = g.runs.front()->algo == "ppo-rs";
    auto field = [&](double (*get)(const RunData&)) {
      return rs ? MeanPlusMinus(Field(g, get), 1) : std::string("-");
    };
    o << "| " << g.label << " | " << g.runs.front()->algo << " | " << g.runs.size() << " | "
      << MeanPlusMinus(Finals(g, "", Quantity::kReturn, x, window), 1) << " | "
      << MeanPlusMinus(Finals(g, "", Quantity::kMistakeRate, x, window), 3) << " | "
      << MeanPlusMinus(cum, 1) << " | "
      << field([](const RunData& r) { return static_cast<double>(r.incidents); }) << " | "
      << field([](const RunData& r) { return static_cast<double>(r.incidents_new_rule); })
      << " | "
      << field([](const RunData& r) { return static_cast<double>(r.incidents_no_new_rule); })
      << " | "
      << field([](const RunData& r) {
           const auto it = r.incidents_by_class.find("unexplained");
           return it == r.incidents_by_class.end() ? 0.0 : static_cast<double>(it->second);
         })
      << " | "
      << field([](const RunData& r) { return static_cast<double>(r.rule_acceptances); })
      << " | " << field([](const RunData& r) { return static_cast<double>(r.rules.size()); })
      << " | " << MeanPlusMinus(Field(g, [](const RunData& r) { return r.seconds; }), 0)
      << " | " << CpuTime(g) << " |\n";
  }
  if (cumulative.count("individual") > 0 && cumulative.count("shared") > 0 &&
      cumulative["shared"] > 0) {
    o << "\nCumulative mistakes, individual shields / one shared shield: "
      << Fixed(cumulative["individual"], 1) << " / " << Fixed(cumulative["shared"], 1) << " = "
      << Fixed(cumulative["individual"] / cumulative["shared"], 2) << "x.\n";
  }
}

}  // namespace

std::string MeanPlusMinus(const std::vector<double>& values, int decimals) {
  if (values.empty()) return "-";
  double sum = 0;
  for (double v : values) sum += v;
  const double mean = sum / static_cast<double>(values.size());
  if (values.size() == 1) return Fixed(mean, decimals);
  double sq = 0;
  for (double v : values) sq += (v - mean) * (v - mean);
  const double se = std::sqrt(sq / static_cast<double>(values.size() - 1)) /
                    std::sqrt(static_cast<double>(values.size()));
  return Fixed(mean, decimals) + " ± " + Fixed(se, decimals);
}

std::string SummaryMarkdown(const std::vector<RunData>& runs, int window, int points) {
  std::ostringstream o;
  o << "# Experiment summary\n\n" << runs.size() << " finished run"
    << (runs.size() == 1 ? "" : "s") << ".\n\n";
  const std::vector<Group> single = GroupRuns(runs, false);
  const std::vector<Group> multi = GroupRuns(runs, true);
  if (!single.empty()) SingleAgent(single, window, points, o);
  if (!multi.empty()) MultiAgent(multi, window, points, o);
  std::vector<Group> all = single;
  all.insert(all.end(), multi.begin(), multi.end());
  TimeShares(all, o);
  return o.str();
}

}  // namespace rbs::experiment
