#include "loop/rule_verification.h"

#include <algorithm>

#include "audit/store_bridge.h"
#include "json/json.h"
#include "loop/errors.h"
#include "loop/training_store.h"
#include "rulebase/rules.h"
#include "solver/supervised.h"

namespace rbs::loop {

std::vector<RuleReview> ReviewRules(const rulebase::Schema& schema,
                                    const std::vector<rulebase::RuleRecord>& active,
                                    const std::vector<rulebase::Rule>& candidates) {
  std::vector<RuleReview> out;
  for (const rulebase::Rule& rule : candidates) {
    RuleReview r;
    r.rule = rule;
    const std::string key = rulebase::RuleKey(rule, schema);
    std::string fail;
    for (const rulebase::RuleRecord& a : active) {
      if (a.name == rule.name) {
        fail = "name '" + rule.name + "' is already active (retire it first to replace it)";
      } else if (a.key == key) {
        fail = "duplicates the active rule '" + a.name + "' (same actions and condition)";
      }
      if (!fail.empty()) break;
    }
    for (std::size_t k = 0; fail.empty() && k < out.size(); ++k) {
      if (rulebase::RuleKey(out[k].rule, schema) == key) {
        fail = "duplicates rule '" + out[k].rule.name + "' earlier in the file";
      }
    }
    rulebase::CheckRecord dup;
    dup.kind = "duplicate";
    dup.result = fail.empty() ? "pass" : "fail";
    dup.evidence_json = fail.empty() ? "{}" : "{\"reason\": " + json::Quote(fail) + "}";
    r.checks.push_back(dup);
    if (!fail.empty()) {
      r.verdict = "reject";
      r.reasons.push_back("duplicate: " + fail);
    }
    out.push_back(std::move(r));
  }
  return out;
}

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
    if (store == nullptr) {
      throw InputError("incident " + std::to_string(*incident) + ": no rule database to read it from");
    }
    std::string error;
    options.incident = audit::IncidentTargetFromStore(*store, *incident, &error);
    if (!options.incident) throw InputError(error);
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

int CommitReviews(rulebase::Store* store, const std::vector<RuleReview>& reviews,
                  const CommitOptions& options) {
  std::vector<rulebase::NewRule> accepted;
  for (const RuleReview& r : reviews) {
    const bool forced = r.verdict != "accept" && options.force && Forceable(r);
    rulebase::NewRule n;
    if (r.verdict != "accept") {
      json::Json payload = json::Json::object();
      if (forced) payload["author"] = options.author;
      payload["name"] = r.rule.name;
      payload["verdict"] = r.verdict;
      payload["reasons"] = r.reasons;
      if (!forced) {
        store->RecordDecision(r.verdict == "reject" ? "rule_rejected" : "rule_needs_review",
                              json::Dump(payload));
        continue;
      }
      // The override is committed with the rule: a crash leaves both or neither.
      n.audit.emplace_back("rule_forced", json::Dump(payload));
    }
    n.rule = r.rule;
    n.author = options.author;
    n.incident_id = options.incident;
    n.checks = r.checks;
    accepted.push_back(std::move(n));
  }
  if (!accepted.empty()) {
    try {
      store->AddRules(accepted, options.note);
    } catch (const rulebase::StoreError& e) {
      throw InputError(e.what());
    }
  }
  return static_cast<int>(accepted.size());
}

std::string RuleListJson(const std::vector<rulebase::RuleRecord>& rules) {
  json::Json arr = json::Json::array();
  for (const rulebase::RuleRecord& r : rules) {
    json::Json o = {{"name", r.name},           {"version", r.version}, {"actions", r.actions},
                    {"class", r.mistake_class}, {"doc", r.doc},         {"active", r.active},
                    {"author", r.author},       {"created_at", r.created_at}};
    if (!r.active) o["retired_why"] = r.retired_why;
    arr.push_back(std::move(o));
  }
  return json::Dump(arr);
}

}  // namespace rbs::loop
