#pragma once
// The `synth` mistake analyst (issue 16): no expert library. For each incident it
//   1. finds the root cause by counterfactual replay (loop/counterfactual.h): the latest step t
//      at which another valid action avoids the crash for the next H steps; incidents without
//      such a step are recorded as unavoidable and produce no rule;
//   2. synthesizes a rule from the vocabulary of audit/rule_synthesis.h that forbids a_t in o_t
//      (and, where the data allow, in the earlier states of the window with the same action)
//      and none of the logged safe transitions with a_t, its threshold at the boundary of the
//      safe data (an exact search over the log);
//   3. submits it through the supervised verifier with the incident (consistency, redundancy,
//      deadlock, incident coverage, false positives on the run's log) and commits accepted
//      rules with `author synth`.
// `library+synth` first asks the expert library (loop/library_mae.h) and synthesizes only for
// the incidents the library does not explain.
//
// Fallback crashes (every valid action forbidden at the crash step: the deadlock fallback chose
// the last action) have their root cause earlier, where the agent drove into the all-forbidden
// state: the deadlock entry of loop/deadlock_entry.h, the latest step t from which an allowed
// alternative avoids both the crash and every all-forbidden state for H steps. The analyst
// synthesizes its rule for (o_t, a_t) there (library+synth: the library's rules that forbid
// a_t at o_t and none of the survivors first); when the search finds no entry, the incident
// goes the usual way (the counterfactual root cause, usually a step the rules forbid already).
//
//   SynthMaeOptions o;                       // H = 5, budget 2000 simulated steps
//   auto mae = std::make_unique<SynthMae>(schema, "multi_task", run_id, o, task_name);
//   mae->SetStore(store);                    // incidents, rules, decisions, the safe log
//   mae->OpenLog(out + "/mae.log");
//
// An incident counts as explained when its root cause was found (an avoidable mistake), as the
// library analyst counts one when a library rule forbids a step; whether a rule came of it is
// in the verdicts and in mae.log (the last line sums it up).
//
// Review verdicts: a rule with false positives on the log is never forced in (it can only
// happen when the log changed between synthesis and check); with ReviewPolicy::kForce the
// other review verdicts (a deadlock witness, a solver unknown) are forced as the library
// analyst does, with kSkip only clean accepts enter.
#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "audit/library_analyst.h"
#include "audit/rule_synthesis.h"
#include "loop/counterfactual.h"
#include "loop/deadlock_entry.h"
#include "loop/library_mae.h"
#include "loop/rule_shield.h"
#include "loop/training_store.h"
#include "solver/supervised.h"

namespace rbs::loop {

struct SynthMaeOptions {
  CounterfactualOptions counterfactual;   // H and the search budget
  ReviewPolicy review = ReviewPolicy::kForce;
  std::string library_path;               // library+synth: the expert library (.rules); "" = synth
  solver::VerifierOptions verifier;
  // Evidence before generalizing: a rule is synthesized only when the log holds at least this
  // many safe transitions with a_t. Until then the mistake waits (at most `max_pending`, the
  // oldest dropped first) and is retried whenever the log has grown by half since its last try,
  // at most `max_tries` times; a waiting mistake the rules have come to forbid is done.
  // 0 (the default) synthesizes at once: with no data the thresholds stop at the terms' caps.
  int min_evidence = 0;
  int max_pending = 100;
  int max_tries = 6;
  // Rule budget: no rule is synthesized once the base holds this many rules (incidents are
  // still analysed, recorded and logged). 0: no budget.
  int max_rules = 60;
  // The deadlock-entry search on fallback crashes (H and the budget of `counterfactual`, the
  // lookback H). Off: fallback crashes go the counterfactual way like every other.
  bool deadlock_entry = true;
};

struct SynthMaeStats {
  int incidents = 0;
  int library_explained = 0;   // library+synth: incidents the library explained
  int avoidable = 0, unavoidable = 0, undecided = 0, not_reproduced = 0;
  int synthesized = 0;         // rules synthesized (submitted)
  int no_rule = 0;             // avoidable, but no rule without false positives exists
  int deferred = 0;            // mistakes that waited for evidence (then counted once more)
  int dropped = 0;             // waited too long or pushed out of the queue
  int over_budget = 0;         // avoidable, but the base was at max_rules
  int already_forbidden = 0;   // the active rules forbid a_t in o_t already (a fallback step)
  int entries = 0;             // fallback crashes analysed at their deadlock entry
  int library_entries = 0;     // library+synth: of them, explained by a library rule
  double counterfactual_ms = 0, synthesis_ms = 0, verify_ms = 0;
};

class SynthMae : public MistakeAnalyst {
 public:
  // `scenario`: the --env name incidents are replayed with (a task or multi_task). Throws
  // InputError for an unknown scenario, invalid options or a library that does not parse.
  SynthMae(const rulebase::Schema& schema, std::string scenario, std::string run_id,
           SynthMaeOptions options, std::function<std::string(int)> task_name = nullptr);
  ~SynthMae() override;

  // Records incidents, rules (author synth) and decisions in `store`, and reads the safe log
  // from it. Not owned; may be null (then the in-memory log given to Analyze is used).
  void SetStore(TrainingStore* store);
  // Where incidents' episodes start (default: ScenarioStart(scenario), the scenario reset with
  // the episode seed); a test passes a scene's world. Restarts the deadlock-entry counts.
  void SetEpisodeStart(EpisodeStart start);
  // One line per incident (root cause, rule, verdict, milliseconds) and every report.
  bool OpenLog(const std::string& path);

  AnalysisOutcome Analyze(const rl::Incident& incident,
                          const std::vector<rulebase::Rule>& active,
                          const SafeTransitionLog& safe) override;

  const SynthMaeStats& stats() const { return stats_; }
  const DeadlockEntryStats* deadlock_entry_stats() const override {
    return entry_ ? &entry_->stats() : nullptr;
  }

 private:
  // A mistake waiting for a rule.
  struct Pending {
    audit::SynthesisTarget target;
    std::int64_t incident_id = 0;
    std::string incident_text, head;
    int tries = 0;
    std::int64_t retry_at_rows = 0;  // retried when the log holds this many rows
    std::string why_not;             // why the last try made no rule
    bool entry = false;              // a deadlock entry (synthesis may use the ego's position)
  };
  enum class Attempt { kDone, kWait };

  AnalysisOutcome Synthesize(const rl::Incident& incident,
                             const std::vector<rulebase::Rule>& active,
                             const SafeTransitionLog& safe);
  // A fallback crash at its found deadlock entry `e`.
  AnalysisOutcome AnalyzeEntry(const rl::Incident& incident, const DeadlockEntry& e,
                               const std::vector<rulebase::Rule>& active,
                               const SafeTransitionLog& safe);
  // The mistake `p` of `incident` at `step`: synthesized, verified and committed (or waiting).
  void SubmitMistake(Pending p, int step, const rl::Incident& incident,
                     const std::vector<rulebase::Rule>& active, const SafeTransitionLog& safe,
                     AnalysisOutcome* out);
  // Synthesizes and submits a rule for `p`; rules that enter are appended to `base` and
  // `out->accepted`. kWait when the log holds too little evidence yet.
  Attempt TryRule(Pending* p, std::vector<rulebase::Rule>* base, const audit::TransitionLog& log,
                  AnalysisOutcome* out);
  // Retries the waiting mistakes that are due.
  void RetryPending(std::vector<rulebase::Rule>* base, const audit::TransitionLog& log,
                    AnalysisOutcome* out);
  std::unique_ptr<audit::TransitionLog> OpenSafeLog(const SafeTransitionLog& safe);
  void Log(const std::string& line);

  const rulebase::Schema& schema_;
  std::string scenario_, run_id_;
  SynthMaeOptions options_;
  std::function<std::string(int)> task_name_;
  std::unique_ptr<solver::SupervisedVerifier> checker_;
  std::vector<std::string> base_names_;
  EpisodeStart start_;
  std::unique_ptr<DeadlockEntrySearch> entry_;            // options_.deadlock_entry
  std::unique_ptr<LibraryMae> library_;                   // library+synth
  std::optional<audit::LibraryAnalyst> library_analyst_;  // to ask whether it explains
  std::map<int, std::vector<std::vector<double>>> known_;  // action -> earlier mistakes
  std::vector<Pending> pending_;
  // The incident being analysed (TryRule records it on the first try).
  const rl::Incident* current_ = nullptr;
  std::string current_task_;
  int current_step_ = -1;
  SynthMaeStats stats_;
  std::FILE* log_ = nullptr;
  TrainingStore* store_ = nullptr;
};

struct TrainOptions;
// The analyst of a training run with --mae synth or library+synth (options.synth_horizon,
// synth_budget, review, verify_timeout_ms, library_file), writing <out>/mae.log. InputError for
// bad options.
std::unique_ptr<MistakeAnalyst> MakeSynthMae(const TrainOptions& options,
                                             const rulebase::Schema& schema,
                                             const std::string& run_id, TrainingStore* store);

// `rbs incident explain`: the counterfactual root cause of a stored incident and the rule the
// analyst would synthesize for it against `store`'s safe log (nothing is added).
struct SynthExplanation {
  CounterfactualCause cause;
  bool already_forbidden = false;        // the rules in force at the crash forbid a_t in o_t
  std::optional<std::int64_t> ruleset_id;  // that rule set's snapshot; nullopt: not recorded
  std::optional<audit::SynthesizedRule> rule;  // when the cause is avoidable
};
SynthExplanation ExplainBySynthesis(const rulebase::Schema& schema, const rulebase::Store& store,
                                    const rulebase::IncidentRecord& incident,
                                    const CounterfactualOptions& options);

}  // namespace rbs::loop
