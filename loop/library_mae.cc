#include "loop/library_mae.h"

#include <algorithm>
#include <chrono>

#include "audit/store_bridge.h"
#include "loop/errors.h"
#include "json/json.h"

namespace rbs::loop {

SafeLogView::SafeLogView(const SafeTransitionLog& log, int observation_size, std::string run_id,
                         const std::function<std::string(int)>* task_name)
    : log_(log),
      observation_size_(observation_size),
      run_id_(std::move(run_id)),
      task_name_(task_name) {}

std::int64_t SafeLogView::size() const {
  return static_cast<std::int64_t>(log_.transitions().size());
}

void SafeLogView::ForEachBatch(
    const std::function<void(const audit::TransitionBatch&)>& visit) const {
  constexpr int kRows = 4096;
  const auto& rows = log_.transitions();
  std::vector<double> obs;
  std::vector<int> actions;
  for (size_t start = 0; start < rows.size(); start += kRows) {
    const size_t end = std::min(rows.size(), start + kRows);
    obs.clear();
    actions.clear();
    for (size_t i = start; i < end; ++i) {
      obs.insert(obs.end(), rows[i].observation.begin(), rows[i].observation.end());
      actions.push_back(rows[i].action);
    }
    audit::TransitionBatch batch;
    batch.count = static_cast<int>(end - start);
    batch.observations = obs;
    batch.actions = actions;
    batch.ref = [this, start, &rows](int i) {
      const SafeTransition& t = rows[start + static_cast<size_t>(i)];
      return audit::TransitionRef{
          .run = run_id_, .episode = t.episode, .step = t.step,
          .task = task_name_ != nullptr && *task_name_ ? (*task_name_)(t.task)
                                                       : "task" + std::to_string(t.task)};
    };
    visit(batch);
  }
}

LibraryMae::LibraryMae(const rulebase::Schema& schema, const std::string& library_path,
                       std::string run_id, ReviewPolicy review,
                       std::function<std::string(int)> task_name,
                       solver::VerifierOptions verifier)
    : schema_(schema),
      review_(review),
      task_name_(std::move(task_name)),
      run_id_(std::move(run_id)) {
  std::string error;
  std::optional<audit::LibraryAnalyst> a =
      audit::LibraryAnalyst::Load(schema, library_path, &error);
  if (!a) throw InputError("rule library: " + error);  // error names the file
  analyst_ = std::make_unique<audit::LibraryAnalyst>(std::move(*a));
  solver::SupervisorOptions supervisor;
  supervisor.watchdog_ms = std::max(30'000u, 3 * verifier.timeout_ms);
  checker_ = std::make_unique<solver::SupervisedVerifier>(schema, verifier, supervisor);
}

// Commits the accepted and forced rules with their check results; records the other verdicts.
void LibraryMae::Record(const audit::AnalystSubmission& s, std::int64_t incident_id,
                        const std::vector<rulebase::Rule>& verified_on) {
  std::vector<rulebase::NewRule> commit;
  for (const audit::RuleReport& r : s.report.rules) {
    const bool forced = r.verdict == audit::Verdict::kReview && review_ == ReviewPolicy::kForce;
    rulebase::NewRule n;
    if (r.verdict != audit::Verdict::kAccept) {
      std::string reasons = "[";
      for (size_t i = 0; i < r.reasons.size(); ++i) {
        reasons += (i ? ", " : "") + json::Quote(r.reasons[i]);
      }
      const std::string payload =
          "{\"name\": " + json::Quote(r.rule.name) + ", \"verdict\": \"" +
          audit::VerdictName(r.verdict) + "\", \"author\": \"library\", " + "\"incident\": " +
          std::to_string(incident_id) + ", \"reasons\": " + reasons + "]}";
      if (!forced) {
        store_->Decision(r.verdict == audit::Verdict::kReject ? "rule_rejected"
                                                              : "rule_needs_review",
                         payload);
        continue;
      }
      n.audit.emplace_back("rule_forced", payload);  // committed with the rule, or not at all
    }
    n.rule = r.rule;
    n.author = "library";
    n.incident_id = incident_id;
    n.checks = audit::CheckRecords(r, s.report.limits, schema_);
    commit.push_back(std::move(n));
  }
  store_->Commit(commit,
                 "rbs train " + run_id_ + ": library analyst, incident " +
                     std::to_string(incident_id),
                 &verified_on);
}

bool LibraryMae::AllReviewedAgainst(const audit::RootCause& cause,
                                    const std::vector<std::string>& base) const {
  if (cause.rules.empty()) return false;
  for (const std::string& rule : cause.rules) {
    auto it = reviewed_against_.find(rule);
    const bool active = std::find(base.begin(), base.end(), rule) != base.end();
    if (!active && (it == reviewed_against_.end() || it->second != base)) return false;
  }
  return true;
}

LibraryMae::~LibraryMae() {
  if (log_ != nullptr && !shared_log_) std::fclose(log_);
}

bool LibraryMae::OpenLog(const std::string& path) {
  if (log_ != nullptr && !shared_log_) std::fclose(log_);
  shared_log_ = false;
  log_ = std::fopen(path.c_str(), "w");
  return log_ != nullptr;
}

void LibraryMae::UseDeadlockEntry(EpisodeStart start, DeadlockEntryOptions options) {
  entry_ = std::make_unique<DeadlockEntrySearch>(std::move(start), std::move(options));
}

audit::RootCause LibraryMae::ExplainEntry(const DeadlockEntry& e) const {
  if (e.status != DeadlockEntryStatus::kFound) return {};
  return analyst_->ExplainStep(e.observation, e.step, e.action, e.survivors);
}

AnalysisOutcome LibraryMae::Analyze(const rl::Incident& incident,
                                    const std::vector<rulebase::Rule>& active,
                                    const SafeTransitionLog& safe) {
  audit::Trajectory trajectory{.observations = incident.observations, .actions = incident.actions};
  if (entry_) {
    const DeadlockEntry& e = entry_->Find(incident, active);
    if (e.status != DeadlockEntryStatus::kNotFallback) {
      const std::string described =
          "; deadlock " + DescribeDeadlockEntry(e, entry_->options().horizon);
      audit::RootCause at = ExplainEntry(e);
      if (at.explained) {
        AnalysisOutcome out = AnalyzeCause(incident, at, active, safe, described);
        entry_->stats().rules_submitted += static_cast<int>(out.verdicts.size());
        return out;
      }
      const std::string why =
          e.status == DeadlockEntryStatus::kFound
              ? described + "; no library rule forbids " +
                    std::string(schema_.actions()[e.action]) +
                    " there and leaves the survivors allowed"
              : described;
      return AnalyzeCause(incident, analyst_->Analyze(trajectory), active, safe, why);
    }
  }
  return AnalyzeCause(incident, analyst_->Analyze(trajectory), active, safe);
}

AnalysisOutcome LibraryMae::AnalyzeCause(const rl::Incident& incident,
                                         const audit::RootCause& cause,
                                         const std::vector<rulebase::Rule>& active,
                                         const SafeTransitionLog& safe, const std::string& note) {
  ++incidents_;
  const auto start = std::chrono::steady_clock::now();
  AnalysisOutcome out;
  out.explained = cause.explained;
  out.mistake_class = cause.mistake_class;
  out.root_cause_step = cause.step;
  const std::int64_t incident_id =
      store_ == nullptr ? incidents_
                        : store_->AddIncident(incident, scenario_,
                                              task_name_ ? task_name_(incident.task) : "",
                                              cause.explained ? cause.step : -1,
                                              cause.explained ? cause.mistake_class : "");
  if (!cause.explained) {
    if (log_ != nullptr) {
      std::fprintf(log_, "incident %lld task %d seed %llu steps %zu: unexplained%s\n",
                   static_cast<long long>(incidents_), incident.task,
                   static_cast<unsigned long long>(incident.episode_seed),
                   incident.actions.size(), note.c_str());
      std::fflush(log_);
    }
    return out;
  }
  // Keep the verifier's base equal to the shield's (another agent may have added rules).
  std::vector<std::string> names;
  for (const auto& r : active) names.push_back(r.name);
  if (names != base_names_) {
    checker_->SetBase(active);
    base_names_ = names;
  }
  if (review_ == ReviewPolicy::kSkip && AllReviewedAgainst(cause, names)) {
    if (log_ != nullptr) {
      std::fprintf(log_, "incident %lld task %d: root cause step %d class %s, rules already "
                   "sent to review against this base (not resubmitted)%s\n",
                   static_cast<long long>(incidents_), incident.task, cause.step,
                   cause.mistake_class.c_str(), note.c_str());
    }
    return out;
  }
  const SafeLogView memory_log(safe, schema_.size(), run_id_, &task_name_);
  std::unique_ptr<audit::StoreTransitionLog> store_log;
  audit::SubmissionOptions options;
  options.log = &memory_log;
  if (store_ != nullptr) {
    store_->Flush();
    store_log = std::make_unique<audit::StoreTransitionLog>(store_->store());
    options.log = store_log.get();
  }
  audit::AnalystSubmission s = analyst_->Submit(cause, incident_id, *checker_, active, options);
  for (const audit::RuleReport& r : s.report.rules) {
    std::string verdict = audit::VerdictName(r.verdict);
    if (r.verdict == audit::Verdict::kReview && review_ == ReviewPolicy::kForce) {
      verdict = "forced";
      checker_->AddRule(r.rule);
      s.accepted.push_back(r.rule);
    } else if (r.verdict == audit::Verdict::kReview) {
      reviewed_against_[r.rule.name] = names;
    }
    out.verdicts.push_back({.rule = r.rule.name, .mistake_class = r.rule.mistake_class,
                            .verdict = verdict,
                            .reason = r.reasons.empty() ? "" : r.reasons.front()});
  }
  if (store_ != nullptr) Record(s, incident_id, active);
  if (!s.report.rules.empty()) reports_.push_back(audit::ReportText(s.report, schema_));
  if (log_ != nullptr) {
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
            .count();
    std::fprintf(log_, "incident %lld task %d seed %llu steps %zu: root cause step %d class %s,",
                 static_cast<long long>(incidents_), incident.task,
                 static_cast<unsigned long long>(incident.episode_seed), incident.actions.size(),
                 cause.step, cause.mistake_class.c_str());
    for (const RuleVerdict& v : out.verdicts) {
      std::fprintf(log_, " %s=%s", v.rule.c_str(), v.verdict.c_str());
    }
    for (const std::string& a : s.already_active) std::fprintf(log_, " %s=active", a.c_str());
    std::fprintf(log_, " (%.0f ms)%s\n", ms, note.c_str());
    if (!s.report.rules.empty()) std::fputs(reports_.back().c_str(), log_);
    std::fflush(log_);
  }
  for (const auto& r : s.accepted) base_names_.push_back(r.name);  // Submit added them
  out.accepted = std::move(s.accepted);
  return out;
}

}  // namespace rbs::loop
