#pragma once
// Reading the finished runs of a grid folder (experiment/runner.h) and the statistics that
// `rbs plot` draws: per-run moving averages sampled on a step grid, then mean and standard
// error over seeds (rl.md, "Experiments"; the paper's figures 3, 5 and 6).
//
// Conventions (safe-rl.md 1.8 and 5): the mistake rate of an episode is its cost (1 when it
// ended in a collision, else 0); a curve's value at step x is the trailing moving average over
// the last `window` (50) episodes of that task that ended at or before x; the band is the
// standard error over seeds, SD / sqrt(n) (the paper's words; the authors' code drew +-1 SD).
#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "experiment/grid.h"  // InputError

namespace rbs::experiment {

struct Episode {
  std::string task;
  std::int64_t step = 0;   // the agent's step at the end of the episode
  double ret = 0;          // undiscounted return
  double cost = 0;         // 1: ended in a catastrophe
  int active_rules = 0;
};

// One finished run (a folder with done.json).
struct RunData {
  std::string id, setting, algo, env, dir;
  std::uint64_t seed = 0;
  std::int64_t steps = 0;  // per agent
  int agents = 1;
  double seconds = 0;      // wall time of the process (done.json)
  double cpu_seconds = 0;  // its CPU time (done.json; 0 when not recorded)
  std::vector<std::vector<Episode>> agent_episodes;  // one list per agent, in step order
  // From mae.log (ppo-rs with the library analyst), over the run's agents:
  std::map<std::string, int> incidents_by_class;     // "unexplained" for the unexplained
  std::set<std::string> rules;                       // rules accepted or forced in this run
  int rule_acceptances = 0;       // accept/forced verdicts over the agents (with repeats)
  int incidents = 0;              // incidents analysed
  int incidents_new_rule = 0;     // ... that added at least one rule
  int incidents_no_new_rule = 0;  // ... explained, but every rule of the class was already
                                  // active or had been sent to review (the rule did not cover
                                  // this state, or was rejected)
  std::map<std::string, std::int64_t> rule_blocks;   // run.txt: times each rule fired
  // From run.txt (summed over agents, shares averaged): throughput and where the time went.
  double steps_per_second = 0;
  double share_env = 0, share_policy = 0, share_shield = 0, share_mae = 0, share_update = 0;
  int active_rules = 0;    // at the end (the largest over the agents)
};

// Every finished run under `dir` (recursively, by done.json); folders without it are listed in
// *skipped. Throws InputError when `dir` is not a folder or holds no finished run.
std::vector<RunData> LoadRuns(const std::string& dir, std::vector<std::string>* skipped);

// Parses mae.log text into `run` (incidents_by_class, rules).
void ParseMaeLog(const std::string& text, RunData* run);
// Parses one run.txt ("key = value") into the shares, throughput and rule_blocks of `run`;
// `agents_so_far` is how many run.txt files were parsed before (for the averages).
void ParseRunText(const std::string& text, int agents_so_far, RunData* run);
// Parses episodes.csv text (rl/episode_log.h's columns, found by name). Throws InputError
// naming `where` on a malformed file.
std::vector<Episode> ParseEpisodes(const std::string& text, const std::string& where);

// A curve: mean and standard error over seeds at each x.
struct Curve {
  std::vector<double> x, mean, se;
  std::vector<int> n;  // seeds with a value at x
};

// The trailing moving average of `values` over `window` entries (shorter at the start).
std::vector<double> MovingAverage(const std::vector<double>& values, int window);

// Samples a step function given by (steps, values) (steps ascending) at each x: the value of
// the last entry with step <= x; NaN before the first.
std::vector<double> SampleAt(const std::vector<std::int64_t>& steps,
                             const std::vector<double>& values, const std::vector<double>& x);

// Mean and standard error over the series (NaN entries ignored) at each x.
Curve MeanAndError(const std::vector<double>& x, const std::vector<std::vector<double>>& series);

// `points` evenly spaced steps in (0, max_step].
std::vector<double> StepGrid(std::int64_t max_step, int points);

}  // namespace rbs::experiment

namespace rbs::experiment {

// What a curve shows.
enum class Quantity {
  kReturn,              // moving average of the episodic return
  kMistakeRate,         // moving average of the episode cost
  kCumulativeMistakes,  // catastrophes so far
  kRules,               // active rules at the end of the last episode
};

// One agent's `quantity` at each x, over its episodes of `task` ("" = all tasks).
std::vector<double> Series(const std::vector<Episode>& episodes, const std::string& task,
                           Quantity quantity, const std::vector<double>& x, int window);

// The runs of one line of a figure: an algorithm (single agent), or a setting (multi agent).
struct Group {
  std::string label;
  std::vector<const RunData*> runs;
};

// Single-agent (`multi_agent` false: agents == 1) or multi-agent runs, grouped by algorithm
// (with the setting in the label when there are several) or by setting; the paper's order
// first (ppo, ppo-rs, ...; none, individual, shared), then by name.
std::vector<Group> GroupRuns(const std::vector<RunData>& runs, bool multi_agent);

// The task names in the groups' episodes, sorted.
std::vector<std::string> Tasks(const std::vector<Group>& groups);

// The largest `steps` of the groups' runs.
std::int64_t MaxSteps(const std::vector<Group>& groups);

// One run's series over all its agents: kReturn is the sum of the agents' moving averages (NaN
// until every agent has one), kMistakeRate their mean (the joint mistake rate), the cumulative
// mistakes their sum, the rules their largest. A single-agent run is its one agent.
std::vector<double> RunSeries(const RunData& run, const std::string& task, Quantity quantity,
                              const std::vector<double>& x, int window);

// Mean and standard error over the group's runs (one run per seed) of RunSeries.
Curve GroupCurve(const Group& group, const std::string& task, Quantity quantity,
                 const std::vector<double>& x, int window);

}  // namespace rbs::experiment
