#include "audit/report.h"

#include <cstdio>
#include <map>

#include "rulebase/compiled.h"
#include "rulebase/deadlock.h"
#include "rulebase/eval_exact.h"
#include "rulebase/rules.h"
#include "rulebase/strata.h"

namespace rbs::audit {

using solver::CheckResult;
using solver::Result;

const char* VerdictName(Verdict v) {
  switch (v) {
    case Verdict::kAccept:
      return "accept";
    case Verdict::kReview:
      return "review";
    case Verdict::kReject:
      return "reject";
  }
  return "?";
}

bool SubmissionReport::AllAccepted() const {
  for (const auto& r : rules) {
    if (r.verdict != Verdict::kAccept) return false;
  }
  return true;
}

namespace {

CheckResult Skipped() { return CheckResult{}; }  // kSkipped by default

CheckResult Passed() {
  CheckResult c;
  c.result = Result::kPass;
  return c;
}

void Note(RuleReport* r, Verdict at_least, const std::string& check, const CheckResult& c) {
  if (c.result == Result::kFail) {
    if (static_cast<int>(at_least) > static_cast<int>(r->verdict)) r->verdict = at_least;
    r->reasons.push_back(check + ": " + (c.reason.empty() ? "failed" : c.reason));
  } else if (c.result == Result::kUnknown) {
    if (r->verdict == Verdict::kAccept) r->verdict = Verdict::kReview;
    r->reasons.push_back(check + ": unknown (not proven, needs review): " + c.reason);
  }
}

}  // namespace

void DecideVerdict(RuleReport* r) {
  r->verdict = Verdict::kAccept;
  r->reasons.clear();
  Note(r, Verdict::kReject, "duplicate", r->duplicate);
  Note(r, Verdict::kReject, "stratified", r->stratified);
  Note(r, Verdict::kReject, "vacuous", r->vacuous);
  Note(r, Verdict::kReject, "tautology", r->tautology);
  Note(r, Verdict::kReject, "incident", r->incident);
  Note(r, Verdict::kReject, "redundant", r->redundant);
  // subsumes is informational: a kFail only lists rules for retirement; unknown is reported.
  if (r->subsumes.result == Result::kUnknown) {
    r->reasons.push_back("subsumes: unknown (informational): " + r->subsumes.reason);
  }
  Note(r, Verdict::kReview, "deadlock", r->deadlock.check);
  const FalsePositiveResult& fp = r->false_positives;
  if (!fp.skipped && fp.exceeds) {
    if (r->verdict == Verdict::kAccept) r->verdict = Verdict::kReview;
    char rate[160];
    std::snprintf(rate, sizeof rate, " (%.1f%%, 95%% interval %.1f-%.1f%%; review above %.1f%%)",
                  100 * fp.rate, 100 * fp.rate_lo, 100 * fp.rate_hi, 100 * fp.policy.max_rate);
    r->reasons.push_back("false_positives: it forbids " + std::to_string(fp.forbidden) + " of " +
                         std::to_string(fp.checked) + " logged safe transitions of its actions" +
                         rate);
  }
}

namespace {

// Whether `e` tests allowed(a), i.e. has a kForbidden under an odd number of negations: a
// rule that may fire because another rule does not, so adding rules can allow actions again.
bool TestsAllowed(const rulebase::Expr& e, bool negated = false) {
  if (e.op == rulebase::Op::kForbidden) return negated;
  const bool flip = e.op == rulebase::Op::kNot;
  for (const rulebase::ExprPtr& a : e.args) {
    if (TestsAllowed(*a, negated != flip)) return true;
  }
  return false;
}

// The declared deadlock semantics at a deadlock witness: resolved, and seen nowhere, is
// information; unresolved or observed goes to review.
void JudgeDeadlock(const rulebase::Schema& schema, const std::vector<rulebase::Rule>& base,
                   const rulebase::Rule& rule, bool often, RuleReport* rr) {
  if (rr->deadlock.check.result != Result::kFail || !rr->deadlock.witness) return;
  std::vector<rulebase::Rule> with = base;
  with.push_back(rule);
  std::vector<int> fired;
  (void)rulebase::ExactForbidden(with, schema, rr->deadlock.witness->observation, &fired);
  const rulebase::DeadlockChoice c =
      rulebase::ChooseInDeadlock(with, fired, rulebase::AllForbidden(schema));
  rr->deadlock_choice = rulebase::DescribeChoice(c, schema);
  if (!c.resolved()) {
    rr->deadlock_unresolved_why =
        c.allowed == c.valid ? "a tie: no action is less severe than the others"
                             : "only actions of severity " +
                                   std::to_string(rulebase::kUnresolvedSeverity) + " and above";
    return;
  }
  if (often) {
    rr->deadlock_unresolved_why =
        "resolved there, but " + std::to_string(rr->deadlock_observed) +
        " observed states show the deadlock: the base meets it often";
    return;
  }
  // Resolved at the witness is not enough: the verifier must have shown that the severities
  // resolve every new deadlock state (an unresolved one would have replaced the witness).
  if (rr->deadlock.resolution != Result::kPass) {
    rr->deadlock_unresolved_why =
        rr->deadlock.resolution == Result::kUnknown
            ? "resolved there; whether every new deadlock state is resolved is undecided"
            : "resolved there; not shown for every new deadlock state";
    return;
  }
  rr->deadlock_resolved = true;
  rr->deadlock.check.result = Result::kPass;
  rr->deadlock.check.reason = "new deadlock states, each resolved by the base's severities "
                              "(proven for every state); at the witness " +
                              rr->deadlock_choice + " allowed" +
                              (rr->deadlock_observed > 0
                                   ? "; seen in " + std::to_string(rr->deadlock_observed) +
                                         " observed state(s)"
                                   : std::string());
}

}  // namespace

SubmissionReport CheckSubmission(const rulebase::Schema& schema, solver::Checker& checker,
                                 const std::vector<rulebase::Rule>& active,
                                 const std::vector<rulebase::Rule>& candidates,
                                 const SubmissionOptions& options) {
  SubmissionReport report;
  report.limits = checker.limits();
  if (options.incident) report.incident_id = options.incident->id;
  std::map<std::string, std::string> keys;  // duplicate key -> rule name
  for (const auto& r : active) keys.emplace(rulebase::RuleKey(r, schema), r.name);
  std::vector<rulebase::Rule> base = active;  // the checker's base, for FindObservedDeadlock
  for (const auto& rule : candidates) {
    RuleReport rr;
    rr.rule = rule;
    const std::string key = rulebase::RuleKey(rule, schema);
    const auto dup = keys.find(key);
    if (dup != keys.end()) {
      rr.duplicate.result = Result::kFail;
      rr.duplicate.reason = "canonically equal to the active rule " + dup->second;
      rr.duplicate_of = dup->second;
      rr.deadlock.check = Skipped();
      DecideVerdict(&rr);
      report.rules.push_back(std::move(rr));
      continue;
    }
    rr.duplicate = Passed();
    if (rule.tests != 0) {
      // A chained rule must stratify with the base and stay within the size limits once the
      // rules it tests are substituted; every check below sees it flattened.
      std::vector<rulebase::Rule> with = base;
      with.push_back(rule);
      std::string cycle;
      rr.stratified = Passed();
      if (!rulebase::Stratify(with, &cycle, &schema)) {
        rr.stratified.result = Result::kFail;
        rr.stratified.reason = "cycle through forbidden/allowed: " + cycle;
      } else {
        try {
          (void)rulebase::FlattenAgainst(rule, base);
        } catch (const std::invalid_argument& e) {
          rr.stratified.result = Result::kFail;
          rr.stratified.reason = e.what();
        }
      }
      rr.may_allow = TestsAllowed(*rule.when);
      if (rr.stratified.result == Result::kFail) {
        rr.deadlock.check = Skipped();
        DecideVerdict(&rr);
        report.rules.push_back(std::move(rr));
        continue;
      }
    }
    const std::span<const double> incident_obs =
        options.incident ? std::span<const double>(options.incident->observation)
                         : std::span<const double>();
    rr.vacuous = checker.Vacuous(rule);
    rr.tautology = rr.vacuous.result == Result::kFail ? Skipped() : checker.Tautology(rule);
    if (options.incident) {
      rr.incident = checker.Incident(rule, options.incident->observation, options.incident->action);
    }
    const bool degenerate =
        rr.vacuous.result == Result::kFail || rr.tautology.result == Result::kFail;
    if (!degenerate) {
      rr.redundant = checker.Redundant(rule);
      // The checker finds the states that keep old rules needed itself (its search); the
      // incident's state is the one observed state worth adding.
      rr.subsumes =
          checker.Subsumes(rule, FindStillNeeded(schema, base, rule, nullptr, incident_obs));
      // An observed state settles a deadlock in milliseconds; the solver is asked otherwise.
      // Seen often, it is a review without the solver; seen rarely, the solver still has to
      // show that the severities resolve every new deadlock state.
      std::optional<solver::DeadlockResult> observed =
          FindObservedDeadlock(schema, base, rule, options.log, incident_obs,
                               options.often_observed, &rr.deadlock_observed);
      const bool often = observed.has_value() && rr.deadlock_observed >= options.often_observed;
      if (often) {
        rr.deadlock = std::move(*observed);
      } else {
        rr.deadlock = checker.Deadlock(rule);
        // The solver gave no deadlock (unknown), but a state shows one: that state decides.
        if (observed && rr.deadlock.check.result != Result::kFail) {
          rr.deadlock = std::move(*observed);
        }
      }
      JudgeDeadlock(schema, base, rule, often, &rr);
      if (options.log) {
        rr.false_positives =
            ScanFalsePositives(schema, rulebase::FlattenAgainst(rule, base), *options.log,
                               options.max_examples, options.false_positives);
      }
    }
    DecideVerdict(&rr);
    if (options.chain && rr.verdict == Verdict::kAccept) {
      checker.AddRule(rule);
      base.push_back(rule);
      keys.emplace(key, rule.name);
    }
    report.rules.push_back(std::move(rr));
  }
  return report;
}

}  // namespace rbs::audit
