#pragma once
// The analyst that asks a person (rl.md "Mistake analysis"; `rbs train --mae human`): on every
// incident training pauses; the incident is stored, its last states are drawn as an SVG strip
// (re-simulated from the scenario, seed and actions), the person is shown a summary and asked
// for rules in the rule language, the verifier's report is shown, and the rules the person takes
// are committed: accept (the rules the verifier accepts), force (also those sent to review) or
// skip. The conversation itself is an AnalystDialogue (the terminal in cli/human_mae.h).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "loop/rule_shield.h"
#include "loop/training_store.h"
#include "solver/supervised.h"

namespace rbs::loop {

// What the person is shown about an incident.
struct IncidentSummary {
  std::int64_t id = 0;                 // the store's incident id (a count without a store)
  std::string task;                    // "highway", ...
  std::uint64_t episode_seed = 0;
  std::vector<std::string> actions;    // action names, the crash after the last
  double ego_vx = 0;                   // m/s, before the last action
  int active_rules = 0;
  std::string picture;                 // path of the SVG strip of its last states, "" if none
};

// The conversation with the person.
class AnalystDialogue {
 public:
  enum class Choice { kAccept, kForce, kSkip };
  virtual ~AnalystDialogue() = default;
  virtual void ShowIncident(const IncidentSummary& incident) = 0;
  // Rules for the incident, parsed over `schema`; false skips the incident.
  virtual bool AskRules(const rulebase::Schema& schema, std::vector<rulebase::Rule>* rules) = 0;
  virtual void ShowReport(const std::string& report_text) = 0;
  virtual Choice AskChoice() = 0;
  // True once the person can answer no more (end of input): later incidents are only stored.
  virtual bool closed() const = 0;
};

class InteractiveAnalyst : public MistakeAnalyst {
 public:
  // `env`: the environment name (replays incidents); pictures go to `out_dir`/incident-N.svg.
  // `store` (not owned, may be null) records incidents, rules and decisions.
  InteractiveAnalyst(const rulebase::Schema& schema, std::string env, std::string out_dir,
                     TrainingStore* store, std::unique_ptr<AnalystDialogue> dialogue);

  AnalysisOutcome Analyze(const rl::Incident& incident,
                          const std::vector<rulebase::Rule>& active,
                          const SafeTransitionLog& safe) override;

 private:
  std::string Render(const rl::Incident& incident, std::int64_t id) const;

  const rulebase::Schema& schema_;
  std::string env_, out_dir_;
  TrainingStore* store_;
  std::unique_ptr<AnalystDialogue> dialogue_;
  std::int64_t incidents_ = 0;
  std::unique_ptr<solver::SupervisedVerifier> checker_;
  std::vector<std::string> base_names_;
};

}  // namespace rbs::loop
