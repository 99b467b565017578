#pragma once
// One training run as `rbs train` and `rbs demo` do it: environments, optional rule shield and
// mistake analyst, the PPO trainer, a live progress line, per-episode CSV, run metadata, the
// final policy, and a summary.
//
// Files written into `out` (created if missing):
//   episodes.csv  one row per episode (rl/episode_log.h's columns)
//   progress.csv  one row per PPO iteration: step, episodes, crash rate and mean return over
//                 the last 50 episodes, active rules, accepted and rejected rules, steps/s
//   config.txt    the effective PPO config (loadable with --config)
//   run.txt       command, versions, algorithm, environment, seed, timings and the summary
//   policy.bin    the final policy (rbs eval --policy)
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace rbs::cli {

struct TrainOptions {
  std::string algo = "ppo";        // ppo | ppo-rs
  std::string env = "multi_task";  // multi_task | <task> | cartpole
  std::int64_t steps = 100000;     // >= one batch
  std::uint64_t seed = 1;
  int envs = 4;                    // vectorized environments
  std::string db;                  // rule database (ppo-rs); "" = <out>/rbs.db
  std::string mae = "library";     // library | human | none (ppo-rs)
  std::string out = "runs/latest";
  std::string config_file;         // "key = value" PPO settings on top of the defaults
  std::string rules_file;          // ppo-rs: a .rules file loaded into the base before training
  std::string library_file;        // ppo-rs --mae library: the expert library (.rules)
  std::string review = "force";    // --mae library, verdict review: force | skip (library_mae.h)
  unsigned verify_timeout_ms = 10000;  // Z3's soft timeout per solver call (unknown -> review)
  bool quiet = false;              // no progress line and no summary table
  std::string command_line;        // for run.txt
  // Several agents, each in its own thread with its own networks and environments; agent k
  // trains with seed `seed + k` into <out>/agent-<k>/. ppo-rs: `shield_mode` "shared" (one rule
  // base for all: <out>/rbs.db or --db, one in-memory rule set swapped atomically) or
  // "individual" (agent k's own <out>/agent-<k>/rbs.db).
  int agents = 1;
  std::string shield_mode = "shared";
};

struct TrainSummary {
  std::string algo, env;
  std::uint64_t seed = 0;
  std::int64_t steps = 0, episodes = 0, catastrophes = 0;
  double seconds = 0, steps_per_second = 0;
  // Shares of wall time (0..1).
  double env_share = 0, policy_share = 0, shield_share = 0, mae_share = 0, update_share = 0;
  int first_fifth_episodes = 0, last_fifth_episodes = 0;
  double first_fifth_crash_rate = 0, last_fifth_crash_rate = 0;
  double first_fifth_return = 0, last_fifth_return = 0, mean_return = 0;
  double last100_return = 0;  // mean return of the last 100 episodes (CleanRL's figure)
  int active_rules = 0, rules_accepted = 0, rules_forced = 0, rules_rejected = 0;
  int incidents = 0, incidents_unexplained = 0;
  std::map<std::string, int> accepted_by_class, rejected_by_class;
  std::int64_t shield_interventions = 0, shield_fallbacks = 0;
  std::vector<std::pair<std::string, std::int64_t>> block_counts;  // rule -> times it fired
  std::string out_dir, db_path, audit_path;
  bool mae_log = false;  // <out>/mae.log was written (library analyst); audit_path "" when no
                         // audit was written
  std::vector<std::string> notes;   // plain statements about what was (not) done
};

// The expert rule library: `flag` when non-empty, else ./examples/rules/highway.rules, else
// examples/rules/highway.rules in a parent directory of the binary. "" when not found.
std::string FindLibrary(const std::string& flag);

// Runs the training. Bad options throw UsageError (nothing written); I/O failures throw
// std::runtime_error.
TrainSummary RunTraining(const TrainOptions& options);

// The summary table printed by `rbs train` (stdout).
std::string FormatSummary(const TrainSummary& summary);

// Several agents (options.agents > 1): one summary per agent, in agent order.
struct MultiSummary {
  std::string mode;               // none (ppo) | shared | individual
  double seconds = 0;
  std::vector<TrainSummary> agents;
  int rules_in_shared_base = 0;   // shared mode: rules active at the end
};
MultiSummary RunMultiAgentTraining(const TrainOptions& options);

// The table printed by `rbs train --agents K`: one row per agent and the totals (cumulative
// catastrophes, sum of mean returns), as in the paper's figure 6.
std::string FormatMultiSummary(const MultiSummary& summary);

}  // namespace rbs::cli
