#pragma once
// The deadlock-entry root cause of a fallback crash (issue 22, part 4). A fallback crash is
// one where the rules forbade every valid action at the crash step, so the deadlock fallback
// chose the last action: the mistake was earlier, driving on into a state where everything is
// forbidden. This search re-simulates the episode and walks back from the crash over the
// all-forbidden steps just before it and then over the steps that entered them, and finds the
// latest step t from which another action b avoids both the crash and every all-forbidden
// state for the next H policy steps. (o_t, a_t) is the mistake an analyst submits a rule for
// (loop/library_mae.h, loop/synth_mae.h); b is what that rule must leave allowed.
//
//   sim::World world = ...;  world.Reset(incident.episode_seed);     // or a scene's world
//   DeadlockEntry e = FindDeadlockEntry(world, incident.actions, shield_in_force, {});
//   if (e.status == DeadlockEntryStatus::kFound) { /* e.step, e.action, e.survivors */ }
//
// Definitions, all judged with the compiled rule set given (the one in force at the crash):
//   all-forbidden   every task-valid action is forbidden (a refused observation counts: the
//                   shield answers AllForbidden() there, as in training)
//   deadlock run    the all-forbidden steps ending at the crash step: [deadlock_from, n - 1]
//   candidates      t = deadlock_from - 1 down to deadlock_from - lookback (at least 0),
//                   latest first; a candidate that is all-forbidden itself, or where the rules
//                   forbid a_t while allowing another action (a rule newer than that step), is
//                   passed over (no rule on (o_t, a_t) would change what the shield did there)
//   alternative     a valid action b != a_t that the rules allow at t
//   continuation    after b, for H - 1 steps: action c while the rules allow it (c valid),
//                   else the first allowed valid action of slower, idle, faster, lane_left,
//                   lane_right (the shield choosing for the policy); every c the rules
//                   allow in the state after b is tried, in action order
//   survives        none of the H steps crashes and none of the states they reach (t + 1 ..
//                   t + H) is all-forbidden; an episode that ends first without a crash counts
// The budget caps the simulated policy steps of all rollouts (the logged replay is not
// counted); when it runs out before an answer the status is kBudget. Deterministic.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "rl/shield.h"
#include "rulebase/compiled.h"
#include "rulebase/expr.h"
#include "sim/world.h"

namespace rbs::loop {

struct DeadlockEntryOptions {
  int horizon = 5;               // H >= 1: policy steps an alternative must stay clear
  int lookback = 5;              // >= 1: steps before the deadlock run that are candidates
  int max_rollout_steps = 2000;  // budget: simulated policy steps over all rollouts
  // Validate(): one line per problem, empty when valid.
  std::vector<std::string> Validate() const;
};

enum class DeadlockEntryStatus {
  kFound,          // step/action/survivors are set
  kNone,           // no candidate has a surviving alternative (or there is no candidate)
  kNotFallback,    // the crash step was not all-forbidden: not a fallback crash
  kBudget,         // the budget ran out before an answer
  kNotReproduced,  // the replay of the logged actions did not crash at the last action
};

// "found", "none", "not a fallback crash", "budget", "not reproduced".
const char* DeadlockEntryStatusName(DeadlockEntryStatus status);

struct DeadlockEntry {
  DeadlockEntryStatus status = DeadlockEntryStatus::kNotReproduced;
  int step = -1;                    // t, an index into the actions
  int action = -1;                  // a_t, the logged action
  std::uint32_t survivors = 0;      // bit b: alternative b survives at t
  int alternative = -1;             // the first survivor (lowest action index)
  int continuation = -1;            // the c that kept it clear (-1 when H == 1 or it ended first)
  std::uint32_t forbidden = 0;      // what the rules forbade at t
  int crash_step = -1;              // index of the last action (the crash followed it)
  int deadlock_from = -1;           // the first step of the deadlock run
  int first_step = -1;              // the earliest candidate step
  std::vector<double> observation;  // o_t
  int steps_examined = 0;           // candidate steps tried (latest first)
  int rollout_steps = 0;            // simulated policy steps spent (the budget's unit)
  int replayed_steps = 0;           // policy steps of the logged replay
  double ms = 0;                    // wall time of the search
};

// `start` is the world in the episode's initial state; `actions` the ego's actions, the last
// followed by the crash; `rules` the compiled rule set in force. Precondition:
// options.Validate() is empty and `rules` is over the highway observation schema.
DeadlockEntry FindDeadlockEntry(const sim::World& start, const std::vector<int>& actions,
                                std::shared_ptr<const rulebase::CompiledShield> rules,
                                const DeadlockEntryOptions& options);

// One line: "entered at step 7 (idle): slower then slower held avoids the crash and every
// all-forbidden state for 5 steps; deadlock from step 8, crash after step 9 (3 steps
// examined, 61 simulated)", or the none / not a fallback crash / budget / not reproduced form.
std::string DescribeDeadlockEntry(const DeadlockEntry& entry, int horizon);

// Totals of the searches an analyst ran during training (its cost, printed with the summary).
struct DeadlockEntryStats {
  int fallback_crashes = 0;  // incidents whose crash step was all-forbidden
  int found = 0, none = 0, budget = 0, not_reproduced = 0;
  int rules_submitted = 0;  // rules the analyst submitted for an entry step
  double seconds = 0;
  std::int64_t simulated_steps = 0;  // rollouts and replays
  void Add(const DeadlockEntry& entry);
};

// One line for the summary: "deadlock entry: 40 fallback crashes, 31 entries found, 9 none;
// 12 rules submitted; 0.31 s (1.2% of training), 9120 simulated steps".
std::string DeadlockEntryStatsText(const DeadlockEntryStats& stats, double training_seconds);

// Where an incident's episode starts: its world before the first action.
using EpisodeStart = std::function<sim::World(const rl::Incident&)>;
// The scenario's world (the --env name) reset with the incident's episode seed. Throws
// InputError for an unknown scenario.
EpisodeStart ScenarioStart(const std::string& scenario);

// The search as an analyst runs it on every incident: the episode is replayed from `start`
// and judged by the analyst's active rules (compiled once per set).
class DeadlockEntrySearch {
 public:
  // Throws InputError for invalid options.
  DeadlockEntrySearch(EpisodeStart start, DeadlockEntryOptions options);

  // The entry of `incident` under `active` (the rules in force); recorded in stats().
  const DeadlockEntry& Find(const rl::Incident& incident,
                            const std::vector<rulebase::Rule>& active);

  const DeadlockEntryOptions& options() const { return options_; }
  DeadlockEntryStats& stats() { return stats_; }
  const DeadlockEntryStats& stats() const { return stats_; }

 private:
  EpisodeStart start_;
  DeadlockEntryOptions options_;
  std::vector<std::string> compiled_names_;  // the rules `compiled_` was built from
  std::shared_ptr<const rulebase::CompiledShield> compiled_;
  DeadlockEntry last_;
  DeadlockEntryStats stats_;
};

}  // namespace rbs::loop
