#pragma once
// Leak accounting (issue 22, part 1): where the crashes of a shielded run come from. Every
// crash is classified with the counterfactual search of loop/counterfactual.h (the one `rbs
// incident explain` and the synth analyst use) and the forbidden-action masks of the rule set
// that was in force when the crash happened:
//
//   class                 the step judged t                       meaning
//   fallback-resolvable   the counterfactual's step (latest step   every valid action was
//                         of the window where another action b     forbidden at t (the fallback
//                         avoids the crash for H steps)            chose a_t) and b survives: b
//                                                                  is forbidden, so a rule fires
//                                                                  too early or too late
//   gap                   the counterfactual's step                a_t was allowed at t and b
//                                                                  survives: a rule is missing
//   fallback-inevitable   the crash step (the last action)         no step of the window has a
//                                                                  surviving action, and every
//                                                                  valid action was forbidden
//   unavoidable           the crash step                           no surviving action, a_t was
//                                                                  allowed
//   undecided             -                                        the search ran out of budget,
//                                                                  the replay did not crash, or
//                                                                  the rules in force at the
//                                                                  crash forbid a_t at t but not
//                                                                  every valid action (a rule
//                                                                  newer than step t)
//
// "Valid" is the task's valid-action mask of the replayed world; an observation the shield
// refuses (a feature outside the schema's domain) counts as every action forbidden, as in
// training. The search is the one of FindCounterfactualCause: the window is the last H steps,
// the alternative b at t is followed by each valid action held for H - 1 steps, the budget caps
// the simulated steps. The survivor's own status is recorded (alternative_forbidden).
//
//   LeakAccountant leaks("multi_task", {.horizon = 5, .max_rollout_steps = 2000}, task_name);
//   const LeakJudgement& j = leaks.Classify(incident, shield_in_force);   // on every crash
//   LeakTable table = BuildLeakTable(leaks.records(), total_steps);        // at the end
//   std::fputs(LeakTableText(table).c_str(), stdout);
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "loop/counterfactual.h"
#include "rl/shield.h"
#include "rulebase/compiled.h"
#include "sim/world.h"

namespace rbs::loop {

enum class LeakClass { kFallbackResolvable, kFallbackInevitable, kGap, kUnavoidable, kUndecided };
inline constexpr int kLeakClassCount = 5;

// "fallback-resolvable", "fallback-inevitable", "gap", "unavoidable", "undecided".
const char* LeakClassName(LeakClass leak_class);
// The class LeakClassName spells `name`; nullopt for any other text.
std::optional<LeakClass> LeakClassFromName(std::string_view name);

struct LeakJudgement {
  LeakClass leak_class = LeakClass::kUndecided;
  int step = -1;                   // the step judged (index into the actions); -1: undecided
  std::uint32_t valid = 0;         // task-valid actions at `step`
  std::uint32_t forbidden = 0;     // actions the rules forbid at `step` (every bit they set)
  bool alternative_forbidden = false;  // avoidable: the surviving action b is forbidden at t
  CounterfactualCause cause;       // the search's answer
  std::string reason;              // one line: why this class
  double ms = 0;                   // wall time of the classification
};

// Classifies one crash. `start` is the episode's initial world (after Reset(seed), or a scene);
// `actions` the ego's actions, the last followed by the crash; `observations` the observation
// before each action (the shield's input); `rules` the compiled rule set in force at the crash.
// Precondition: options.Validate() is empty.
LeakJudgement ClassifyLeak(const sim::World& start, const std::vector<int>& actions,
                           const std::vector<std::vector<double>>& observations,
                           std::shared_ptr<const rulebase::CompiledShield> rules,
                           const CounterfactualOptions& options);

// One line, the class and its reason: "gap: step 12 (idle allowed): lane_right (allowed) then
// slower held avoids the crash for 5 steps (3 steps examined, 41 simulated)".
std::string DescribeLeak(const LeakJudgement& judgement);

// What the rules forbid in one observation, and which rules forbade each action.
struct StepForbidden {
  std::uint32_t forbidden = 0;     // bit a: action a forbidden
  bool refused = false;            // the shield refused the observation (every action forbidden)
  std::vector<std::vector<std::string>> rules;  // per action: the rules that forbid it, sorted
};
std::vector<StepForbidden> ForbiddenPerStep(std::shared_ptr<const rulebase::CompiledShield> rules,
                                            const std::vector<std::vector<double>>& observations);

// Counts per class.
struct LeakCounts {
  std::array<std::int64_t, kLeakClassCount> n{};
  std::int64_t total() const;
  std::int64_t operator[](LeakClass c) const { return n[static_cast<int>(c)]; }
};

// One classified crash of a run.
struct LeakRecord {
  std::string task;
  std::int64_t train_step = -1;    // -1: unknown (counted in `all` only)
  LeakClass leak_class = LeakClass::kUndecided;
};

// The leak table of a run: counts for the whole run and for its last fifth (crashes at trainer
// step >= total - total / 5, the window of the summary's last-fifth crash rate), per task.
struct LeakTable {
  struct Row {
    std::string task;
    LeakCounts all, last_fifth;
  };
  LeakCounts all, last_fifth;
  std::vector<Row> tasks;          // by task name
  std::int64_t total_steps = 0;    // 0: unknown (no last fifth)
  double seconds = 0;              // time spent classifying
  std::int64_t simulated_steps = 0;  // policy steps the searches simulated (replays included)
};
LeakTable BuildLeakTable(const std::vector<LeakRecord>& records, std::int64_t total_steps);

// The table for a terminal: a row per class (and the total), a column for all tasks and one
// per task, each cell "whole run/last fifth"; then the classification's cost, with its share of
// `training_seconds` when that is positive.
std::string LeakTableText(const LeakTable& table, double training_seconds = 0);
// run.txt lines: leak.<class> = N, leak.last_fifth.<class> = N, leak.task.<task>.<class> = N,
// leak.task.<task>.last_fifth.<class> = N, leak.seconds, leak.simulated_steps.
std::string LeakTableRunText(const LeakTable& table);

// Classifies the crashes of one agent as they happen (RuleShield::OnIncident).
class LeakAccountant {
 public:
  // `scenario`: the --env name that replays an episode from its seed (a task or multi_task).
  // Throws InputError for an unknown scenario or invalid options.
  LeakAccountant(std::string scenario, CounterfactualOptions options,
                 std::function<std::string(int)> task_name);

  // Replays the incident and classifies it against `in_force`; records it.
  const LeakJudgement& Classify(const rl::Incident& incident,
                                std::shared_ptr<const rulebase::CompiledShield> in_force);

  const std::vector<LeakRecord>& records() const { return records_; }
  const CounterfactualOptions& options() const { return options_; }
  const std::string& scenario() const { return scenario_; }
  double seconds() const { return seconds_; }
  std::int64_t simulated_steps() const { return simulated_steps_; }
  // The table of the records so far.
  LeakTable Table(std::int64_t total_steps) const;

 private:
  std::string scenario_;
  CounterfactualOptions options_;
  std::function<std::string(int)> task_name_;
  std::optional<sim::World> world_;  // the scenario's world, reset per incident
  std::vector<LeakRecord> records_;
  LeakJudgement last_;
  double seconds_ = 0;
  std::int64_t simulated_steps_ = 0;
};

}  // namespace rbs::loop
