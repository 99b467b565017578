#include "loop/deadlock_entry.h"

#include <algorithm>
#include <bit>
#include <chrono>
#include <cstdio>
#include <optional>

#include "loop/errors.h"
#include "loop/sim_env.h"
#include "sim/action.h"
#include "sim/observation.h"

namespace rbs::loop {

std::vector<std::string> DeadlockEntryOptions::Validate() const {
  std::vector<std::string> problems;
  if (horizon < 1 || horizon > 100) {
    problems.push_back("horizon must be in [1, 100], got " + std::to_string(horizon));
  }
  if (lookback < 1 || lookback > 100) {
    problems.push_back("lookback must be in [1, 100], got " + std::to_string(lookback));
  }
  if (max_rollout_steps < 1) {
    problems.push_back("max_rollout_steps must be positive, got " +
                       std::to_string(max_rollout_steps));
  }
  return problems;
}

const char* DeadlockEntryStatusName(DeadlockEntryStatus status) {
  switch (status) {
    case DeadlockEntryStatus::kFound:
      return "found";
    case DeadlockEntryStatus::kNone:
      return "none";
    case DeadlockEntryStatus::kNotFallback:
      return "not a fallback crash";
    case DeadlockEntryStatus::kBudget:
      return "budget";
    case DeadlockEntryStatus::kNotReproduced:
      return "not reproduced";
  }
  return "?";
}

namespace {

// The shield's choice for the policy when the continuation's own action is not allowed.
constexpr sim::Action kPreference[] = {sim::Action::kSlower, sim::Action::kIdle,
                                       sim::Action::kFaster, sim::Action::kLaneLeft,
                                       sim::Action::kLaneRight};

std::string EntryActionName(int a) {
  if (a < 0 || a >= sim::kActionCount) return "action " + std::to_string(a);
  return std::string(sim::ActionRuleName(static_cast<sim::Action>(a)));
}

// A world's state as the shield sees it: the valid actions and those the rules allow.
struct Judged {
  std::uint32_t valid = 0, allowed = 0;
  bool deadlock() const { return allowed == 0; }
};

class Judge {
 public:
  explicit Judge(std::shared_ptr<const rulebase::CompiledShield> rules)
      : eval_(std::move(rules)), obs_(sim::kObservationSize) {}
  Judged operator()(const sim::World& w) {
    w.Observation(obs_);
    Judged j;
    j.valid = w.ValidActions();
    j.allowed = j.valid & ~eval_.Forbidden(obs_);
    return j;
  }
  const std::vector<double>& observation() const { return obs_; }

 private:
  rulebase::ShieldEvaluator eval_;
  std::vector<double> obs_;
};

enum class Rollout { kClear, kBlocked, kBudget };

// Plays `steps` continuation steps from `w` (whose state `state` is not a deadlock), holding c
// while allowed. kClear when no step crashes and no reached state is all-forbidden.
Rollout Continue(sim::World w, Judged state, int c, int steps, Judge& judge, int* budget,
                 int* spent) {
  for (int k = 0; k < steps; ++k) {
    int a = -1;
    if (state.allowed >> c & 1u) {
      a = c;
    } else {
      for (sim::Action p : kPreference) {
        if (state.allowed >> static_cast<int>(p) & 1u) {
          a = static_cast<int>(p);
          break;
        }
      }
    }
    if (*budget <= 0) return Rollout::kBudget;
    --*budget;
    ++*spent;
    const sim::StepResult r = w.Step(static_cast<sim::Action>(a));
    if (r.crashed) return Rollout::kBlocked;
    if (r.terminated || r.truncated) return Rollout::kClear;
    state = judge(w);
    if (state.deadlock()) return Rollout::kBlocked;
  }
  return Rollout::kClear;
}

// Tries alternative b at `before` (step t); kClear with *held set when some continuation
// keeps it clear for `horizon` steps.
Rollout TryAlternative(const sim::World& before, int b, int horizon, Judge& judge, int* budget,
                       int* spent, int* held) {
  if (*budget <= 0) return Rollout::kBudget;
  --*budget;
  ++*spent;
  sim::World after = before;
  const sim::StepResult r = after.Step(static_cast<sim::Action>(b));
  *held = -1;
  if (r.crashed) return Rollout::kBlocked;
  if (r.terminated || r.truncated) return Rollout::kClear;
  const Judged state = judge(after);
  if (state.deadlock()) return Rollout::kBlocked;
  if (horizon == 1) return Rollout::kClear;
  for (int c = 0; c < sim::kActionCount; ++c) {
    if (!(state.allowed >> c & 1u)) continue;
    const Rollout k = Continue(after, state, c, horizon - 1, judge, budget, spent);
    if (k == Rollout::kBudget) return k;
    if (k == Rollout::kClear) {
      *held = c;
      return k;
    }
  }
  return Rollout::kBlocked;
}

}  // namespace

namespace {

// The logged episode replayed, with a snapshot and the shield's view before every step; false
// when it does not crash right after the last action.
bool Replay(const sim::World& start, const std::vector<int>& actions, Judge& judge,
            std::vector<sim::World>* before, std::vector<Judged>* judged, int* steps) {
  const int n = static_cast<int>(actions.size());
  before->reserve(actions.size());
  sim::World w = start;
  for (int k = 0; k < n; ++k) {
    before->push_back(w);
    judged->push_back(judge(w));
    ++*steps;
    const sim::StepResult r = w.Step(static_cast<sim::Action>(actions[k]));
    if (r.crashed) return k == n - 1;
    if (r.terminated || r.truncated) return false;
  }
  return false;
}

// The alternatives of step t that survive (bit b), *held the first one's continuation; kBudget
// when the budget ran out.
Rollout Survivors(const sim::World& before, const Judged& here, int a, int horizon, Judge& judge,
                  int* budget, int* spent, std::uint32_t* survivors, int* held) {
  *survivors = 0;
  for (int b = 0; b < sim::kActionCount; ++b) {
    if (b == a || !(here.allowed >> b & 1u)) continue;
    int c = -1;
    const Rollout r = TryAlternative(before, b, horizon, judge, budget, spent, &c);
    if (r == Rollout::kBudget) return r;
    if (r != Rollout::kClear) continue;
    if (*survivors == 0) *held = c;
    *survivors |= 1u << b;
  }
  return Rollout::kClear;
}

}  // namespace

DeadlockEntry FindDeadlockEntry(const sim::World& start, const std::vector<int>& actions,
                                std::shared_ptr<const rulebase::CompiledShield> rules,
                                const DeadlockEntryOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  DeadlockEntry out;
  const auto done = [&]() -> DeadlockEntry {
    out.ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return out;
  };
  const int n = static_cast<int>(actions.size());
  Judge judge(std::move(rules));
  std::vector<sim::World> before;
  std::vector<Judged> judged;
  if (!Replay(start, actions, judge, &before, &judged, &out.replayed_steps)) return done();
  out.crash_step = n - 1;
  if (!judged[n - 1].deadlock()) {
    out.status = DeadlockEntryStatus::kNotFallback;
    return done();
  }
  out.deadlock_from = n - 1;
  while (out.deadlock_from > 0 && judged[out.deadlock_from - 1].deadlock()) --out.deadlock_from;
  out.first_step = std::max(0, out.deadlock_from - options.lookback);
  int budget = options.max_rollout_steps;
  for (int t = out.deadlock_from - 1; t >= out.first_step; --t) {
    const Judged& here = judged[t];
    const int a = actions[t];
    if (here.deadlock() || !(here.allowed >> a & 1u)) continue;
    ++out.steps_examined;
    std::uint32_t survivors = 0;
    int held = -1;
    if (Survivors(before[t], here, a, options.horizon, judge, &budget, &out.rollout_steps,
                  &survivors, &held) == Rollout::kBudget) {
      out.status = DeadlockEntryStatus::kBudget;
      return done();
    }
    if (survivors == 0) continue;
    out.status = DeadlockEntryStatus::kFound;
    out.step = t;
    out.action = a;
    out.survivors = survivors;
    out.alternative = std::countr_zero(survivors);
    out.continuation = held;
    out.forbidden = here.valid & ~here.allowed;
    judge(before[t]);
    out.observation = judge.observation();
    return done();
  }
  out.status = DeadlockEntryStatus::kNone;
  return done();
}

std::string DescribeDeadlockEntry(const DeadlockEntry& e, int horizon) {
  const std::string effort = " (" + std::to_string(e.steps_examined) + " steps examined, " +
                             std::to_string(e.rollout_steps) + " simulated)";
  const std::string run = "deadlock from step " + std::to_string(e.deadlock_from) +
                          ", crash after step " + std::to_string(e.crash_step);
  switch (e.status) {
    case DeadlockEntryStatus::kFound: {
      std::string others;
      for (int b = 0; b < sim::kActionCount; ++b) {
        if (b != e.alternative && (e.survivors >> b & 1u)) others += ", " + EntryActionName(b);
      }
      return "entered at step " + std::to_string(e.step) + " (" + EntryActionName(e.action) +
             "): " + EntryActionName(e.alternative) +
             (e.continuation >= 0 ? " then " + EntryActionName(e.continuation) + " held" : "") +
             " avoids the crash and every all-forbidden state for " + std::to_string(horizon) +
             " steps" + (others.empty() ? "" : " (also" + others.substr(1) + ")") + "; " + run +
             effort;
    }
    case DeadlockEntryStatus::kNone:
      if (e.deadlock_from == 0) {
        return "no entry: every valid action was forbidden from the first step on; " + run;
      }
      return "no entry: no allowed alternative at steps " + std::to_string(e.first_step) + ".." +
             std::to_string(e.deadlock_from - 1) +
             " avoids the crash and every all-forbidden state for " + std::to_string(horizon) +
             " steps; " + run + effort;
    case DeadlockEntryStatus::kNotFallback:
      return "not a fallback crash: the rules allowed an action at the crash step";
    case DeadlockEntryStatus::kBudget:
      return "undecided: the budget ran out; " + run + effort;
    case DeadlockEntryStatus::kNotReproduced:
      return "not reproduced: the replay does not crash at the last action";
  }
  return "";
}

void DeadlockEntryStats::Add(const DeadlockEntry& e) {
  seconds += e.ms / 1000.0;
  simulated_steps += e.rollout_steps + e.replayed_steps;
  if (e.status == DeadlockEntryStatus::kNotFallback) return;
  if (e.status == DeadlockEntryStatus::kNotReproduced) {
    ++not_reproduced;
    return;
  }
  ++fallback_crashes;
  if (e.status == DeadlockEntryStatus::kFound) ++found;
  if (e.status == DeadlockEntryStatus::kNone) ++none;
  if (e.status == DeadlockEntryStatus::kBudget) ++budget;
}

std::string DeadlockEntryStatsText(const DeadlockEntryStats& s, double training_seconds) {
  char buf[320];
  const int used = std::snprintf(
      buf, sizeof buf,
      "deadlock entry: %d fallback crashes, %d entries found, %d none, %d undecided; %d rules "
      "submitted for an entry step; %.2f s",
      s.fallback_crashes, s.found, s.none, s.budget, s.rules_submitted, s.seconds);
  std::string out(buf, static_cast<size_t>(std::max(0, used)));
  if (training_seconds > 0) {
    std::snprintf(buf, sizeof buf, " (%.1f%% of training)", 100.0 * s.seconds / training_seconds);
    out += buf;
  }
  std::snprintf(buf, sizeof buf, ", %lld simulated steps\n",
                static_cast<long long>(s.simulated_steps));
  return out + buf;
}

EpisodeStart ScenarioStart(const std::string& scenario) {
  std::string error;
  std::optional<sim::World> w = sim::World::Create(scenario, std::nullopt, &error);
  if (!w) throw InputError("scenario '" + scenario + "': " + error);
  return [world = *w](const rl::Incident& incident) {
    sim::World start = world;
    start.Reset(incident.episode_seed);
    return start;
  };
}

DeadlockEntrySearch::DeadlockEntrySearch(EpisodeStart start, DeadlockEntryOptions options)
    : start_(std::move(start)), options_(std::move(options)) {
  const std::vector<std::string> problems = options_.Validate();
  if (!problems.empty()) throw InputError("deadlock entry: " + problems.front());
}

const DeadlockEntry& DeadlockEntrySearch::Find(const rl::Incident& incident,
                                               const std::vector<rulebase::Rule>& active) {
  std::vector<std::string> names;
  names.reserve(active.size());
  for (const rulebase::Rule& r : active) names.push_back(r.name);
  if (compiled_ == nullptr || names != compiled_names_) {
    compiled_ = rulebase::CompiledShield::Compile(HighwaySchema(), active);
    compiled_names_ = std::move(names);
  }
  last_ = FindDeadlockEntry(start_(incident), incident.actions, compiled_, options_);
  stats_.Add(last_);
  return last_;
}

}  // namespace rbs::loop
