#pragma once
// The `human` mistake analyst (rl.md "Mistake analysis"): on every incident training pauses;
// the incident is summarized on the terminal with a rendered SVG strip of its last states
// (re-simulated from the scenario, seed and actions), the person types rules in the rule
// language, sees the verifier's report, and accepts (the rules the verifier accepts), forces
// (also those sent to review) or skips. End of input skips every later incident.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "loop/rule_shield.h"
#include "loop/training_store.h"
#include "solver/supervised.h"

namespace rbs::cli {

using loop::AnalysisOutcome;
using loop::MistakeAnalyst;
using loop::SafeTransitionLog;
using loop::TrainingStore;

class HumanMae : public MistakeAnalyst {
 public:
  // `env`: the --env name (replays incidents); pictures go to `out_dir`/incident-N.svg.
  // `store` (not owned, may be null) records incidents, rules and decisions. Reads `in`,
  // writes prompts and reports to `out`.
  HumanMae(const rulebase::Schema& schema, std::string env, std::string out_dir,
           TrainingStore* store, std::FILE* in = stdin, std::FILE* out = stderr);

  AnalysisOutcome Analyze(const rl::Incident& incident,
                          const std::vector<rulebase::Rule>& active,
                          const SafeTransitionLog& safe) override;

 private:
  std::string Render(const rl::Incident& incident, std::int64_t id) const;
  bool ReadRules(std::vector<rulebase::Rule>* rules);
  std::string ReadLine();

  const rulebase::Schema& schema_;
  std::string env_, out_dir_;
  TrainingStore* store_;
  std::FILE* in_;
  std::FILE* out_;
  bool eof_ = false;
  std::int64_t incidents_ = 0;
  std::unique_ptr<solver::SupervisedVerifier> checker_;
  std::vector<std::string> base_names_;
};

}  // namespace rbs::cli
