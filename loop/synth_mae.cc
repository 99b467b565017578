#include "loop/synth_mae.h"

#include <chrono>
#include <filesystem>

#include "audit/store_bridge.h"
#include "loop/errors.h"
#include "loop/incident_leaks.h"
#include "loop/incident_replay.h"
#include "loop/sim_env.h"
#include "loop/training_session.h"
#include "loop/training_store.h"
#include "json/json.h"
#include "rulebase/compiled.h"
#include "sim/action.h"

namespace rbs::loop {

namespace {

double MsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

std::string ActionName(int a) {
  return std::string(sim::ActionRuleName(static_cast<sim::Action>(a)));
}

// True when the compiled `active` rules forbid `action` in `obs`.
bool Forbids(const rulebase::Schema& schema, const std::vector<rulebase::Rule>& active,
             const std::vector<double>& obs, int action) {
  if (active.empty()) return false;
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(schema, active));
  return (eval.Forbidden(obs) & (1u << action)) != 0;
}

// The synthesis target of an avoidable cause: o_t, a_t and the earlier states of the window
// with the same action.
audit::SynthesisTarget TargetOf(const CounterfactualCause& c,
                                const std::vector<std::vector<double>>& observations,
                                const std::vector<int>& actions) {
  audit::SynthesisTarget t;
  t.observation = static_cast<size_t>(c.step) < observations.size() ? observations[c.step]
                                                                     : c.observation;
  t.action = c.action;
  for (int s = c.first_step; s < c.step; ++s) {
    if (actions[s] == c.action && static_cast<size_t>(s) < observations.size()) {
      t.same_class.push_back(observations[s]);
    }
  }
  return t;
}

std::string IncidentText(const std::string& task, const CounterfactualCause& c, int n) {
  return (task.empty() ? "" : task + ", ") + "step " + std::to_string(c.step) + " of " +
         std::to_string(n) + ": " + ActionName(c.alternative) + " instead avoids the crash";
}

}  // namespace

SynthMae::SynthMae(const rulebase::Schema& schema, std::string scenario, std::string run_id,
                   SynthMaeOptions options, std::function<std::string(int)> task_name)
    : schema_(schema),
      scenario_(std::move(scenario)),
      run_id_(std::move(run_id)),
      options_(std::move(options)),
      task_name_(std::move(task_name)) {
  const std::vector<std::string> problems = options_.counterfactual.Validate();
  if (!problems.empty()) throw InputError("--mae synth: " + problems.front());
  start_ = ScenarioStart(scenario_);  // names a bad scenario now, not at the first incident
  solver::SupervisorOptions supervisor;
  supervisor.watchdog_ms = std::max(30'000u, 3 * options_.verifier.timeout_ms);
  checker_ = std::make_unique<solver::SupervisedVerifier>(schema, options_.verifier, supervisor);
  SetEpisodeStart(start_);
  if (!options_.library_path.empty()) {
    std::string error;
    library_analyst_ = audit::LibraryAnalyst::Load(schema, options_.library_path, &error);
    if (!library_analyst_) {
      throw InputError("rule library: " + error);  // error names the file
    }
    library_ = std::make_unique<LibraryMae>(schema, options_.library_path, run_id_,
                                            options_.review, task_name_, options_.verifier);
  }
}

SynthMae::~SynthMae() {
  library_.reset();
  char line[768];
  std::snprintf(line, sizeof line,
                "analyst totals: %d incidents, %d explained by the library, %d avoidable, %d "
                "unavoidable, %d undecided (budget), %d not reproduced; %d rules synthesized, %d "
                "without a rule, %d already forbidden (fallback), %d waited for evidence, %d "
                "dropped, %zu still waiting, %d over the rule budget; %d fallback crashes at "
                "their deadlock entry (%d by the library); ms: counterfactual %.0f, deadlock "
                "entry %.0f, synthesis %.0f, verifier %.0f\n",
                stats_.incidents, stats_.library_explained, stats_.avoidable, stats_.unavoidable,
                stats_.undecided, stats_.not_reproduced, stats_.synthesized, stats_.no_rule,
                stats_.already_forbidden, stats_.deferred, stats_.dropped, pending_.size(),
                stats_.over_budget, stats_.entries, stats_.library_entries,
                stats_.counterfactual_ms, entry_ ? 1000 * entry_->stats().seconds : 0.0,
                stats_.synthesis_ms, stats_.verify_ms);
  Log(line);
  if (log_ != nullptr) std::fclose(log_);
}

void SynthMae::SetEpisodeStart(EpisodeStart start) {
  start_ = std::move(start);
  if (!options_.deadlock_entry) return;
  entry_ = std::make_unique<DeadlockEntrySearch>(
      start_, DeadlockEntryOptions{.horizon = options_.counterfactual.horizon,
                                   .lookback = options_.counterfactual.horizon,
                                   .max_rollout_steps = options_.counterfactual.max_rollout_steps});
}

void SynthMae::SetStore(TrainingStore* store) {
  store_ = store;
  if (library_) library_->SetStore(store, scenario_);
}

bool SynthMae::OpenLog(const std::string& path) {
  if (log_ != nullptr) std::fclose(log_);
  log_ = std::fopen(path.c_str(), "w");
  if (library_ && log_ != nullptr) library_->UseLog(log_);
  return log_ != nullptr;
}

void SynthMae::Log(const std::string& line) {
  if (log_ == nullptr) return;
  std::fputs(line.c_str(), log_);
  std::fflush(log_);
}

AnalysisOutcome SynthMae::Analyze(const rl::Incident& incident,
                                  const std::vector<rulebase::Rule>& active,
                                  const SafeTransitionLog& safe) {
  ++stats_.incidents;
  if (entry_) {
    const DeadlockEntry& e = entry_->Find(incident, active);
    if (e.status == DeadlockEntryStatus::kFound) return AnalyzeEntry(incident, e, active, safe);
    if (e.status != DeadlockEntryStatus::kNotFallback) {
      Log("  deadlock entry of incident " + std::to_string(stats_.incidents) + ": " +
          DescribeDeadlockEntry(e, entry_->options().horizon) + "\n");
    }
  }
  if (library_analyst_ && incident.observations.size() == incident.actions.size() &&
      library_analyst_->Analyze({incident.observations, incident.actions}).explained) {
    ++stats_.library_explained;
    AnalysisOutcome out = library_->Analyze(incident, active, safe);
    // The library may have added rules: the synthesizer's checker resyncs on its next call.
    return out;
  }
  return Synthesize(incident, active, safe);
}

AnalysisOutcome SynthMae::Synthesize(const rl::Incident& incident,
                                     const std::vector<rulebase::Rule>& active,
                                     const SafeTransitionLog& safe) {
  AnalysisOutcome out;
  const auto start = std::chrono::steady_clock::now();
  const std::string task = task_name_ ? task_name_(incident.task) : "";
  const int n = static_cast<int>(incident.actions.size());
  std::string head = "incident " + std::to_string(stats_.incidents) + " task " + task +
                     " seed " + std::to_string(incident.episode_seed) + " steps " +
                     std::to_string(n) + ": ";

  const CounterfactualCause cause =
      FindCounterfactualCause(start_(incident), incident.actions, options_.counterfactual);
  stats_.counterfactual_ms += MsSince(start);
  const std::string described = DescribeCause(cause, options_.counterfactual.horizon);
  auto record_incident = [&](int step, const std::string& klass) -> std::int64_t {
    if (store_ == nullptr) return stats_.incidents;
    return store_->AddIncident(incident, scenario_, task, step, klass);
  };
  if (cause.status != CounterfactualStatus::kAvoidable) {
    if (cause.status == CounterfactualStatus::kUnavoidable) ++stats_.unavoidable;
    if (cause.status == CounterfactualStatus::kBudget) ++stats_.undecided;
    if (cause.status == CounterfactualStatus::kNotReproduced) ++stats_.not_reproduced;
    const std::int64_t id = record_incident(-1, "");
    if (store_ != nullptr) {
      store_->Decision(cause.status == CounterfactualStatus::kUnavoidable
                           ? "incident_unavoidable"
                           : "incident_unexplained",
                       "{\"incident\": " + std::to_string(id) + ", \"author\": \"synth\", " +
                           "\"cause\": " + json::Quote(described) + "}");
    }
    Log(head + described + "\n");
    return out;
  }
  ++stats_.avoidable;
  out.explained = true;
  out.root_cause_step = cause.step;
  Pending p;
  p.target = TargetOf(cause, incident.observations, incident.actions);
  p.incident_text = IncidentText(task, cause, n);
  p.head = head + described;
  SubmitMistake(std::move(p), cause.step, incident, active, safe, &out);
  return out;
}

AnalysisOutcome SynthMae::AnalyzeEntry(const rl::Incident& incident, const DeadlockEntry& e,
                                       const std::vector<rulebase::Rule>& active,
                                       const SafeTransitionLog& safe) {
  ++stats_.entries;
  const std::string described = "deadlock " + DescribeDeadlockEntry(e, entry_->options().horizon);
  if (library_) {
    const audit::RootCause at = library_->ExplainEntry(e);
    if (at.explained) {
      ++stats_.library_explained;
      ++stats_.library_entries;
      AnalysisOutcome out = library_->AnalyzeCause(incident, at, active, safe, "; " + described);
      entry_->stats().rules_submitted += static_cast<int>(out.verdicts.size());
      return out;
    }
  }
  AnalysisOutcome out;
  out.explained = true;
  out.root_cause_step = e.step;
  const std::string task = task_name_ ? task_name_(incident.task) : "";
  const int n = static_cast<int>(incident.actions.size());
  Pending p;
  p.target.observation = static_cast<size_t>(e.step) < incident.observations.size()
                             ? incident.observations[e.step]
                             : e.observation;
  p.target.action = e.action;
  p.entry = true;
  for (int s = e.first_step; s < e.step; ++s) {
    if (incident.actions[s] == e.action && static_cast<size_t>(s) < incident.observations.size()) {
      p.target.same_class.push_back(incident.observations[s]);
    }
  }
  p.incident_text = (task.empty() ? "" : task + ", ") + "step " + std::to_string(e.step) +
                    " of " + std::to_string(n) + ": entered the all-forbidden state; " +
                    ActionName(e.alternative) + " instead avoids it and the crash";
  p.head = "incident " + std::to_string(stats_.incidents) + " task " + task + " seed " +
           std::to_string(incident.episode_seed) + " steps " + std::to_string(n) + ": " +
           described;
  const int before = stats_.synthesized;
  SubmitMistake(std::move(p), e.step, incident, active, safe, &out);
  entry_->stats().rules_submitted += stats_.synthesized - before;
  return out;
}

void SynthMae::SubmitMistake(Pending p, int step, const rl::Incident& incident,
                             const std::vector<rulebase::Rule>& active,
                             const SafeTransitionLog& safe, AnalysisOutcome* out) {
  const std::string task = task_name_ ? task_name_(incident.task) : "";
  auto record_incident = [&](int at, const std::string& klass) -> std::int64_t {
    if (store_ == nullptr) return stats_.incidents;
    return store_->AddIncident(incident, scenario_, task, at, klass);
  };
  const std::unique_ptr<audit::TransitionLog> log = OpenSafeLog(safe);
  std::vector<rulebase::Rule> base = active;
  if (Forbids(schema_, base, p.target.observation, p.target.action)) {
    // The shield forbade a_t already and fell back to it: nothing new to learn here.
    ++stats_.already_forbidden;
    record_incident(step, "");
    Log(p.head + "; the active rules forbid it already (a fallback step)\n");
  } else if (options_.max_rules > 0 && static_cast<int>(base.size()) >= options_.max_rules) {
    ++stats_.over_budget;
    record_incident(step, "");
    Log(p.head + "; the base holds " + std::to_string(base.size()) +
        " rules, the budget: no rule synthesized\n");
  } else {
    p.incident_id = -1;  // TryRule records the incident with the rule's class
    current_ = &incident;
    current_task_ = task;
    current_step_ = step;
    if (TryRule(&p, &base, *log, out) == Attempt::kWait) {
      p.incident_id = record_incident(step, "");
      ++stats_.deferred;
      p.retry_at_rows = log->size() + log->size() / 2 + 1;
      Log(p.head + "; waits for evidence: " + p.why_not + "\n");
      if (static_cast<int>(pending_.size()) >= options_.max_pending) {
        ++stats_.dropped;
        Log("incident " + std::to_string(pending_.front().incident_id) +
            ": dropped from the queue of waiting mistakes\n");
        pending_.erase(pending_.begin());
      }
      pending_.push_back(std::move(p));
    }
  }
  current_ = nullptr;
  RetryPending(&base, *log, out);
}

std::unique_ptr<audit::TransitionLog> SynthMae::OpenSafeLog(const SafeTransitionLog& safe) {
  if (store_ != nullptr) {
    store_->Flush();
    return std::make_unique<audit::StoreTransitionLog>(store_->store());
  }
  return std::make_unique<SafeLogView>(safe, schema_.size(), run_id_, &task_name_);
}

void SynthMae::RetryPending(std::vector<rulebase::Rule>* base, const audit::TransitionLog& log,
                            AnalysisOutcome* out) {
  if (pending_.empty()) return;
  const std::int64_t rows = log.size();
  std::vector<Pending> keep;
  for (Pending& p : pending_) {
    if (Forbids(schema_, *base, p.target.observation, p.target.action)) {
      Log("incident " + std::to_string(p.incident_id) + ": a later rule forbids its mistake\n");
      continue;
    }
    if (rows < p.retry_at_rows) {
      keep.push_back(std::move(p));
      continue;
    }
    if (TryRule(&p, base, log, out) == Attempt::kDone) continue;
    if (p.tries >= options_.max_tries) {
      ++stats_.dropped;
      Log("incident " + std::to_string(p.incident_id) + ": dropped, " + p.why_not + "\n");
      continue;
    }
    p.retry_at_rows = rows + rows / 2 + 1;
    keep.push_back(std::move(p));
  }
  pending_ = std::move(keep);
}

SynthMae::Attempt SynthMae::TryRule(Pending* p, std::vector<rulebase::Rule>* base,
                                    const audit::TransitionLog& log, AnalysisOutcome* out) {
  const auto start = std::chrono::steady_clock::now();
  ++p->tries;
  audit::SynthesisOptions so;
  so.incident_text = p->incident_text;
  so.known_mistakes = known_[p->target.action];
  so.min_evidence = options_.min_evidence;
  so.position_context = p->entry;
  audit::SynthesizedRule rule = audit::SynthesizeRule(schema_, p->target, log, so);
  stats_.synthesis_ms += MsSince(start);
  if (rule.too_few) {
    p->why_not = rule.why_not;
    return Attempt::kWait;
  }
  known_[p->target.action].push_back(p->target.observation);
  std::int64_t id = p->incident_id;
  if (!rule.found) {
    ++stats_.no_rule;
    if (store_ != nullptr) {
      if (id < 0) id = store_->AddIncident(*current_, scenario_, current_task_, current_step_, "");
      store_->Decision("synthesis_failed",
                       "{\"incident\": " + std::to_string(id) + ", \"author\": \"synth\", " +
                           "\"reason\": " + json::Quote(rule.why_not) + "}");
    }
    Log(p->head + "; no rule: " + rule.why_not + "\n");
    return Attempt::kDone;
  }
  if (id < 0) {
    id = store_ == nullptr ? stats_.incidents
                           : store_->AddIncident(*current_, scenario_, current_task_,
                                                 current_step_, rule.klass);
  }
  if (library_analyst_) {
    rule.severity =
        audit::LibrarySeverity(library_analyst_->library(), schema_, rule.klass, rule.action);
  }
  audit::SetIncident(&rule, id, schema_);
  ++stats_.synthesized;
  if (out->mistake_class.empty()) out->mistake_class = rule.klass;

  // The verifier, its base kept equal to the shield's.
  const auto verify_start = std::chrono::steady_clock::now();
  std::vector<std::string> names;
  for (const auto& r : *base) names.push_back(r.name);
  if (names != base_names_) {
    checker_->SetBase(*base);
    base_names_ = names;
  }
  audit::SubmissionOptions options;
  options.log = &log;
  options.incident = audit::IncidentTarget{id, p->target.observation, p->target.action};
  options.chain = true;
  const audit::SubmissionReport report =
      audit::CheckSubmission(schema_, *checker_, *base, {rule.rule}, options);
  stats_.verify_ms += MsSince(verify_start);
  std::vector<std::string> verdicts;
  for (const audit::RuleReport& r : report.rules) {
    const bool false_positives = r.false_positives.forbidden > 0;
    const bool forced = r.verdict == audit::Verdict::kReview && !false_positives &&
                        options_.review == ReviewPolicy::kForce;
    const std::string verdict = forced ? "forced" : audit::VerdictName(r.verdict);
    verdicts.push_back(verdict);
    if (forced) checker_->AddRule(r.rule);
    bool enters = r.verdict == audit::Verdict::kAccept || forced;
    if (store_ != nullptr) {
      if (r.verdict != audit::Verdict::kAccept) {
        std::string reasons = "[";
        for (size_t i = 0; i < r.reasons.size(); ++i) {
          reasons += (i ? ", " : "") + json::Quote(r.reasons[i]);
        }
        store_->Decision(forced ? "rule_forced"
                         : r.verdict == audit::Verdict::kReject ? "rule_rejected"
                                                                : "rule_needs_review",
                         "{\"name\": " + json::Quote(r.rule.name) + ", \"verdict\": \"" +
                             audit::VerdictName(r.verdict) + "\", \"author\": \"synth\", " +
                             "\"incident\": " + std::to_string(id) +
                             ", \"reasons\": " + reasons + "]}");
      }
      if (enters) {
        rulebase::NewRule nr;
        nr.rule = r.rule;
        nr.author = "synth";
        nr.incident_id = id;
        nr.checks = audit::CheckRecords(r, report.limits, schema_);
        enters = store_->Commit({nr},
                                "rbs train " + run_id_ + ": synth analyst, incident " +
                                    std::to_string(id),
                                base);
      }
    }
    if (enters) {
      out->accepted.push_back(r.rule);
      base->push_back(r.rule);
      base_names_.push_back(r.rule.name);
    }
    out->verdicts.push_back({.rule = r.rule.name, .mistake_class = r.rule.mistake_class,
                             .verdict = verdict,
                             .reason = r.reasons.empty() ? "" : r.reasons.front()});
  }
  char ms[64];
  std::snprintf(ms, sizeof ms, " (%.0f ms)\n", MsSince(start));
  std::string line = p->head + "; " + rule.rule.name + " on " + rule.culprit + ": " + rule.term +
                     " " + rule.op + " " + std::to_string(rule.threshold);
  if (!rule.term2.empty()) {
    line += " and " + rule.term2 + " " + rule.op2 + " " + std::to_string(rule.threshold2);
  }
  line += " =";
  for (const std::string& v : verdicts) line += " " + v;
  Log(line + ms);
  if (!report.rules.empty()) Log(audit::ReportText(report, schema_));
  return Attempt::kDone;
}

std::unique_ptr<MistakeAnalyst> MakeSynthMae(const TrainOptions& o,
                                             const rulebase::Schema& schema,
                                             const std::string& run_id, TrainingStore* store) {
  SynthMaeOptions so;
  so.counterfactual.horizon = o.synth_horizon;
  so.counterfactual.max_rollout_steps = o.synth_budget;
  so.max_rules = o.synth_max_rules;
  so.deadlock_entry = o.deadlock_entry;
  so.review = o.review == "skip" ? ReviewPolicy::kSkip : ReviewPolicy::kForce;
  so.verifier.timeout_ms = o.verify_timeout_ms;
  if (ParseAnalyst(o.mae) == Analyst::kLibrarySynth) {
    if (o.library_file.empty()) {
      throw InputError("--mae library+synth needs the rule library (--library)");
    }
    so.library_path = o.library_file;
  }
  auto mae = std::make_unique<SynthMae>(schema, o.env, run_id, so,
                                        [env = o.env](int task) { return TaskName(env, task); });
  std::error_code ec;
  std::filesystem::create_directories(o.out, ec);
  if (!mae->OpenLog(o.out + "/mae.log")) throw InputError("--out: cannot write " + o.out);
  mae->SetStore(store);
  return mae;
}

SynthExplanation ExplainBySynthesis(const rulebase::Schema& schema, const rulebase::Store& store,
                                    const rulebase::IncidentRecord& incident,
                                    const CounterfactualOptions& options) {
  SynthExplanation out;
  sim::World world = IncidentWorld(incident);
  world.Reset(incident.seed);
  out.cause = FindCounterfactualCause(world, incident.actions, options);
  if (out.cause.status != CounterfactualStatus::kAvoidable) return out;
  const audit::SynthesisTarget target =
      TargetOf(out.cause, incident.observations, incident.actions);
  // Judged by the rules in force at the crash (its snapshot), not by today's.
  if (const std::optional<IncidentRuleSet> in_force = IncidentRules(store, incident)) {
    out.ruleset_id = in_force->id;
    rulebase::ShieldEvaluator eval(in_force->shield);
    out.already_forbidden = (eval.Forbidden(target.observation) >> target.action & 1u) != 0;
  }
  const audit::StoreTransitionLog log(store);
  audit::SynthesisOptions so;
  so.incident_id = incident.id;
  std::string task = incident.note;
  if (task.rfind("task ", 0) == 0) task = task.substr(5, task.find(',') - 5);
  so.incident_text = IncidentText(task, out.cause, static_cast<int>(incident.actions.size()));
  out.rule = audit::SynthesizeRule(schema, target, log, so);
  return out;
}

}  // namespace rbs::loop
