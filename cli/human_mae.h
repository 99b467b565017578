#pragma once
// The `human` mistake analyst's terminal dialogue (`rbs train --mae human`): the incident is
// summarized on the terminal, the person types rules in the rule language (a line "." ends),
// reads the verifier's report and answers accept, force or skip. End of input skips every later
// incident. What is done with the answers is loop::InteractiveAnalyst.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "loop/interactive_analyst.h"
#include "loop/training_session.h"

namespace rbs::cli {

class TerminalDialogue : public loop::AnalystDialogue {
 public:
  // Reads `in`, writes prompts and reports to `out`.
  explicit TerminalDialogue(std::FILE* in = stdin, std::FILE* out = stderr)
      : in_(in), out_(out) {}

  void ShowIncident(const loop::IncidentSummary& incident) override;
  bool AskRules(const rulebase::Schema& schema, std::vector<rulebase::Rule>* rules) override;
  void ShowReport(const std::string& report_text) override;
  Choice AskChoice() override;
  bool closed() const override { return eof_; }

 private:
  std::string ReadLine();

  std::FILE* in_;
  std::FILE* out_;
  bool eof_ = false;
};

// The human analyst for TrainOptions::make_analyst: a loop::InteractiveAnalyst talking through
// a TerminalDialogue on stdin and stderr.
std::unique_ptr<loop::MistakeAnalyst> MakeHumanMae(const loop::AnalystSetup& setup);

}  // namespace rbs::cli
