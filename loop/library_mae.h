#pragma once
// The `library` mistake analyst of audit/ (audit::LibraryAnalyst: walk back from the crash to
// the latest step a library rule forbids, submit those rules through the verifier with the
// incident) behind the rule shield's MistakeAnalyst interface. Verification runs in the
// supervised Z3 worker; false positives are checked against the run's safe-transition log.
#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "audit/library_analyst.h"
#include "audit/transitions.h"
#include "loop/deadlock_entry.h"
#include "loop/rule_shield.h"
#include "loop/training_store.h"
#include "solver/supervised.h"

namespace rbs::loop {

// SafeTransitionLog as the audit's TransitionLog (float rows widened to double in batches).
class SafeLogView : public audit::TransitionLog {
 public:
  SafeLogView(const SafeTransitionLog& log, int observation_size, std::string run_id,
              const std::function<std::string(int)>* task_name);
  void ForEachBatch(const std::function<void(const audit::TransitionBatch&)>& visit) const override;
  std::int64_t size() const override;

 private:
  const SafeTransitionLog& log_;
  int observation_size_;
  std::string run_id_;
  const std::function<std::string(int)>* task_name_;
};

// What the automated analyst does with a rule the verifier sends to review (a deadlock witness,
// false positives on the safe log, or an unknown). The library plays the paper's domain expert
// (section 5: an expert's false positives "can be tolerated"), so by default it forces them in,
// as a human would with `rbs rule add --force`; kSkip keeps only clean accepts. Rejected rules
// (duplicate, vacuous, tautology, not covering the incident, redundant) never enter.
enum class ReviewPolicy { kForce, kSkip };

class LibraryMae : public MistakeAnalyst {
 public:
  // `library_path`: a .rules file over `schema`. Throws InputError when it does not parse.
  // `task_name` names task ids in false-positive examples.
  LibraryMae(const rulebase::Schema& schema, const std::string& library_path, std::string run_id,
             ReviewPolicy review = ReviewPolicy::kForce,
             std::function<std::string(int)> task_name = nullptr,
             solver::VerifierOptions verifier = {});
  ~LibraryMae() override;

  // Records incidents, committed rules (with their check results) and decisions in `store`,
  // and checks false positives against its logged transitions. Not owned; may be null.
  // `scenario`: the --env name incidents are replayed with.
  void SetStore(TrainingStore* store, std::string scenario) {
    store_ = store;
    scenario_ = std::move(scenario);
  }

  // Appends one line per incident (root cause, verdicts, milliseconds) and the submission
  // reports to `path` (the run's mae.log). Returns false when it cannot be opened.
  bool OpenLog(const std::string& path);
  // Appends to `log` instead (not owned; `library+synth` shares the synth analyst's mae.log).
  void UseLog(std::FILE* log) {
    if (log_ != nullptr && !shared_log_) std::fclose(log_);
    log_ = log;
    shared_log_ = true;
  }

  // On a fallback crash (every valid action forbidden at the crash step) the root cause is the
  // deadlock entry (loop/deadlock_entry.h) once UseDeadlockEntry was called: the library rules
  // that forbid a_t at the entry step t and none of the surviving alternatives there. When no
  // library rule does, or the search finds no entry, the cause is the usual one: the latest step
  // whose action a library rule forbids.
  AnalysisOutcome Analyze(const rl::Incident& incident,
                          const std::vector<rulebase::Rule>& active,
                          const SafeTransitionLog& safe) override;
  const DeadlockEntryStats* deadlock_entry_stats() const override {
    return entry_ ? &entry_->stats() : nullptr;
  }

  // Searches deadlock entries on fallback crashes, replaying incidents from `start`
  // (ScenarioStart(env) in training; a scene's world in tests). Throws InputError for invalid
  // options.
  void UseDeadlockEntry(EpisodeStart start, DeadlockEntryOptions options);

  // The library's root cause at a found deadlock entry (audit::LibraryAnalyst::ExplainStep with
  // the survivors kept allowed); unexplained when no library rule fits.
  audit::RootCause ExplainEntry(const DeadlockEntry& entry) const;
  // Records `incident`, submits the rules of `cause` through the verifier and commits what
  // enters, as Analyze does after finding its cause. `note`: appended to the mae.log line.
  AnalysisOutcome AnalyzeCause(const rl::Incident& incident, const audit::RootCause& cause,
                               const std::vector<rulebase::Rule>& active,
                               const SafeTransitionLog& safe, const std::string& note = "");

  int library_size() const { return static_cast<int>(analyst_->library().size()); }
  // The text reports of every submission, in order (for the run's log).
  const std::vector<std::string>& reports() const { return reports_; }

 private:
  void Record(const audit::AnalystSubmission& s, std::int64_t incident_id,
              const std::vector<rulebase::Rule>& verified_on);
  bool AllReviewedAgainst(const audit::RootCause& cause,
                          const std::vector<std::string>& base) const;

  const rulebase::Schema& schema_;
  std::unique_ptr<audit::LibraryAnalyst> analyst_;
  std::unique_ptr<solver::SupervisedVerifier> checker_;
  ReviewPolicy review_;
  std::function<std::string(int)> task_name_;
  std::vector<std::string> base_names_;  // the checker's base, to resync when it differs
  // kSkip: rule -> base it was last sent to review against (not resubmitted until it changes).
  std::map<std::string, std::vector<std::string>> reviewed_against_;
  std::string run_id_;
  std::int64_t incidents_ = 0;
  std::vector<std::string> reports_;
  std::FILE* log_ = nullptr;
  bool shared_log_ = false;
  TrainingStore* store_ = nullptr;
  std::string scenario_;
  std::unique_ptr<DeadlockEntrySearch> entry_;  // UseDeadlockEntry
};

}  // namespace rbs::loop
