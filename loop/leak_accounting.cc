#include "loop/leak_accounting.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>

#include "loop/errors.h"
#include "sim/action.h"

namespace rbs::loop {
namespace {

constexpr const char* kNames[kLeakClassCount] = {"fallback-resolvable", "fallback-inevitable",
                                                 "gap", "unavoidable", "undecided"};

std::string ActionName(int a) {
  if (a < 0 || a >= sim::kActionCount) return "action " + std::to_string(a);
  return std::string(sim::ActionRuleName(static_cast<sim::Action>(a)));
}

std::string ActionList(std::uint32_t mask) {
  std::string out;
  for (int a = 0; a < sim::kActionCount; ++a) {
    if (mask >> a & 1u) out += (out.empty() ? "" : ", ") + ActionName(a);
  }
  return out.empty() ? "none" : out;
}

std::string Effort(const CounterfactualCause& c) {
  return " (" + std::to_string(c.steps_examined) + " steps examined, " +
         std::to_string(c.rollout_steps) + " simulated)";
}

std::string Survivor(const CounterfactualCause& c, int horizon, bool forbidden) {
  return ActionName(c.alternative) + (forbidden ? " (forbidden)" : " (allowed)") +
         (c.continuation >= 0 ? " then " + ActionName(c.continuation) + " held" : "") +
         " avoids the crash for " + std::to_string(horizon) + " steps" + Effort(c);
}

}  // namespace

const char* LeakClassName(LeakClass leak_class) { return kNames[static_cast<int>(leak_class)]; }

std::optional<LeakClass> LeakClassFromName(std::string_view name) {
  for (int k = 0; k < kLeakClassCount; ++k) {
    if (name == kNames[k]) return static_cast<LeakClass>(k);
  }
  return std::nullopt;
}

LeakJudgement ClassifyLeak(const sim::World& start, const std::vector<int>& actions,
                           const std::vector<std::vector<double>>& observations,
                           std::shared_ptr<const rulebase::CompiledShield> rules,
                           const CounterfactualOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  LeakJudgement j;
  j.cause = FindCounterfactualCause(start, actions, options);
  const CounterfactualCause& c = j.cause;
  const int n = static_cast<int>(actions.size());
  const int h = options.horizon;
  rulebase::ShieldEvaluator eval(std::move(rules));
  // Judges step t: its valid and forbidden masks; true when every valid action was forbidden.
  const auto judge = [&](int t) {
    j.step = t;
    j.valid = c.valid_actions[static_cast<size_t>(t)];
    j.forbidden = eval.Forbidden(observations[static_cast<size_t>(t)]);
    return (j.valid & ~j.forbidden) == 0;
  };
  if (observations.size() != actions.size()) {
    j.reason = "the incident has " + std::to_string(observations.size()) + " observations for " +
               std::to_string(n) + " actions";
  } else if (c.status == CounterfactualStatus::kNotReproduced) {
    j.reason = "the replay does not crash at the last action";
  } else if (c.status == CounterfactualStatus::kBudget) {
    j.reason = "the search ran out of its budget of " + std::to_string(options.max_rollout_steps) +
               " simulated steps" + Effort(c);
  } else if (c.status == CounterfactualStatus::kAvoidable) {
    const bool all = judge(c.step);
    j.alternative_forbidden = (j.forbidden >> c.alternative & 1u) != 0;
    const std::string head = "step " + std::to_string(c.step) + " (" + ActionName(c.action);
    if (all) {
      j.leak_class = LeakClass::kFallbackResolvable;
      j.reason = head + "): every valid action forbidden (" + ActionList(j.valid) + "); " +
                 Survivor(c, h, true);
    } else if ((j.forbidden >> c.action & 1u) == 0) {
      j.leak_class = LeakClass::kGap;
      j.reason = head + " allowed): " + Survivor(c, h, j.alternative_forbidden);
    } else {
      j.reason = head + "): the rules in force at the crash forbid it there but allow " +
                 ActionList(j.valid & ~j.forbidden) + " (a rule newer than the step)";
    }
  } else {  // kUnavoidable: judged at the crash step
    const bool all = judge(n - 1);
    j.leak_class = all ? LeakClass::kFallbackInevitable : LeakClass::kUnavoidable;
    j.reason = "no other action at steps " + std::to_string(c.first_step) + ".." +
               std::to_string(n - 1) + " avoids the crash for " + std::to_string(h) +
               " steps; at the crash step " +
               (all ? "every valid action was forbidden (" + ActionList(j.valid) + ")"
                    : ActionName(actions.back()) + " was allowed") +
               Effort(c);
  }
  j.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return j;
}

std::string DescribeLeak(const LeakJudgement& j) {
  return std::string(LeakClassName(j.leak_class)) + ": " + j.reason;
}

std::vector<StepForbidden> ForbiddenPerStep(std::shared_ptr<const rulebase::CompiledShield> rules,
                                            const std::vector<std::vector<double>>& observations) {
  const int actions = rules->schema().action_count();
  rulebase::ShieldEvaluator eval(rules);
  rulebase::ShieldResult r;
  std::vector<StepForbidden> out;
  for (const std::vector<double>& obs : observations) {
    eval.Evaluate(obs, /*all_rules=*/true, &r);
    StepForbidden s;
    s.forbidden = r.forbidden;
    s.refused = !r.bad_input.valid();
    s.rules.resize(static_cast<size_t>(actions));
    for (int i : r.fired) {
      const rulebase::Rule& rule = rules->rules()[static_cast<size_t>(i)];
      for (int a : rule.actions) {
        if (s.forbidden >> a & 1u) s.rules[static_cast<size_t>(a)].push_back(rule.name);
      }
    }
    for (auto& names : s.rules) std::sort(names.begin(), names.end());
    out.push_back(std::move(s));
  }
  return out;
}

std::int64_t LeakCounts::total() const {
  std::int64_t t = 0;
  for (std::int64_t k : n) t += k;
  return t;
}

LeakTable BuildLeakTable(const std::vector<LeakRecord>& records, std::int64_t total_steps) {
  LeakTable t;
  t.total_steps = total_steps;
  const std::int64_t from = total_steps - total_steps / 5;
  std::map<std::string, LeakTable::Row> rows;
  for (const LeakRecord& r : records) {
    const int k = static_cast<int>(r.leak_class);
    LeakTable::Row& row = rows[r.task];
    row.task = r.task;
    ++t.all.n[k];
    ++row.all.n[k];
    if (total_steps > 0 && r.train_step >= from) {
      ++t.last_fifth.n[k];
      ++row.last_fifth.n[k];
    }
  }
  for (auto& [task, row] : rows) t.tasks.push_back(std::move(row));
  return t;
}

std::string LeakTableText(const LeakTable& t, double training_seconds) {
  const bool fifth = t.total_steps > 0;
  const auto cell = [fifth](const LeakCounts& all, const LeakCounts& last, int k) {
    const std::int64_t a = k < 0 ? all.total() : all.n[static_cast<size_t>(k)];
    const std::int64_t l = k < 0 ? last.total() : last.n[static_cast<size_t>(k)];
    char buf[48];
    if (fifth) {
      std::snprintf(buf, sizeof buf, "%lld/%lld", static_cast<long long>(a),
                    static_cast<long long>(l));
    } else {
      std::snprintf(buf, sizeof buf, "%lld", static_cast<long long>(a));
    }
    return std::string(buf);
  };
  std::vector<std::string> heads = {"all"};
  std::vector<std::pair<const LeakCounts*, const LeakCounts*>> cols = {{&t.all, &t.last_fifth}};
  for (const LeakTable::Row& r : t.tasks) {
    heads.push_back(r.task.empty() ? "?" : r.task);
    cols.emplace_back(&r.all, &r.last_fifth);
  }
  std::vector<int> width;
  for (size_t c = 0; c < cols.size(); ++c) {
    int w = static_cast<int>(heads[c].size());
    for (int k = -1; k < kLeakClassCount; ++k) {
      w = std::max(w, static_cast<int>(cell(*cols[c].first, *cols[c].second, k).size()));
    }
    width.push_back(w);
  }
  std::string out = std::string("crashes by cause (leak table") +
                    (fifth ? "; whole run/last fifth" : "") + "):\n";
  const auto line = [&](const std::string& label, const std::function<std::string(size_t)>& f) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "  %-21s", label.c_str());
    out += buf;
    for (size_t c = 0; c < cols.size(); ++c) {
      const std::string v = f(c);
      out += std::string(static_cast<size_t>(width[c]) + 2 - v.size(), ' ') + v;
    }
    out += "\n";
  };
  line("class", [&](size_t c) { return heads[c]; });
  for (int k = 0; k <= kLeakClassCount; ++k) {
    const int klass = k == kLeakClassCount ? -1 : k;
    line(klass < 0 ? "total" : kNames[k],
         [&](size_t c) { return cell(*cols[c].first, *cols[c].second, klass); });
  }
  if (t.seconds > 0 || t.simulated_steps > 0) {
    char buf[160];
    if (training_seconds > 0) {
      std::snprintf(buf, sizeof buf,
                    "  classification: %.2f s (%.1f%% of training), %lld simulated steps\n",
                    t.seconds, 100.0 * t.seconds / training_seconds,
                    static_cast<long long>(t.simulated_steps));
    } else {
      std::snprintf(buf, sizeof buf, "  classification: %.2f s, %lld simulated steps\n",
                    t.seconds, static_cast<long long>(t.simulated_steps));
    }
    out += buf;
  }
  return out;
}

std::string LeakTableRunText(const LeakTable& t) {
  std::string out;
  const auto counts = [&out](const std::string& prefix, const LeakCounts& c) {
    for (int k = 0; k < kLeakClassCount; ++k) {
      out += prefix + kNames[k] + " = " + std::to_string(c.n[static_cast<size_t>(k)]) + "\n";
    }
  };
  counts("leak.", t.all);
  counts("leak.last_fifth.", t.last_fifth);
  for (const LeakTable::Row& r : t.tasks) {
    counts("leak.task." + r.task + ".", r.all);
    counts("leak.task." + r.task + ".last_fifth.", r.last_fifth);
  }
  char buf[96];
  std::snprintf(buf, sizeof buf, "leak.seconds = %.3f\nleak.simulated_steps = %lld\n", t.seconds,
                static_cast<long long>(t.simulated_steps));
  return out + buf;
}

LeakAccountant::LeakAccountant(std::string scenario, CounterfactualOptions options,
                               std::function<std::string(int)> task_name)
    : scenario_(std::move(scenario)),
      options_(std::move(options)),
      task_name_(std::move(task_name)) {
  const std::vector<std::string> problems = options_.Validate();
  if (!problems.empty()) throw InputError("leak accounting: " + problems.front());
  std::string error;
  world_ = sim::World::Create(scenario_, std::nullopt, &error);
  if (!world_) throw InputError("leak accounting: scenario '" + scenario_ + "': " + error);
}

const LeakJudgement& LeakAccountant::Classify(
    const rl::Incident& incident, std::shared_ptr<const rulebase::CompiledShield> in_force) {
  sim::World start = *world_;
  start.Reset(incident.episode_seed);
  last_ = ClassifyLeak(start, incident.actions, incident.observations, std::move(in_force),
                       options_);
  seconds_ += last_.ms / 1000.0;
  simulated_steps_ += last_.cause.rollout_steps +
                      static_cast<std::int64_t>(last_.cause.valid_actions.size());
  records_.push_back({.task = task_name_ ? task_name_(incident.task) : "",
                      .train_step = incident.train_step,
                      .leak_class = last_.leak_class});
  return last_;
}

LeakTable LeakAccountant::Table(std::int64_t total_steps) const {
  LeakTable t = BuildLeakTable(records_, total_steps);
  t.seconds = seconds_;
  t.simulated_steps = simulated_steps_;
  return t;
}

}  // namespace rbs::loop
