#pragma once
// The rule store (rulebase/store.h, SQLite) as a training run uses it: the initial rule base,
// the run record, incidents (scenario, seed, actions, observations, root cause) so they can be
// replayed, accepted rules with every check result, decisions on the others, logged safe
// transitions (rules.md section 5) and per-rule firing counts. Several processes may share one
// file: Changed() tells when another one committed.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rl/shield.h"
#include "rulebase/expr.h"
#include "rulebase/schema.h"
#include "rulebase/store.h"

namespace rbs::loop {

// The active rules of `store`, parsed from their stored canonical text. Throws
// std::runtime_error when a stored rule does not parse (a damaged base).
std::vector<rulebase::Rule> LoadActiveRules(const rulebase::Store& store);

class TrainingStore {
 public:
  // Opens or creates `path` for `schema`. Throws InputError for a file the store refuses.
  TrainingStore(const std::string& path, const rulebase::Schema& schema, std::string run_id,
                std::uint64_t seed);
  ~TrainingStore();

  rulebase::Store& store() { return *store_; }
  const std::string& run_id() const { return run_id_; }

  std::vector<rulebase::Rule> ActiveRules() const;
  void RecordRun(const std::string& config_text, const std::string& versions);
  // Marks the run finished with its summary figures (JSON); a run killed before this stays
  // unfinished in the store (`rbs log runs`).
  void FinishRun(const std::string& summary_json);
  // Stores an incident; `root_cause_step` -1 and `mistake_class` "" when unexplained.
  // `scenario` is what replays it (the --env name: "multi_task" draws the task from the seed);
  // the task itself goes into the note.
  std::int64_t AddIncident(const rl::Incident& incident, const std::string& scenario,
                           const std::string& task,
                           int root_cause_step, const std::string& mistake_class);
  // The id of the last incident AddIncident stored through this object; 0 before the first.
  std::int64_t last_incident_id() const { return last_incident_id_; }
  // What the rule shield learned about the crash it is handing to the analyst (leak accounting,
  // issue 22): the next AddIncident of that incident (same environment, episode and seed)
  // stores it with the incident, and clears it.
  struct IncidentAnnotation {
    int env_index = 0, episode = 0;
    std::uint64_t episode_seed = 0;
    std::optional<std::int64_t> ruleset_id;  // the snapshot in force at the crash
    std::string leak_class;                  // "" when not classified
    std::int64_t leak_step = -1;
  };
  void Annotate(IncidentAnnotation annotation) { annotation_ = std::move(annotation); }
  // True while the annotation waits for its incident (the analyst did not store it).
  bool annotation_pending() const { return annotation_.has_value(); }
  void ClearAnnotation() { annotation_.reset(); }

  // Commits rules (one transaction). Returns false (nothing changed) when the store refuses,
  // e.g. because another process committed the same rule first. `verified_on`: the base the
  // analyst verified the rules against (the shield's rules when it analysed). When given and
  // another writer (an agent sharing the base, a `rbs rule add`) moved the head since that
  // base, the commit is refused, inside the commit's transaction, and recorded as a
  // `rule_needs_review` decision ("the base changed since the analyst's check"): no rule enters
  // unchecked against the rules it joins. The mistake, if it happens again, is analysed
  // against the new base.
  bool Commit(const std::vector<rulebase::NewRule>& rules, const std::string& note,
              const std::vector<rulebase::Rule>* verified_on = nullptr);
  void Decision(const std::string& event, const std::string& payload_json);

  // Buffers the safe steps of a finished episode (no collision within `horizon` steps after
  // them); written in chunks. Flush() writes what is buffered.
  void AddSafe(const rl::Incident& trajectory, bool catastrophe, int horizon,
               const std::string& task);
  void Flush();
  std::int64_t safe_rows_written() const { return safe_written_; }

  // True when another connection committed since the last call.
  bool Changed() { return store_->Changed(); }

 private:
  void FlushTask(rulebase::TransitionRows* rows);

  std::unique_ptr<rulebase::Store> store_;
  std::string run_id_;
  std::vector<rulebase::TransitionRows> pending_;  // per task name
  std::int64_t pending_rows_ = 0, safe_written_ = 0;
  std::optional<IncidentAnnotation> annotation_;
  std::int64_t last_incident_id_ = 0;
};

}  // namespace rbs::loop
