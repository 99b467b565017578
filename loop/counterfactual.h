#pragma once
// Root cause by counterfactual replay (issue 16): re-simulate an episode that ended in a crash
// and find the latest step t at which another valid action avoids the crash for the next H
// policy steps under some continuation. (o_t, a_t) is then the mistake; when no step of the
// window has such an alternative the crash was unavoidable (within H and the continuations).
//
//   sim::World world = IncidentWorld(record);
//   world.Reset(record.seed);                      // or a scene's world, as loaded
//   CounterfactualCause c = FindCounterfactualCause(world, record.actions, {.horizon = 5});
//   if (c.status == CounterfactualStatus::kAvoidable) { /* c.step, c.action, c.alternative */ }
//
// Search: the logged actions are replayed once, keeping a snapshot (a World copy) before every
// step. Only steps t with the crash within H steps of t are candidates (t >= n - H for n
// actions: at an earlier step a_t itself kept the ego safe for H steps). From the latest
// candidate back, every valid action b != a_t is tried at t, followed by a continuation: each
// valid action held for the remaining H - 1 steps, in action order. A rollout succeeds when the
// ego does not crash within the H steps from t (or the episode ends first without a crash).
// The budget caps the simulated policy steps of all rollouts together; when it runs out before
// an answer the status is kBudget (neither a mistake nor unavoidable). Deterministic: the same
// world, actions and options give the same answer.
#include <cstdint>
#include <string>
#include <vector>

#include "sim/world.h"

namespace rbs::loop {

struct CounterfactualOptions {
  int horizon = 5;                // H >= 1: policy steps the alternative must stay safe
  int max_rollout_steps = 2000;   // budget: simulated policy steps over all rollouts
  // Validate(): one line per problem, empty when valid.
  std::vector<std::string> Validate() const;
};

enum class CounterfactualStatus {
  kAvoidable,      // step/action/alternative/continuation are set
  kUnavoidable,    // no alternative at any step of the window avoids the crash
  kBudget,         // the budget ran out before an answer
  kNotReproduced,  // the replay of the logged actions did not crash at the last action
};

// "avoidable", "unavoidable", "budget", "not reproduced".
const char* CounterfactualStatusName(CounterfactualStatus status);

struct CounterfactualCause {
  CounterfactualStatus status = CounterfactualStatus::kNotReproduced;
  int step = -1;          // t, an index into the actions
  int action = -1;        // a_t, the logged action
  int alternative = -1;   // b, the action at t that avoids the crash
  int continuation = -1;  // the action held after b (-1 when H == 1 or the episode ended)
  int crash_step = -1;    // 1-based policy step of the replayed crash
  int first_step = -1;    // the earliest step of the window (n - H, at least 0)
  std::vector<double> observation;  // the world's observation before step t
  // The valid-action mask (bit a: action a) before each replayed step, the crash step's last.
  std::vector<std::uint32_t> valid_actions;
  int steps_examined = 0;  // candidate steps tried (latest first)
  int rollout_steps = 0;   // simulated policy steps spent (the budget's unit)
};

// `start` is the world in the episode's initial state (after Reset(seed), or a loaded scene);
// `actions` are the ego's actions (schema indices), the last one followed by the crash.
// Precondition: options.Validate() is empty.
CounterfactualCause FindCounterfactualCause(const sim::World& start,
                                            const std::vector<int>& actions,
                                            const CounterfactualOptions& options);

// One line: "step 37 (idle): lane_right then slower avoids the crash for 5 steps (12 steps
// examined, 140 simulated)", or the unavoidable / budget / not reproduced form.
std::string DescribeCause(const CounterfactualCause& cause, int horizon);

}  // namespace rbs::loop
