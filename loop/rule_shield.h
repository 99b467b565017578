#pragma once
// The compiled rule base as an rl::Shield (PPO-RS; paper eq. 3): an action is forbidden when
// an active rule for it fires on the observation. The rule set is compiled once per change
// and published through a rulebase::ShieldHolder, so every agent that shares the holder picks
// a new set up between steps (Refresh). Incidents go to a mistake analyst; accepted rules are
// compiled and hot-swapped. Safe transitions (rules.md section 5) are kept in a bounded log.
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "loop/deadlock_entry.h"
#include "loop/leak_accounting.h"
#include "loop/training_store.h"
#include "rl/shield.h"
#include "rulebase/compiled.h"
#include "rulebase/expr.h"
#include "rulebase/schema.h"

namespace rbs::loop {

// One logged safe transition: the observation (as float, like the store's blobs), the action,
// and where it came from.
struct SafeTransition {
  std::vector<float> observation;
  int action = 0;
  int task = 0;
  std::uint64_t episode_seed = 0;
  std::int64_t episode = 0;  // episode index of its environment
  int step = 0;
};

// Transitions logged as safe: no collision within `horizon` policy steps after them, or an
// episode that ended without one. Bounded: at most `cap_per_task` per task, reservoir sampling
// (seeded) beyond that.
class SafeTransitionLog {
 public:
  SafeTransitionLog(int horizon = 5, int cap_per_task = 20000, std::uint64_t seed = 1);
  // Logs the safe steps of one finished episode.
  void AddEpisode(const rl::Incident& trajectory, bool catastrophe);
  const std::vector<SafeTransition>& transitions() const { return rows_; }
  std::int64_t seen() const { return seen_; }
  int horizon() const { return horizon_; }

 private:
  void Add(SafeTransition t);
  int horizon_, cap_;
  std::uint64_t rng_state_;
  std::vector<SafeTransition> rows_;
  std::map<int, std::vector<int>> by_task_;  // task -> row indices
  std::map<int, std::int64_t> seen_by_task_;
  std::int64_t seen_ = 0;
};

// What a mistake analyst decided about one incident.
struct RuleVerdict {
  std::string rule;            // rule name
  std::string mistake_class;   // the rule's class
  std::string verdict;         // "accept", "forced" (a review verdict overridden), "review",
                               // "reject"
  std::string reason;          // one line
};

struct AnalysisOutcome {
  bool explained = false;                  // some rule explains the incident
  std::string mistake_class;               // of the root cause, "" when unexplained
  int root_cause_step = -1;                // index into the incident's actions
  std::vector<rulebase::Rule> accepted;    // rules to add to the base now
  std::vector<RuleVerdict> verdicts;       // every submitted rule
};

// The analyst interface the rule shield calls on an incident (the `library` analyst of audit/
// and the `human` one are adapted to it in cli/).
class MistakeAnalyst {
 public:
  virtual ~MistakeAnalyst() = default;
  // `active`: the rules in force when the incident happened; `safe`: the safe-transition log
  // (false-positive evidence).
  virtual AnalysisOutcome Analyze(const rl::Incident& incident,
                                  const std::vector<rulebase::Rule>& active,
                                  const SafeTransitionLog& safe) = 0;
  // The analyst's deadlock-entry searches so far (loop/deadlock_entry.h); null when it runs
  // none. Read at the end of training for the summary.
  virtual const DeadlockEntryStats* deadlock_entry_stats() const { return nullptr; }
};

struct RuleShieldStats {
  // accepted counts clean accepts and forced ones; forced counts the latter; rejected counts
  // every submitted rule that did not enter (reject or review).
  int incidents = 0, unexplained = 0, accepted = 0, forced = 0, rejected = 0;
  std::map<std::string, int> accepted_by_class, rejected_by_class;
  std::vector<RuleVerdict> verdicts;  // in order
  // Observations the shield could not judge (a feature not finite or outside its schema range):
  // answered with the safe mask rulebase::AllForbidden(), so the trainer's fallback acted. A
  // subset of the trainer's shield fallbacks, counted apart so that bad observations show.
  std::int64_t refused = 0;
  std::string first_refusal;          // BadFeature::Describe of the first one, "" when none
};

class RuleShield : public rl::Shield {
 public:
  // `holder` may be shared with other agents (threads); `analyst` may be null (--mae none).
  RuleShield(const rulebase::Schema& schema, std::shared_ptr<rulebase::ShieldHolder> holder,
             MistakeAnalyst* analyst, SafeTransitionLog* safe_log);

  // A fresh holder compiled from `rules`.
  static std::shared_ptr<rulebase::ShieldHolder> MakeHolder(const rulebase::Schema& schema,
                                                            std::vector<rulebase::Rule> rules);

  std::uint32_t Forbidden(std::span<const double> obs) override;
  void ForbiddenBatch(std::span<const double> obs, int count,
                      std::span<std::uint32_t> out) override;
  // The base's declared deadlock semantics (rulebase/deadlock.h): the least severe actions.
  std::uint32_t DeadlockChoice(std::span<const double> obs, std::uint32_t valid) override;
  // rulebase::LeastViolated over every rule that fires; -1 on a refused observation.
  int LeastViolated(std::span<const double> obs, std::uint32_t among, int prefer) override;
  int OnIncident(const rl::Incident& incident) override;
  void OnEpisodeEnd(const rl::Incident& trajectory, bool catastrophe) override;
  void Refresh() override;
  // The same; `look_at_store` also adopts rules other processes committed to the store (Refresh
  // does that every 256 calls).
  void Refresh(bool look_at_store);
  int ActiveRuleCount() const override;
  std::vector<rl::RuleBlockCount> BlockCounts() const override;

  // Logs safe transitions into `store` (instead of the memory log) and picks up rule sets other
  // processes commit to it. `task_name` names task ids. Not owned; may be null.
  void SetStore(TrainingStore* store, std::function<std::string(int)> task_name);

  // Classifies every incident with `leaks` (loop/leak_accounting.h) against the rule set this
  // shield masked the crash step with, before the analyst sees it; with a store, the incident
  // is stored with its class and rule-set snapshot (by the analyst, or here when the analyst
  // does not store it). Not owned; may be null.
  void SetLeakAccountant(LeakAccountant* leaks) { leaks_ = leaks; }

  // Adds rules to the shared base (recompiles and publishes). Names already active are skipped.
  // Returns the number added.
  int AddRules(std::vector<rulebase::Rule> rules);

  const RuleShieldStats& stats() const { return stats_; }
  const std::vector<rulebase::Rule>& rules() const { return evaluator_.shield()->rules(); }
 private:
  // Publishes the store's head rule set to the holder (when it differs) and uses it.
  void AdoptHead();
  // Adds the per-index counts of the current rule set to blocks_ and zeroes them.
  void FoldCounts();
  // Leak accounting of an incident before the analyst sees it; annotates the store.
  void AccountFor(const rl::Incident& incident);
  // Stores the incident when the analyst did not (its annotation still waits).
  void StoreIfUnrecorded(const rl::Incident& incident);

  const rulebase::Schema& schema_;
  std::shared_ptr<rulebase::ShieldHolder> holder_;
  rulebase::ShieldEvaluator evaluator_;
  std::uint64_t generation_ = 0;
  MistakeAnalyst* analyst_;
  SafeTransitionLog* safe_log_;
  RuleShieldStats stats_;
  std::map<std::string, std::int64_t> blocks_;  // rule name -> times it fired first
  std::vector<std::int64_t> index_blocks_;      // the same for the current set, by rule index
  rulebase::ShieldResult scratch_, choice_scratch_;
  TrainingStore* store_ = nullptr;
  std::function<std::string(int)> task_name_;
  int refreshes_ = 0;
  // The set of the last Forbidden call: the one the current step was masked with (OnIncident
  // runs after the step, when another environment's incident may have swapped the evaluator).
  std::shared_ptr<const rulebase::CompiledShield> masked_with_;
  LeakAccountant* leaks_ = nullptr;
  // The store snapshot of `snapshot_of_` (looked up once per compiled set).
  std::shared_ptr<const rulebase::CompiledShield> snapshot_of_;
  std::optional<std::int64_t> snapshot_id_;
};

}  // namespace rbs::loop
