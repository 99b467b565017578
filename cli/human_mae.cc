#include "cli/human_mae.h"

#include <fstream>

#include "audit/report.h"
#include "audit/store_bridge.h"
#include "loop/sim_env.h"
#include "rulebase/rules.h"
#include "sim/render.h"
#include "sim/world.h"

namespace rbs::cli {

using loop::TaskName;

HumanMae::HumanMae(const rulebase::Schema& schema, std::string env, std::string out_dir,
                   TrainingStore* store, std::FILE* in, std::FILE* out)
    : schema_(schema),
      env_(std::move(env)),
      out_dir_(std::move(out_dir)),
      store_(store),
      in_(in),
      out_(out),
      checker_(std::make_unique<solver::SupervisedVerifier>(schema)) {}

std::string HumanMae::ReadLine() {
  std::string line;
  int c;
  while ((c = std::fgetc(in_)) != EOF && c != '\n') line += static_cast<char>(c);
  if (c == EOF && line.empty()) eof_ = true;
  return line;
}

// The last six states of the re-simulated episode as an SVG strip; "" when it cannot be drawn.
std::string HumanMae::Render(const rl::Incident& incident, std::int64_t id) const {
  std::optional<sim::World> world = sim::World::Create(env_, std::nullopt);
  if (!world) return "";
  world->Reset(incident.episode_seed);
  std::vector<sim::World> frames{*world};
  for (int a : incident.actions) {
    const sim::StepResult r = world->Step(static_cast<sim::Action>(a));
    frames.push_back(*world);
    if (r.terminated || r.truncated) break;
  }
  const size_t first = frames.size() > 6 ? frames.size() - 6 : 0;
  const std::string path = out_dir_ + "/incident-" + std::to_string(id) + ".svg";
  std::ofstream f(path, std::ios::binary);
  f << sim::RenderEpisodeSvg(std::span<const sim::World>(frames).subspan(first));
  return f.good() ? path : "";
}

// Reads rule text up to a line "." (or end of input); false when nothing was typed.
bool HumanMae::ReadRules(std::vector<rulebase::Rule>* rules) {
  while (!eof_) {
    std::fputs("rules (the rule language; a line with a single '.' ends; nothing: skip):\n", out_);
    std::fflush(out_);
    std::string text;
    for (std::string line = ReadLine(); !eof_ && line != "."; line = ReadLine()) {
      text += line + "\n";
    }
    if (text.find_first_not_of(" \t\n") == std::string::npos) return false;
    rulebase::RuleParseResult r = rulebase::ParseRules(text, "<terminal>", schema_);
    if (r.ok()) {
      *rules = std::move(r.rules);
      return true;
    }
    std::fputs(r.ErrorText().c_str(), out_);
    std::fputs("\n(try again)\n", out_);
  }
  return false;
}

AnalysisOutcome HumanMae::Analyze(const rl::Incident& incident,
                                  const std::vector<rulebase::Rule>& active,
                                  const SafeTransitionLog& safe) {
  AnalysisOutcome out;
  ++incidents_;
  const std::string task = TaskName(env_, incident.task);
  const std::int64_t id =
      store_ != nullptr ? store_->AddIncident(incident, env_, task, -1, "") : incidents_;
  if (eof_) return out;
  std::fprintf(out_, "\n== incident %lld: %s, episode seed %llu, crash after %zu steps; actions:",
               static_cast<long long>(id), task.c_str(),
               static_cast<unsigned long long>(incident.episode_seed), incident.actions.size());
  for (int a : incident.actions) std::fprintf(out_, " %s", schema_.actions()[a].c_str());
  const std::vector<double>& last = incident.observations.back();
  std::fprintf(out_, "\n   before the last action: ego.vx %.1f m/s, %d active rules\n", last[3],
               static_cast<int>(active.size()));
  if (const std::string svg = Render(incident, id); !svg.empty()) {
    std::fprintf(out_, "   picture of the last states: %s\n", svg.c_str());
  }
  std::vector<rulebase::Rule> candidates;
  if (!ReadRules(&candidates)) {
    std::fputs(eof_ ? "(end of input: later incidents are skipped)\n" : "(skipped)\n", out_);
    return out;
  }
  std::vector<std::string> names;
  for (const auto& r : active) names.push_back(r.name);
  if (names != base_names_) checker_->SetBase(active);
  base_names_ = names;
  audit::SubmissionOptions options;
  std::unique_ptr<audit::StoreTransitionLog> store_log;
  if (store_ != nullptr) {
    store_->Flush();
    store_log = std::make_unique<audit::StoreTransitionLog>(store_->store());
    options.log = store_log.get();
  }
  (void)safe;
  options.incident = audit::IncidentTarget{.id = id, .observation = last,
                                           .action = incident.actions.back()};
  const audit::SubmissionReport report =
      audit::CheckSubmission(schema_, *checker_, active, candidates, options);
  std::fputs(audit::ReportText(report, schema_).c_str(), out_);
  std::fputs("[a]ccept the accepted rules, [f]orce the ones sent to review too, [s]kip? ", out_);
  std::fflush(out_);
  const std::string answer = ReadLine();
  const bool force = !answer.empty() && answer[0] == 'f';
  const bool take = force || (!answer.empty() && answer[0] == 'a');
  std::vector<rulebase::NewRule> commit;
  for (const audit::RuleReport& r : report.rules) {
    const bool forced = force && r.verdict == audit::Verdict::kReview;
    const bool in = take && (r.verdict == audit::Verdict::kAccept || forced);
    out.verdicts.push_back({.rule = r.rule.name, .mistake_class = r.rule.mistake_class,
                            .verdict = in ? (forced ? "forced" : "accept")
                                          : audit::VerdictName(r.verdict),
                            .reason = r.reasons.empty() ? "" : r.reasons.front()});
    if (!in) continue;
    out.accepted.push_back(r.rule);
    rulebase::NewRule n;
    n.rule = r.rule;
    n.author = "human";
    n.incident_id = id;
    n.checks = audit::CheckRecords(r, report.limits, schema_);
    commit.push_back(std::move(n));
  }
  out.explained = !out.accepted.empty();
  if (store_ != nullptr) store_->Commit(commit, "rbs train: human analyst");
  base_names_.clear();  // the checker's base now holds the submission; resync next time
  return out;
}

}  // namespace rbs::cli
