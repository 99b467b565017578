#pragma once
// The submission report (rules.md section 4): every check on every submitted rule, with its
// result and evidence, the verdict and why.
//
//   solver::SupervisedVerifier checker(schema);
//   checker.SetBase(active);
//   SubmissionReport r = CheckSubmission(schema, checker, active, candidates, {.log = &log});
//   std::cout << ReportText(r, schema);          // or ReportJson(r, schema)
//
// Checks run cheapest first: duplicate, vacuous, tautology, incident, redundant, subsumes,
// deadlock, false_positives. A duplicate skips the rest; a vacuous or tautological rule skips
// the solver checks after it. Verdicts: reject when duplicate, vacuous, tautology, incident or
// redundant fails; otherwise review when deadlock fails (the rule creates a state where every
// action is forbidden; one that existed before is information), when the false-positive rate
// exceeds its policy (FalsePositivePolicy), or when any check is unknown (unknown is never a
// pass); otherwise accept.
//
// Observed states answer two questions before the checker is asked, exactly confirmed: a
// logged or incident state where the new rule fires and leaves no action allowed that the base
// left one in is a new-deadlock witness (FindObservedDeadlock), and an active rule that is the
// only one forbidding an action in the incident's state is not asked about subsumption
// (FindStillNeeded). The checker then searches concrete states itself (solver/search.h) before
// it asks Z3.
#include <optional>
#include <string>
#include <vector>

#include "audit/transitions.h"
#include "rulebase/expr.h"
#include "rulebase/schema.h"
#include "solver/verifier.h"

namespace rbs::audit {

enum class Verdict : std::uint8_t { kAccept, kReview, kReject };
const char* VerdictName(Verdict v);  // "accept", "review", "reject"

// The root cause of an incident that a submission must cover (`--incident N`).
struct IncidentTarget {
  std::int64_t id = 0;
  std::vector<double> observation;  // the observation before the root-cause action
  int action = -1;                  // schema action index
};

struct SubmissionOptions {
  const TransitionLog* log = nullptr;      // logged safe transitions; nullptr: skipped
  std::optional<IncidentTarget> incident;  // nullptr: the incident check is skipped
  int max_examples = 5;                    // false-positive examples per rule
  FalsePositivePolicy false_positives;     // when false positives send a rule to review
  // Accepted rules of the submission join the checker's base, so later rules of the same file
  // are checked against them (what `rule add` commits). The checker's base changes either way.
  bool chain = true;
  // A new deadlock that the declared semantics resolve in every state is information, unless
  // at least this many observed states (the incident's and the logged ones) show it: then the
  // base meets it often, and it goes to review like an unresolved one.
  int often_observed = 3;
};

struct RuleReport {
  rulebase::Rule rule;
  Verdict verdict = Verdict::kAccept;
  std::vector<std::string> reasons;  // why not accepted, one per failed or unknown check
  solver::CheckResult duplicate, vacuous, tautology, incident, redundant, subsumes;
  // Chaining (rules.md 1.1): fail when the rule, added to the base, closes a cycle through
  // forbidden/allowed (the reason names the rules on it), or grows too large once flattened;
  // pass for a chained rule that fits; skipped for an unchained one.
  solver::CheckResult stratified;
  // The rule tests allowed(a): adding it may allow an action its base forbade before.
  bool may_allow = false;
  // A deadlock witness: what the base's declared semantics (rulebase/deadlock.h) allows there,
  // e.g. "idle, slower (severity 1)". `deadlock_resolved`: the semantics resolves every new
  // deadlock state (the verifier showed it) and fewer than SubmissionOptions::often_observed
  // observed states (the incident, logged transitions) show one, so it is information and the
  // check passes; otherwise it goes to review.
  std::string deadlock_choice;
  bool deadlock_resolved = false;
  int deadlock_observed = 0;  // observed states showing the new deadlock (up to often_observed)
  // When the deadlock goes to review: why the declared semantics did not settle it ("a tie:
  // ...", "seen in an observed state", "not shown for every new deadlock state").
  std::string deadlock_unresolved_why;
  solver::DeadlockResult deadlock;
  FalsePositiveResult false_positives;
  std::string duplicate_of;  // the active rule it duplicates
};

struct SubmissionReport {
  std::vector<RuleReport> rules;
  solver::Limits limits;  // Z3 version and limits the results were obtained under
  std::optional<std::int64_t> incident_id;
  // True when every rule was accepted (exit status 0 of `rule check` / `rule add`).
  bool AllAccepted() const;
};

// Runs every check on `candidates` (checked against `schema`) against `active`, which must be
// the checker's base. Never throws for bad rules; unknowns become `review`.
SubmissionReport CheckSubmission(const rulebase::Schema& schema, solver::Checker& checker,
                                 const std::vector<rulebase::Rule>& active,
                                 const std::vector<rulebase::Rule>& candidates,
                                 const SubmissionOptions& options = {});

// The verdict from the check results (exposed for tests).
void DecideVerdict(RuleReport* report);

// Human-readable report (the default output of `rbs rule check|add`).
std::string ReportText(const SubmissionReport& report, const rulebase::Schema& schema);
// The JSON shape of rules.md section 4 (plus keys: "reason" per check, "limits", "incident",
// "fired" with the witness, "ms").
std::string ReportJson(const SubmissionReport& report, const rulebase::Schema& schema);

// A feature-name -> value JSON object for an observation (deadlock witnesses). Absent slots
// (present == 0) are left out to keep it readable.
std::string ObservationJson(const rulebase::Schema& schema, const std::vector<double>& obs);

}  // namespace rbs::audit
