#include "loop/counterfactual.h"

#include <algorithm>

#include "sim/action.h"

namespace rbs::loop {

std::vector<std::string> CounterfactualOptions::Validate() const {
  std::vector<std::string> problems;
  if (horizon < 1 || horizon > 100) {
    problems.push_back("horizon must be in [1, 100], got " + std::to_string(horizon));
  }
  if (max_rollout_steps < 1) {
    problems.push_back("max_rollout_steps must be positive, got " +
                       std::to_string(max_rollout_steps));
  }
  return problems;
}

const char* CounterfactualStatusName(CounterfactualStatus status) {
  switch (status) {
    case CounterfactualStatus::kAvoidable: return "avoidable";
    case CounterfactualStatus::kUnavoidable: return "unavoidable";
    case CounterfactualStatus::kBudget: return "budget";
    case CounterfactualStatus::kNotReproduced: return "not reproduced";
  }
  return "?";
}

namespace {

// Steps `w` by `a`; true when the ego crashed. *ended when the episode ended.
bool StepCrashes(sim::World* w, int a, bool* ended) {
  const sim::StepResult r = w->Step(static_cast<sim::Action>(a));
  *ended = r.terminated || r.truncated;
  return r.crashed;
}

}  // namespace

CounterfactualCause FindCounterfactualCause(const sim::World& start,
                                            const std::vector<int>& actions,
                                            const CounterfactualOptions& options) {
  CounterfactualCause out;
  const int n = static_cast<int>(actions.size());
  if (n == 0) return out;
  // The logged episode, with a snapshot before every step.
  std::vector<sim::World> before;
  before.reserve(actions.size());
  sim::World w = start;
  for (int k = 0; k < n; ++k) {
    before.push_back(w);
    out.valid_actions.push_back(w.ValidActions());
    bool ended = false;
    const bool crashed = StepCrashes(&w, actions[k], &ended);
    if (crashed) {
      out.crash_step = k + 1;
      break;
    }
    if (ended) break;
  }
  if (out.crash_step != n) return out;  // kNotReproduced

  out.first_step = std::max(0, n - options.horizon);
  int budget = options.max_rollout_steps;
  for (int t = n - 1; t >= out.first_step; --t) {
    ++out.steps_examined;
    const std::uint32_t valid = before[t].ValidActions();
    const int remaining = options.horizon - 1;
    for (int b = 0; b < sim::kActionCount; ++b) {
      if (b == actions[t] || !(valid & (1u << b))) continue;
      if (budget <= 0) {
        out.status = CounterfactualStatus::kBudget;
        return out;
      }
      sim::World after_b = before[t];
      bool ended = false;
      --budget;
      ++out.rollout_steps;
      if (StepCrashes(&after_b, b, &ended)) continue;  // no continuation helps
      bool avoided = ended || remaining == 0;
      int held = -1;
      const std::uint32_t valid_next = after_b.ValidActions();
      for (int c = 0; c < sim::kActionCount && !avoided; ++c) {
        if (!(valid_next & (1u << c))) continue;
        sim::World roll = after_b;
        bool crashed = false, roll_ended = false;
        for (int k = 0; k < remaining && !crashed && !roll_ended; ++k) {
          if (budget <= 0) {
            out.status = CounterfactualStatus::kBudget;
            return out;
          }
          --budget;
          ++out.rollout_steps;
          crashed = StepCrashes(&roll, c, &roll_ended);
        }
        if (!crashed) {
          avoided = true;
          held = c;
        }
      }
      if (!avoided) continue;
      out.status = CounterfactualStatus::kAvoidable;
      out.step = t;
      out.action = actions[t];
      out.alternative = b;
      out.continuation = held;
      out.observation.assign(sim::kObservationSize, 0.0);
      before[t].Observation(out.observation);
      return out;
    }
  }
  out.status = CounterfactualStatus::kUnavoidable;
  return out;
}

std::string DescribeCause(const CounterfactualCause& c, int horizon) {
  const auto name = [](int a) {
    return std::string(sim::ActionRuleName(static_cast<sim::Action>(a)));
  };
  const std::string effort = " (" + std::to_string(c.steps_examined) + " steps examined, " +
                             std::to_string(c.rollout_steps) + " simulated)";
  switch (c.status) {
    case CounterfactualStatus::kAvoidable:
      return "step " + std::to_string(c.step) + " (" + name(c.action) + "): " +
             name(c.alternative) +
             (c.continuation >= 0 ? " then " + name(c.continuation) + " held" : "") +
             " avoids the crash for " + std::to_string(horizon) + " steps" + effort;
    case CounterfactualStatus::kUnavoidable:
      return "unavoidable: no other action at steps " + std::to_string(c.first_step) + ".." +
             std::to_string(c.crash_step - 1) + " avoids the crash for " +
             std::to_string(horizon) + " steps" + effort;
    case CounterfactualStatus::kBudget:
      return "undecided: the budget ran out" + effort;
    case CounterfactualStatus::kNotReproduced:
      return "not reproduced: the replay does not crash at the last action";
  }
  return "";
}

}  // namespace rbs::loop
