#pragma once
// Submitting rules to a rule base (rules.md sections 2 and 4), as `rbs rule check|add` and the
// Python `RuleBase.check|add` do it:
//
//   1. ReviewRules: the name and duplicate review against the active rules and the rules
//      earlier in the same submission (no solver);
//   2. VerifyRules: every check of rules.md section 4 through the supervised Z3 worker
//      (audit::CheckSubmission); each rule is checked against the active rules and the
//      accepted rules before it in the submission; the report as text and as JSON;
//   3. CommitReviews (`add` only): records a decision for every rule not accepted and commits
//      the accepted ones (with `force` also the forceable others) in one transaction.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "audit/report.h"
#include "rulebase/expr.h"
#include "rulebase/schema.h"
#include "rulebase/store.h"
#include "solver/verifier.h"

namespace rbs::loop {

// The review of one submitted rule; VerifyRules fills in the solver's verdict.
struct RuleReview {
  rulebase::Rule rule;
  std::string verdict = "accept";        // accept | review | reject
  std::vector<std::string> reasons;      // why not accepted, one line each
  std::vector<rulebase::CheckRecord> checks;
};

// The name/duplicate review: a rule whose name is active, or whose actions and condition equal
// an active rule's or an earlier candidate's, is rejected with a "duplicate: ..." reason.
std::vector<RuleReview> ReviewRules(const rulebase::Schema& schema,
                                    const std::vector<rulebase::RuleRecord>& active,
                                    const std::vector<rulebase::Rule>& candidates);

struct RuleVerification {
  std::vector<RuleReview> reviews;   // verdict, reasons and check records per rule
  audit::SubmissionReport report;    // the full report (evidence), same order
  std::string text;                  // audit::ReportText
  std::string json;                  // audit::ReportJson (what `rbs rule check --json` prints)
};

// `store` may be null (a check without a database: no active rules, no log). `limits` bound
// the solver (its timeout also sets the worker's watchdog, with slack). Throws InputError for
// an unknown incident.
RuleVerification VerifyRules(const rulebase::Schema& schema, const rulebase::Store* store,
                             const std::vector<rulebase::RuleRecord>& active,
                             const std::vector<rulebase::Rule>& candidates,
                             std::optional<std::int64_t> incident,
                             const solver::VerifierOptions& limits = {},
                             const audit::FalsePositivePolicy& false_positives = {});

// Whether a rule with this review may be committed with force (everything except a clash with
// an active rule's name or condition, which the store refuses).
bool Forceable(const RuleReview& review);

// What `rbs rule add` commits. `author` is stored with each rule and with a forced decision;
// `note` with the new rule set.
struct CommitOptions {
  bool force = false;
  std::string author = "rbs";
  std::optional<std::int64_t> incident;
  std::string note;
};

// Records a decision (rule_forced, rule_rejected or rule_needs_review) for every rule not
// accepted, then commits the accepted rules (with force: also the forceable others) in one
// transaction. Returns the number of rules committed. Throws InputError when the store refuses
// the commit (nothing of it is written then).
int CommitReviews(rulebase::Store* store, const std::vector<RuleReview>& reviews,
                  const CommitOptions& options);

// The rules as `rbs rule list --json` prints them: one JSON array, one line.
std::string RuleListJson(const std::vector<rulebase::RuleRecord>& rules);

}  // namespace rbs::loop
