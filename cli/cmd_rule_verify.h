#pragma once
// The verification step of `rbs rule check|add`: every check of rules.md section 4 through the
// supervised Z3 worker (audit::CheckSubmission), on top of the name/duplicate review of
// cmd_rule_common.h. Each rule is checked against the active rules and the accepted rules
// before it in the file.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "audit/report.h"
#include "cli/cmd_rule_common.h"
#include "rulebase/store.h"
#include "solver/verifier.h"

namespace rbs::cli {

struct RuleVerification {
  std::vector<RuleReview> reviews;   // verdict, reasons and check records per rule
  audit::SubmissionReport report;    // the full report (evidence), same order
  std::string text;                  // ReportText
  std::string json;                  // ReportJson
};

// `store` may be null (`rule check` without a database: no active rules, no log). `limits`
// bound the solver (its timeout also sets the worker's watchdog, with slack). Throws
// UsageError for an unknown incident.
RuleVerification VerifyRules(const rulebase::Schema& schema, const rulebase::Store* store,
                             const std::vector<rulebase::RuleRecord>& active,
                             const std::vector<rulebase::Rule>& candidates,
                             std::optional<std::int64_t> incident,
                             const solver::VerifierOptions& limits = {},
                             const audit::FalsePositivePolicy& false_positives = {});

// Whether a rule with this review may be committed with --force (everything except a clash
// with an active rule's name or condition, which the store refuses).
bool Forceable(const RuleReview& review);

}  // namespace rbs::cli
