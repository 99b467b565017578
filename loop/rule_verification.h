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
//      the accepted ones (with `force` also the forceable others) in one transaction; if the
//      head moved since step 2, the rules are checked again against the new head first, in
//      that transaction (rulebase::CommitGuard).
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
  // What the checks saw, so that CommitReviews can tell whether the base moved since: the head
  // rule set (read before the active rules; empty without a store) and the transitions offered
  // to the log so far.
  std::optional<std::int64_t> ruleset_id;
  std::int64_t log_seen = 0;
  // The inputs, so that a commit-time re-check runs the same checks.
  std::optional<std::int64_t> incident;
  solver::VerifierOptions limits;
  audit::FalsePositivePolicy false_positives;
};

// `store` may be null (a check without a database: no active rules, no log); with a store the
// rules are checked against its head rule set (read once, in one go). `limits` bound the
// solver (its timeout also sets the worker's watchdog, with slack). Throws InputError for an
// unknown incident.
RuleVerification VerifyRules(const rulebase::Schema& schema, const rulebase::Store* store,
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
  std::string note;
  // When the base moved and the re-check sends a rule that was to be committed to review or
  // rejects it: false (rbs rule add) commits the others and records the decision, as a run
  // after the other writer would have; true (rbs train --rules) commits nothing and throws.
  bool all_or_nothing = false;
};

struct CommitResult {
  int committed = 0;
  // The verification as it stands after the commit: when the base moved, the rules that were
  // to be committed carry the re-check's verdicts and evidence (text and json rebuilt).
  RuleVerification verification;
  bool base_changed = false;
  // When the base changed: "the base changed (rule set 3, now 5); checked again: ...", one line.
  std::string recheck;
};

// Records a decision (rule_forced, rule_rejected or rule_needs_review) for every rule not
// accepted, then commits the accepted rules (with force: also the forceable others) in one
// transaction. When another writer moved the head since `verification` was made, the rules to
// be committed are verified again against the new head inside the commit's transaction
// (rulebase::CommitGuard), and only what passes again (or is forced) is committed; the
// decisions on the others are written in the same transaction. Throws InputError when the
// store refuses the commit (nothing of it is written then).
CommitResult CommitReviews(rulebase::Store* store, const rulebase::Schema& schema,
                           const RuleVerification& verification, const CommitOptions& options);

// One way in: VerifyRules, then CommitReviews, as `rbs rule add`, `rbs train --rules` and the
// Python RuleBase.add do it.
CommitResult SubmitRules(rulebase::Store* store, const rulebase::Schema& schema,
                         const std::vector<rulebase::Rule>& candidates,
                         std::optional<std::int64_t> incident, const solver::VerifierOptions& limits,
                         const audit::FalsePositivePolicy& false_positives,
                         const CommitOptions& options);

// The rules as `rbs rule list --json` prints them: one JSON array, one line.
std::string RuleListJson(const std::vector<rulebase::RuleRecord>& rules);

}  // namespace rbs::loop
