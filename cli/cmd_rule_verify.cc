#include "cli/cmd_rule_verify.h"

#include <algorithm>

#include "audit/store_bridge.h"
#include "solver/supervised.h"

namespace rbs::cli {

bool Forceable(const RuleReview& review) {
  for (const auto& c : review.checks) {
    if (c.kind == "duplicate" && c.result == "fail") return false;
  }
  return true;
}

RuleVerification VerifyRules(const rulebase::Schema& schema, const rulebase::Store* store,
                             const std::vector<rulebase::RuleRecord>& active,
                             const std::vector<rulebase::Rule>& candidates,
                             std::optional<std::int64_t> incident,
                             const solver::VerifierOptions& limits,
                             const audit::FalsePositivePolicy& false_positives) {
  RuleVerification v;
  v.reviews = ReviewRules(schema, active, candidates);
  std::vector<rulebase::Rule> base = store ? LoadActiveRules(*store) : std::vector<rulebase::Rule>{};
  solver::SupervisorOptions supervisor;
  // The watchdog only catches a solver that ignores its own timeout (Z3 4.8.12 can).
  supervisor.watchdog_ms = std::max<unsigned>(3 * limits.timeout_ms, limits.timeout_ms + 2000);
  solver::SupervisedVerifier checker(schema, limits, supervisor);
  checker.SetBase(base);
  audit::SubmissionOptions options;
  options.false_positives = false_positives;
  std::optional<audit::StoreTransitionLog> log;
  if (store) {
    log.emplace(*store);
    if (log->size() > 0) options.log = &*log;
  }
  if (incident) {
    std::string error;
    options.incident = audit::IncidentTargetFromStore(*store, *incident, &error);
    if (!options.incident) throw UsageError(error);
  }
  v.report.limits = checker.limits();
  v.report.incident_id = incident;
  for (RuleReview& review : v.reviews) {
    audit::RuleReport rr;
    if (review.verdict == "reject") {  // a name or condition clash found by the review
      rr.rule = review.rule;
      rr.duplicate.result = solver::Result::kFail;
      rr.duplicate.reason = review.reasons.empty() ? "duplicate" : review.reasons[0];
      audit::DecideVerdict(&rr);
    } else {
      audit::SubmissionReport one =
          audit::CheckSubmission(schema, checker, base, {review.rule}, options);
      rr = std::move(one.rules.at(0));
      if (rr.verdict == audit::Verdict::kAccept) base.push_back(review.rule);
      review.checks = audit::CheckRecords(rr, v.report.limits, schema);
    }
    review.verdict = audit::VerdictName(rr.verdict);
    review.reasons = rr.reasons;
    v.report.rules.push_back(std::move(rr));
  }
  v.text = audit::ReportText(v.report, schema);
  v.json = audit::ReportJson(v.report, schema);
  return v;
}

}  // namespace rbs::cli
