#include "loop/rule_verification.h"

#include <algorithm>
#include <map>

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

namespace {

// Transitions offered to the log so far (stored or sampled away): grows with every append, so
// a log that was resampled without growing in size still counts as changed.
std::int64_t LogSeen(const rulebase::Store& store) {
  std::int64_t n = 0;
  for (const auto& t : store.GetTransitionStats().tasks) n += t.seen;
  return n;
}

// VerifyRules against `active` (the store's head, read by the caller). With `reuse_fp`, the
// false-positive results are taken from it (by rule name) instead of scanning the log again.
RuleVerification VerifyAgainst(
    const rulebase::Schema& schema, const rulebase::Store* store,
    const std::vector<rulebase::RuleRecord>& active, std::vector<rulebase::Rule> base,
    const std::vector<rulebase::Rule>& candidates, std::optional<std::int64_t> incident,
    const solver::VerifierOptions& limits, const audit::FalsePositivePolicy& false_positives,
    const std::map<std::string, audit::FalsePositiveResult>* reuse_fp) {
  RuleVerification v;
  v.incident = incident;
  v.limits = limits;
  v.false_positives = false_positives;
  v.reviews = ReviewRules(schema, active, candidates);
  solver::SupervisorOptions supervisor;
  // The watchdog only catches a solver that ignores its own timeout (Z3 4.8.12 can).
  supervisor.watchdog_ms = std::max<unsigned>(3 * limits.timeout_ms, limits.timeout_ms + 2000);
  solver::SupervisedVerifier checker(schema, limits, supervisor);
  checker.SetBase(base);
  audit::SubmissionOptions options;
  options.false_positives = false_positives;
  options.chain = false;  // below: a rule joins the base when its final verdict is accept
  std::optional<audit::StoreTransitionLog> log;
  if (store) {
    v.log_seen = LogSeen(*store);
    log.emplace(*store);
    if (reuse_fp == nullptr && log->size() > 0) options.log = &*log;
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
      if (reuse_fp != nullptr) {
        const auto it = reuse_fp->find(review.rule.name);
        if (it != reuse_fp->end()) {
          rr.false_positives = it->second;
          audit::DecideVerdict(&rr);
        }
      }
      if (rr.verdict == audit::Verdict::kAccept) {
        checker.AddRule(review.rule);
        base.push_back(review.rule);
      }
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

json::Json DecisionPayload(const RuleReview& r, bool forced, const std::string& author) {
  json::Json payload = json::Json::object();
  if (forced) payload["author"] = author;
  payload["name"] = r.rule.name;
  payload["verdict"] = r.verdict;
  payload["reasons"] = r.reasons;
  return payload;
}

const char* DecisionEvent(const RuleReview& r) {
  return r.verdict == "reject" ? "rule_rejected" : "rule_needs_review";
}

rulebase::NewRule ToNewRule(const RuleReview& r, bool forced, const CommitOptions& options,
                            const RuleVerification& v) {
  rulebase::NewRule n;
  // The override is committed with the rule: a crash leaves both or neither.
  if (forced) n.audit.emplace_back("rule_forced", json::Dump(DecisionPayload(r, true, options.author)));
  n.rule = r.rule;
  n.author = options.author;
  n.incident_id = v.incident;
  n.checks = r.checks;
  for (rulebase::CheckRecord& c : n.checks) c.against_ruleset_id = v.ruleset_id;
  return n;
}

bool Commits(const RuleReview& r, const CommitOptions& options) {
  return r.verdict == "accept" || (options.force && Forceable(r));
}

}  // namespace

RuleVerification VerifyRules(const rulebase::Schema& schema, const rulebase::Store* store,
                             const std::vector<rulebase::Rule>& candidates,
                             std::optional<std::int64_t> incident,
                             const solver::VerifierOptions& limits,
                             const audit::FalsePositivePolicy& false_positives) {
  std::optional<std::int64_t> ruleset;
  std::vector<rulebase::RuleRecord> active;
  std::vector<rulebase::Rule> base;
  if (store) {
    // The head first: a commit between the two reads makes the recorded head older than the
    // rules checked, which only costs a re-check at commit time (never a missed one).
    ruleset = store->HeadRuleSet().id;
    active = store->ActiveRules();
    base = LoadActiveRules(*store);
  }
  RuleVerification v = VerifyAgainst(schema, store, active, std::move(base), candidates, incident,
                                     limits, false_positives, nullptr);
  v.ruleset_id = ruleset;
  return v;
}

CommitResult CommitReviews(rulebase::Store* store, const rulebase::Schema& schema,
                           const RuleVerification& verification, const CommitOptions& options) {
  CommitResult out;
  out.verification = verification;
  std::vector<rulebase::NewRule> to_commit;
  std::vector<std::size_t> index;  // to_commit[k] is verification.reviews[index[k]]
  for (std::size_t i = 0; i < verification.reviews.size(); ++i) {
    const RuleReview& r = verification.reviews[i];
    if (!Commits(r, options)) {
      store->RecordDecision(DecisionEvent(r), json::Dump(DecisionPayload(r, false, options.author)));
      continue;
    }
    to_commit.push_back(ToNewRule(r, r.verdict != "accept", options, verification));
    index.push_back(i);
  }
  if (to_commit.empty()) return out;
  rulebase::CommitGuard guard;
  guard.checked_against = verification.ruleset_id;
  std::optional<RuleVerification> again;
  guard.recheck = [&](const rulebase::RuleSetRecord& head) {
    std::vector<rulebase::Rule> candidates;
    for (std::size_t i : index) candidates.push_back(verification.reviews[i].rule);
    // False positives depend on the log, not the base: scanned again only when the log grew by
    // more than a tenth (or from empty) since the first check.
    const std::int64_t seen = LogSeen(*store);
    const bool log_grew = seen > verification.log_seen + verification.log_seen / 10;
    std::map<std::string, audit::FalsePositiveResult> reuse;
    for (std::size_t i : index) {
      reuse[verification.reviews[i].rule.name] = verification.report.rules[i].false_positives;
    }
    again = VerifyAgainst(schema, store, store->ActiveRules(), LoadActiveRules(*store),
                          candidates, verification.incident, verification.limits,
                          verification.false_positives, log_grew ? nullptr : &reuse);
    again->ruleset_id = head.id;
    rulebase::Recheck recheck;
    std::string summary;
    for (std::size_t k = 0; k < again->reviews.size(); ++k) {
      const RuleReview& r = again->reviews[k];
      const bool was = verification.reviews[index[k]].verdict == "accept";
      std::string line = "'" + r.rule.name + "' ";
      if (Commits(r, options)) {
        recheck.rules.push_back(ToNewRule(r, r.verdict != "accept", options, *again));
        line += r.verdict == "accept" ? (was ? "still accepted" : "now accepted")
                                      : "forced (" + r.verdict + ")";
      } else {
        json::Json payload = DecisionPayload(r, false, options.author);
        payload["base_changed"] = {{"checked_against", verification.ruleset_id.value_or(0)},
                                   {"head", head.id}};
        recheck.audit.emplace_back(DecisionEvent(r), json::Dump(payload));
        line += std::string(r.verdict == "reject" ? "now rejected" : "now needs review") +
                (r.reasons.empty() ? "" : " (" + r.reasons.front() + ")");
      }
      summary += (summary.empty() ? "" : "; ") + line;
    }
    out.recheck = "the base changed (rule set " +
                  std::to_string(verification.ruleset_id.value_or(0)) + ", now " +
                  std::to_string(head.id) + "); checked again: " + summary +
                  (log_grew ? "" : " (false positives: the log did not grow, not scanned again)");
    if (options.all_or_nothing && recheck.rules.size() != candidates.size()) {
      throw rulebase::StoreError(out.recheck + "; nothing was committed");
    }
    return recheck;
  };
  std::vector<std::int64_t> ids;
  try {
    ids = store->AddRules(to_commit, options.note, guard);
  } catch (const rulebase::StoreError& e) {
    throw InputError(e.what());
  }
  out.committed = static_cast<int>(ids.size());
  if (again) {
    out.base_changed = true;
    RuleVerification& v = out.verification;
    for (std::size_t k = 0; k < index.size(); ++k) {
      v.reviews[index[k]] = again->reviews[k];
      v.report.rules[index[k]] = again->report.rules[k];
    }
    v.ruleset_id = again->ruleset_id;
    v.log_seen = again->log_seen;
    v.text = audit::ReportText(v.report, schema);
    // The report is the re-checked one; "base_changed" says why it may differ from a check
    // run alone.
    std::string doc = audit::ReportJson(v.report, schema);  // one object, ending "}\n"
    doc.resize(doc.size() - 2);
    v.json = doc + ",\n \"base_changed\": " + json::Quote(out.recheck) + "}\n";
  }
  return out;
}

CommitResult SubmitRules(rulebase::Store* store, const rulebase::Schema& schema,
                         const std::vector<rulebase::Rule>& candidates,
                         std::optional<std::int64_t> incident, const solver::VerifierOptions& limits,
                         const audit::FalsePositivePolicy& false_positives,
                         const CommitOptions& options) {
  const RuleVerification v =
      VerifyRules(schema, store, candidates, incident, limits, false_positives);
  return CommitReviews(store, schema, v, options);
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
