#include "audit/library_analyst.h"

#include <algorithm>
#include <stdexcept>

#include "audit/mistake_class.h"
#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"
#include "rulebase/strata.h"

namespace rbs::audit {

LibraryAnalyst::LibraryAnalyst(rulebase::Schema schema, std::vector<rulebase::Rule> library)
    : schema_(std::move(schema)),
      library_(std::move(library)),
      flat_(rulebase::FlattenRules(library_)),
      compiled_(rulebase::CompiledShield::Compile(schema_, library_)) {}

std::optional<LibraryAnalyst> LibraryAnalyst::Load(const rulebase::Schema& schema,
                                                   const std::string& path, std::string* error) {
  const auto text = rulebase::ReadTextFile(path, error);
  if (!text) return std::nullopt;
  rulebase::RuleParseResult parsed = rulebase::ParseRules(*text, path, schema);
  if (!parsed.ok()) {
    *error = parsed.ErrorText();
    return std::nullopt;
  }
  return LibraryAnalyst(schema, std::move(parsed.rules));
}

namespace {

// Position of a class in the reporting order (unknown classes last).
size_t ClassRank(const std::string& name) {
  const auto classes = MistakeClasses();
  for (size_t i = 0; i < classes.size(); ++i) {
    if (classes[i].name == name) return i;
  }
  return classes.size();
}

}  // namespace

RootCause LibraryAnalyst::Analyze(const Trajectory& t) const {
  if (t.observations.size() != t.actions.size()) {
    throw std::invalid_argument("trajectory has " + std::to_string(t.observations.size()) +
                                " observations and " + std::to_string(t.actions.size()) +
                                " actions");
  }
  rulebase::ShieldEvaluator eval(compiled_);
  for (int step = static_cast<int>(t.actions.size()) - 1; step >= 0; --step) {
    const std::vector<double>& obs = t.observations[step];
    const int action = t.actions[step];
    if (static_cast<int>(obs.size()) != schema_.size()) {
      throw std::invalid_argument("trajectory step " + std::to_string(step) + " has " +
                                  std::to_string(obs.size()) + " features, the schema " +
                                  std::to_string(schema_.size()));
    }
    if (action < 0 || action >= schema_.action_count()) continue;
    if (!(eval.Forbidden(obs) & (1u << action))) continue;
    RootCause cause = ExplainAt(&eval, obs, step, action, 0);
    if (cause.explained) return cause;
  }
  return {};
}

RootCause LibraryAnalyst::ExplainStep(const std::vector<double>& observation, int step,
                                      int action, std::uint32_t keep) const {
  if (static_cast<int>(observation.size()) != schema_.size()) {
    throw std::invalid_argument("observation has " + std::to_string(observation.size()) +
                                " features, the schema " + std::to_string(schema_.size()));
  }
  if (action < 0 || action >= schema_.action_count()) return {};
  rulebase::ShieldEvaluator eval(compiled_);
  return ExplainAt(&eval, observation, step, action, keep);
}

RootCause LibraryAnalyst::ExplainAt(rulebase::ShieldEvaluator* eval,
                                    const std::vector<double>& obs, int step, int action,
                                    std::uint32_t keep) const {
  RootCause cause;
  const rulebase::ShieldResult fired = eval->Evaluate(obs, true);
  for (int i : fired.fired) {
    const rulebase::Rule& r = flat_[i];  // chained library rules mean what they mean in it
    if (std::find(r.actions.begin(), r.actions.end(), action) == r.actions.end()) continue;
    const bool forbids_kept = std::any_of(r.actions.begin(), r.actions.end(),
                                          [keep](int a) { return (keep >> a & 1u) != 0; });
    if (forbids_kept) continue;
    if (!rulebase::EvaluateExact(r, schema_, obs)) continue;  // only within the margin
    cause.rules.push_back(r.name);
    if (cause.mistake_class.empty() ||
        ClassRank(r.mistake_class) < ClassRank(cause.mistake_class)) {
      cause.mistake_class = r.mistake_class;
    }
  }
  if (cause.rules.empty()) return cause;
  cause.explained = true;
  cause.step = step;
  cause.action = action;
  cause.observation = obs;
  return cause;
}

AnalystSubmission LibraryAnalyst::Submit(const RootCause& cause, std::int64_t incident_id,
                                         solver::Checker& checker,
                                         const std::vector<rulebase::Rule>& active,
                                         SubmissionOptions options) const {
  AnalystSubmission out;
  out.cause = cause;
  out.report.limits = checker.limits();
  out.report.incident_id = incident_id;
  if (!cause.explained) return out;
  std::vector<rulebase::Rule> candidates;
  for (const auto& name : cause.rules) {
    const bool is_active = std::any_of(active.begin(), active.end(),
                                       [&](const rulebase::Rule& r) { return r.name == name; });
    if (is_active) {
      out.already_active.push_back(name);
      continue;
    }
    for (const auto& r : library_) {
      if (r.name == name) candidates.push_back(r);
    }
  }
  options.incident = IncidentTarget{incident_id, cause.observation, cause.action};
  options.chain = true;
  out.report = CheckSubmission(schema_, checker, active, candidates, options);
  for (const auto& rr : out.report.rules) {
    if (rr.verdict == Verdict::kAccept) out.accepted.push_back(rr.rule);
  }
  return out;
}

}  // namespace rbs::audit
