// Text and JSON renderings of the submission report.
#include <cstdio>
#include <set>
#include <sstream>
#include <string>

#include "audit/format_util.h"
#include "audit/report.h"
#include "json/json.h"
#include "rulebase/deadlock.h"

namespace rbs::audit {

using solver::CheckResult;
using solver::Result;

namespace {

using detail::Join;
using detail::JsonStrings;

// Whether flat feature i belongs to an absent slot of a group.
bool InAbsentSlot(const rulebase::Schema& schema, const std::vector<double>& obs, int i) {
  for (size_t r = 0; r < schema.rows().size(); ++r) {
    const auto& row = schema.rows()[r];
    if (!row.quantifiable) continue;
    const int present = schema.FieldIndex(static_cast<int>(r), "present");
    for (int slot = 0; slot < row.slots; ++slot) {
      const int begin = schema.Offset(static_cast<int>(r), slot, 0);
      if (i >= begin && i < begin + static_cast<int>(row.fields.size())) {
        return present >= 0 && obs[schema.Offset(static_cast<int>(r), slot, present)] <= 0.5;
      }
    }
  }
  return false;
}

std::string CheckJson(const CheckResult& c, const std::string& extra = "") {
  std::string s = "{\"result\": " + json::Quote(solver::ResultName(c.result));
  if (c.result != Result::kSkipped) s += ", \"ms\": " + json::Number(c.ms);
  s += extra;
  if (!c.reason.empty()) s += ", \"reason\": " + json::Quote(c.reason);
  if (c.rlimit_used > 0) s += ", \"rlimit_used\": " + std::to_string(c.rlimit_used);
  if (c.fallback_used) s += ", \"fallback\": true";
  if (!c.method.empty()) s += ", \"by\": " + json::Quote(c.method);
  return s + "}";
}

std::string FalsePositivesJson(const rulebase::Schema& schema, const FalsePositiveResult& fp) {
  const char* result = fp.skipped ? "skipped" : fp.exceeds ? "fail" : "pass";
  std::string s = "{\"result\": " + json::Quote(result) +
                  ", \"checked\": " + std::to_string(fp.checked) +
                  ", \"forbidden\": " + std::to_string(fp.forbidden);
  if (!fp.skipped) {
    s += ", \"rate\": " + json::Number(fp.rate) + ", \"ci95\": [" + json::Number(fp.rate_lo) +
         ", " + json::Number(fp.rate_hi) + "], \"logged\": " + std::to_string(fp.logged) +
         ", \"fires_on\": " + std::to_string(fp.fires_on) +
         ", \"policy\": {\"max_rate\": " + json::Number(fp.policy.max_rate) +
         ", \"min_sample\": " + std::to_string(fp.policy.min_sample) + "}";
    s += ", \"ms\": " + json::Number(fp.ms);
  }
  s += ", \"examples\": [";
  for (size_t i = 0; i < fp.examples.size(); ++i) {
    const auto& e = fp.examples[i];
    s += std::string(i ? ", " : "") + "{\"run\": " + json::Quote(e.ref.run) +
         ", \"episode\": " + std::to_string(e.ref.episode) +
         ", \"step\": " + std::to_string(e.ref.step) + ", \"task\": " + json::Quote(e.ref.task) +
         ", \"action\": " + json::Quote(schema.actions()[e.action]) +
         ", \"depth\": " + json::Number(e.depth) + "}";
  }
  return s + "]}";
}

std::string RuleJson(const RuleReport& r, const rulebase::Schema& schema) {
  std::vector<std::string> actions;
  for (int a : r.rule.actions) actions.push_back(schema.actions()[a]);
  std::string s = "{\"name\": " + json::Quote(r.rule.name) +
                  ", \"actions\": " + JsonStrings(actions) +
                  ", \"verdict\": " + json::Quote(VerdictName(r.verdict)) +
                  ", \"reasons\": " + JsonStrings(r.reasons) +
                  ", \"class\": " + json::Quote(r.rule.mistake_class) + ",\n  \"checks\": {";
  s +=
      "\"duplicate\": " +
      CheckJson(r.duplicate,
                r.duplicate_of.empty() ? "" : ", \"duplicate_of\": " + json::Quote(r.duplicate_of));
  s += ",\n    \"stratified\": " + CheckJson(r.stratified);
  s += ",\n    \"vacuous\": " + CheckJson(r.vacuous);
  s += ",\n    \"tautology\": " + CheckJson(r.tautology);
  s += ",\n    \"incident\": " + CheckJson(r.incident);
  s += ",\n    \"redundant\": " +
       CheckJson(r.redundant, ", \"implied_by\": " + JsonStrings(r.redundant.rules));
  s += ",\n    \"subsumes\": {\"rules\": " + JsonStrings(r.subsumes.rules) +
       ", \"result\": " + json::Quote(solver::ResultName(r.subsumes.result)) +
       ", \"ms\": " + json::Number(r.subsumes.ms) + "}";
  std::string witness = ", \"witness\": null";
  if (r.deadlock.witness) {
    std::string fired_json = "{";
    for (size_t a = 0; a < r.deadlock.witness->fired.size(); ++a) {
      fired_json += std::string(a ? ", " : "") + json::Quote(schema.actions()[a]) + ": " +
                    json::Quote(r.deadlock.witness->fired[a]);
    }
    witness = ", \"witness\": " + ObservationJson(schema, r.deadlock.witness->observation) +
              ", \"fired\": " + fired_json +
              "}, \"exact\": " + (r.deadlock.witness->exact ? "true" : "false");
    witness += ", \"choice\": " + json::Quote(r.deadlock_choice) +
               ", \"resolved\": " + (r.deadlock_resolved ? "true" : "false") +
               ", \"resolution\": " + json::Quote(solver::ResultName(r.deadlock.resolution));
    if (!r.deadlock_unresolved_why.empty()) {
      witness += ", \"unresolved_why\": " + json::Quote(r.deadlock_unresolved_why);
    }
  }
  if (r.deadlock.existing) {
    // Information: a state every action was already forbidden in before the rule.
    std::string fired_json = "{";
    for (size_t a = 0; a < r.deadlock.existing->fired.size(); ++a) {
      fired_json += std::string(a ? ", " : "") + json::Quote(schema.actions()[a]) + ": " +
                    json::Quote(r.deadlock.existing->fired[a]);
    }
    witness += ", \"existing\": {\"witness\": " +
               ObservationJson(schema, r.deadlock.existing->observation) +
               ", \"fired\": " + fired_json + "}}";
  } else {
    witness += ", \"existing\": null";
  }
  s += ",\n    \"deadlock\": " + CheckJson(r.deadlock.check, witness);
  s += ",\n    \"false_positives\": " + FalsePositivesJson(schema, r.false_positives);
  return s + "}}";
}

// One check: its result (`shown` instead when given), time, evidence and how it was answered.
std::string Line(const std::string& check, const CheckResult& c, const std::string& evidence,
                 const char* shown = nullptr) {
  char b[160];
  std::snprintf(b, sizeof b, "  %-16s %-8s", check.c_str(),
                shown != nullptr ? shown : solver::ResultName(c.result));
  std::string s = b;
  if (c.result != Result::kSkipped) {
    std::snprintf(b, sizeof b, " %8.1f ms", c.ms);
    s += b;
  }
  if (!evidence.empty()) s += "  " + evidence;
  if (c.result != Result::kSkipped && !c.method.empty()) s += "  (by " + c.method + ")";
  return s + "\n";
}

// What to do about a verdict's reason ("deadlock: ..." -> the next step), docs/rules.md.
std::string NextStep(const std::string& why) {
  const std::string check = why.substr(0, why.find(':'));
  if (why.find(": unknown") != std::string::npos) {
    return "the solver could not decide: simplify the condition (fewer products), or raise "
           "--timeout-ms; the watchdog bounds each check";
  }
  if (check == "duplicate") return "nothing to add: the active rule says the same";
  if (check == "stratified") {
    return "break the cycle: a rule may not test an action whose rules test its own";
  }
  if (check == "vacuous") {
    return "the condition never holds in the schema's ranges: check constants and units";
  }
  if (check == "tautology") {
    return "it would forbid its actions everywhere: add the guard that makes it specific";
  }
  if (check == "incident") {
    return "it does not fire on the incident's state: widen it, or submit it without "
           "--incident";
  }
  if (check == "redundant") {
    return "not needed: the rules named above already forbid it wherever it fires";
  }
  if (check == "deadlock") {
    return "narrow the rule (a task guard, a tighter threshold), give the rule whose action "
           "should be kept a lower severity, or commit with --force if the deadlock is real";
  }
  if (check == "false_positives") {
    return "narrow it so that the examples above are outside (rbs log show RUN EPISODE STEP "
           "shows one), or raise --fp-max-rate with a reason";
  }
  return "";
}

std::string WitnessText(const rulebase::Schema& schema, const solver::DeadlockWitness& w) {
  std::string s = "      witness:";
  for (int i = 0; i < schema.size(); ++i) {
    if (InAbsentSlot(schema, w.observation, i)) continue;
    s += " " + schema.flat()[i].name + "=" + json::Number(w.observation[i]);
  }
  s += "\n      fired:";
  for (size_t a = 0; a < w.fired.size(); ++a) s += " " + schema.actions()[a] + "<-" + w.fired[a];
  return s + (w.exact ? "\n" : " (double rounding of the exact model; re-check)\n");
}

std::string RuleText(const RuleReport& r, const rulebase::Schema& schema) {
  std::string s = "rule " + r.rule.name + " (forbid " +
                  detail::ActionNames(schema, r.rule.actions, ", ") + "): " +
                  VerdictName(r.verdict) + "\n";
  s += Line("duplicate", r.duplicate, r.duplicate_of.empty() ? "" : "same as " + r.duplicate_of);
  if (r.stratified.result != solver::Result::kSkipped) {
    s += Line("stratified", r.stratified, r.stratified.reason);
  }
  if (r.may_allow) {
    s += "  note: it tests allowed(...): adding a rule for that action can allow what this rule "
         "forbids\n";
  }
  s += Line("vacuous", r.vacuous, "");
  s += Line("tautology", r.tautology, "");
  s += Line("incident", r.incident, r.incident.reason);
  s += Line("redundant", r.redundant,
            r.redundant.rules.empty() ? "" : "implied by " + Join(r.redundant.rules));
  // Information, not a failure: the rules it makes redundant, which may be retired.
  s += Line("subsumes", r.subsumes,
            r.subsumes.rules.empty()
                ? "none"
                : Join(r.subsumes.rules) +
                      " (candidates for retirement: redundant once it is in; rbs rule retire "
                      "NAME --why ...)",
            r.subsumes.result == Result::kFail ? "info" : nullptr);
  s += Line("deadlock", r.deadlock.check,
            r.deadlock.check.result == Result::kFail ? "every action forbidden in:" : "");
  if (r.deadlock.witness) {
    if (r.deadlock_resolved) s += "                   " + r.deadlock.check.reason + ", in:\n";
    s += WitnessText(schema, *r.deadlock.witness);
    if (!r.deadlock_choice.empty() && !r.deadlock_resolved) {
      s += "                   the base's severities allow there: " + r.deadlock_choice + " (" +
           (r.deadlock_unresolved_why.empty() ? std::string("not resolved")
                                              : r.deadlock_unresolved_why) +
           ")\n";
    }
  }
  if (r.deadlock.existing) {
    s += "                   (information: every action was already forbidden before this rule "
         "in states like:)\n" +
         WitnessText(schema, *r.deadlock.existing);
  }
  const FalsePositiveResult& fp = r.false_positives;
  char b[200];
  if (fp.skipped) {
    const bool degenerate =
        r.vacuous.result == Result::kFail || r.tautology.result == Result::kFail;
    const bool not_checked = r.duplicate.result == Result::kFail ||
                             r.stratified.result == Result::kFail;
    s += std::string("  false_positives  skipped   (") +
         (degenerate     ? "not scanned: the condition is vacuous or a tautology"
          : not_checked ? "not scanned: the rule was not checked further"
                        : "no logged transitions") +
         ")\n";
  } else {
    std::snprintf(b, sizeof b,
                  "  false_positives  %-8s %8.1f ms  %lld of %lld logged safe transitions of "
                  "its actions forbidden: %.1f%% (95%% %.1f-%.1f%%; review above %.1f%% on >= "
                  "%lld)\n",
                  fp.exceeds ? "fail" : "pass", fp.ms, static_cast<long long>(fp.forbidden),
                  static_cast<long long>(fp.checked), 100 * fp.rate, 100 * fp.rate_lo,
                  100 * fp.rate_hi, 100 * fp.policy.max_rate,
                  static_cast<long long>(fp.policy.min_sample));
    s += b;
    std::snprintf(b, sizeof b, "                   it fires on %lld of %lld logged states\n",
                  static_cast<long long>(fp.fires_on), static_cast<long long>(fp.logged));
    s += b;
    if (!fp.examples.empty()) {
      s += "                   the deepest (depth: how far inside the condition the state lies, "
           "in its comparisons' units; rbs log show RUN EPISODE STEP shows one):\n";
    }
    for (const auto& e : fp.examples) {
      std::snprintf(b, sizeof b, " (depth %.2f)", e.depth);
      s += "      run " + e.ref.run + " episode " + std::to_string(e.ref.episode) + " step " +
           std::to_string(e.ref.step) + " task " + e.ref.task + " action " +
           schema.actions()[e.action] + b + "\n";
    }
  }
  std::set<std::string> told;
  for (const auto& why : r.reasons) {
    s += "  why: " + why + "\n";
    const std::string next = NextStep(why);
    if (!next.empty() && told.insert(next).second) s += "  next: " + next + "\n";
  }
  return s;
}

}  // namespace

std::string ObservationJson(const rulebase::Schema& schema, const std::vector<double>& obs) {
  std::string s = "{";
  bool first = true;
  for (int i = 0; i < schema.size() && i < static_cast<int>(obs.size()); ++i) {
    if (InAbsentSlot(schema, obs, i)) continue;
    s += std::string(first ? "" : ", ") + json::Quote(schema.flat()[i].name) + ": " +
         json::Number(obs[i]);
    first = false;
  }
  return s + "}";
}

std::string ReportJson(const SubmissionReport& report, const rulebase::Schema& schema) {
  std::string s = "{\"rules\": [";
  for (size_t i = 0; i < report.rules.size(); ++i) {
    s += (i ? ",\n " : "") + RuleJson(report.rules[i], schema);
  }
  const auto& l = report.limits;
  s += "],\n \"incident\": " +
       (report.incident_id ? std::to_string(*report.incident_id) : std::string("null"));
  s += ",\n \"limits\": {\"z3_version\": " + json::Quote(l.z3_version) +
       ", \"rlimit\": " + std::to_string(l.rlimit) +
       ", \"fallback_rlimit\": " + std::to_string(l.fallback_rlimit) +
       ", \"timeout_ms\": " + std::to_string(l.timeout_ms) +
       ", \"watchdog_ms\": " + std::to_string(l.watchdog_ms) +
       ", \"symmetry_reduction\": " + (l.symmetry_reduction ? "true" : "false") + "}}\n";
  return s;
}

std::string ReportText(const SubmissionReport& report, const rulebase::Schema& schema) {
  std::string s;
  for (const auto& r : report.rules) s += RuleText(r, schema) + "\n";
  int accepted = 0;
  for (const auto& r : report.rules) accepted += r.verdict == Verdict::kAccept ? 1 : 0;
  const auto& l = report.limits;
  s += std::to_string(accepted) + " of " + std::to_string(report.rules.size()) +
       " rules accepted.  Z3 " + l.z3_version + ", rlimit " + std::to_string(l.rlimit) +
       ", fallback rlimit " + std::to_string(l.fallback_rlimit) + ", watchdog " +
       std::to_string(l.watchdog_ms) + " ms, slot symmetry " +
       (l.symmetry_reduction ? "on" : "off") + "\n";
  return s;
}

}  // namespace rbs::audit
