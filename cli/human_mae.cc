#include "cli/human_mae.h"

#include "rulebase/rules.h"

namespace rbs::cli {

std::string TerminalDialogue::ReadLine() {
  std::string line;
  int c;
  while ((c = std::fgetc(in_)) != EOF && c != '\n') line += static_cast<char>(c);
  if (c == EOF && line.empty()) eof_ = true;
  return line;
}

void TerminalDialogue::ShowIncident(const loop::IncidentSummary& i) {
  std::fprintf(out_, "\n== incident %lld: %s, episode seed %llu, crash after %zu steps; actions:",
               static_cast<long long>(i.id), i.task.c_str(),
               static_cast<unsigned long long>(i.episode_seed), i.actions.size());
  for (const std::string& a : i.actions) std::fprintf(out_, " %s", a.c_str());
  std::fprintf(out_, "\n   before the last action: ego.vx %.1f m/s, %d active rules\n", i.ego_vx,
               i.active_rules);
  if (!i.picture.empty()) {
    std::fprintf(out_, "   picture of the last states: %s\n", i.picture.c_str());
  }
}

// Reads rule text up to a line "." (or end of input); false when nothing was typed.
bool TerminalDialogue::AskRules(const rulebase::Schema& schema,
                                std::vector<rulebase::Rule>* rules) {
  while (!eof_) {
    std::fputs("rules (the rule language; a line with a single '.' ends; nothing: skip):\n", out_);
    std::fflush(out_);
    std::string text;
    for (std::string line = ReadLine(); !eof_ && line != "."; line = ReadLine()) {
      text += line + "\n";
    }
    if (text.find_first_not_of(" \t\n") == std::string::npos) break;
    rulebase::RuleParseResult r = rulebase::ParseRules(text, "<terminal>", schema);
    if (r.ok()) {
      *rules = std::move(r.rules);
      return true;
    }
    std::fputs(r.ErrorText().c_str(), out_);
    std::fputs("\n(try again)\n", out_);
  }
  std::fputs(eof_ ? "(end of input: later incidents are skipped)\n" : "(skipped)\n", out_);
  return false;
}

void TerminalDialogue::ShowReport(const std::string& report_text) {
  std::fputs(report_text.c_str(), out_);
}

TerminalDialogue::Choice TerminalDialogue::AskChoice() {
  std::fputs("[a]ccept the accepted rules, [f]orce the ones sent to review too, [s]kip? ", out_);
  std::fflush(out_);
  const std::string answer = ReadLine();
  if (!answer.empty() && answer[0] == 'f') return Choice::kForce;
  if (!answer.empty() && answer[0] == 'a') return Choice::kAccept;
  return Choice::kSkip;
}

std::unique_ptr<loop::MistakeAnalyst> MakeHumanMae(const loop::AnalystSetup& setup) {
  return std::make_unique<loop::InteractiveAnalyst>(setup.schema, setup.env, setup.out,
                                                    setup.store,
                                                    std::make_unique<TerminalDialogue>());
}

}  // namespace rbs::cli
