#include "loop/interactive_analyst.h"

#include <fstream>

#include "audit/report.h"
#include "audit/store_bridge.h"
#include "loop/incident_replay.h"
#include "loop/sim_env.h"
#include "sim/render.h"
#include "sim/world.h"

namespace rbs::loop {

InteractiveAnalyst::InteractiveAnalyst(const rulebase::Schema& schema, std::string env,
                                       std::string out_dir, TrainingStore* store,
                                       std::unique_ptr<AnalystDialogue> dialogue)
    : schema_(schema),
      env_(std::move(env)),
      out_dir_(std::move(out_dir)),
      store_(store),
      dialogue_(std::move(dialogue)),
      checker_(std::make_unique<solver::SupervisedVerifier>(schema)) {}

// The last six states of the re-simulated episode as an SVG strip; "" when it cannot be drawn.
std::string InteractiveAnalyst::Render(const rl::Incident& incident, std::int64_t id) const {
  std::optional<sim::World> world = sim::World::Create(env_, std::nullopt);
  if (!world) return "";
  const std::vector<sim::World> frames =
      EpisodeFrames(*world, incident.episode_seed, incident.actions, 6);
  const std::string path = out_dir_ + "/incident-" + std::to_string(id) + ".svg";
  std::ofstream f(path, std::ios::binary);
  f << sim::RenderEpisodeSvg(frames);
  return f.good() ? path : "";
}

AnalysisOutcome InteractiveAnalyst::Analyze(const rl::Incident& incident,
                                            const std::vector<rulebase::Rule>& active,
                                            const SafeTransitionLog& safe) {
  AnalysisOutcome out;
  ++incidents_;
  const std::string task = TaskName(env_, incident.task);
  const std::int64_t id =
      store_ != nullptr ? store_->AddIncident(incident, env_, task, -1, "") : incidents_;
  if (dialogue_->closed()) return out;
  IncidentSummary summary{.id = id, .task = task, .episode_seed = incident.episode_seed,
                          .actions = {}, .ego_vx = incident.observations.back()[3],
                          .active_rules = static_cast<int>(active.size()),
                          .picture = Render(incident, id)};
  for (int a : incident.actions) summary.actions.push_back(schema_.actions()[a]);
  dialogue_->ShowIncident(summary);
  std::vector<rulebase::Rule> candidates;
  if (!dialogue_->AskRules(schema_, &candidates)) return out;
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
  options.incident = audit::IncidentTarget{.id = id, .observation = incident.observations.back(),
                                           .action = incident.actions.back()};
  const audit::SubmissionReport report =
      audit::CheckSubmission(schema_, *checker_, active, candidates, options);
  dialogue_->ShowReport(audit::ReportText(report, schema_));
  const AnalystDialogue::Choice choice = dialogue_->AskChoice();
  const bool force = choice == AnalystDialogue::Choice::kForce;
  const bool take = force || choice == AnalystDialogue::Choice::kAccept;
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

}  // namespace rbs::loop
