#pragma once
// The audit of the whole rule base (`rbs audit`): per rule its provenance, firings, false
// positives on the current log and whether the other rules imply it; which rules could be
// retired together; whether some state leaves no action allowed (with the witness); the
// incidents by mistake class, explained or not; the number of rules over time.
//
// The store's records come in as plain structs (cli/ reads them from the store), so the audit
// does not depend on the store's layout. Pictures: cli/ may pass an SvgRenderer that draws an
// observation (the sim's renderer); without one the HTML shows the witness as a table.
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "audit/transitions.h"
#include "rulebase/expr.h"
#include "rulebase/schema.h"
#include "solver/verifier.h"

namespace rbs::audit {

// What the store knows about an active rule.
struct RuleMeta {
  std::string name;
  std::string author;
  std::optional<std::int64_t> incident;  // the incident it was added for
  std::string added;                     // ISO 8601 time, sorts chronologically
  std::int64_t firings = 0;              // times it blocked an action
  bool forced = false;                   // entered with --force
};

// What the store knows about an incident.
struct IncidentSummary {
  std::int64_t id = 0;
  std::string task;
  std::string mistake_class;  // "" when unexplained
  bool explained = false;
  std::vector<std::string> rules;  // rules that explain it
  std::int64_t crash_step = 0;
  std::int64_t root_cause_step = -1;  // -1 when unexplained
  // The observation before the root-cause action (before the crashing one when unexplained);
  // empty when not loaded (AuditInputFromStore loads the most recent incidents only).
  std::vector<double> observation;
};

struct AuditInput {
  std::vector<rulebase::Rule> active;
  std::vector<RuleMeta> meta;  // by name; missing entries are shown empty
  std::vector<IncidentSummary> incidents;
  const TransitionLog* log = nullptr;  // nullptr: no false-positive column
};

struct RuleAudit {
  rulebase::Rule rule;
  RuleMeta meta;
  FalsePositiveResult false_positives;
  solver::CheckResult redundant;  // fail = implied by the other active rules
};

struct ClassSummary {
  std::string mistake_class;  // "" = unexplained
  int incidents = 0;
  std::vector<std::string> rules;  // the rules that explain them (sorted, unique)
};

struct BaseAudit {
  std::vector<RuleAudit> rules;        // in the order of `active`
  std::vector<std::string> retirable;  // a set that can be retired together, newest first
  solver::DeadlockResult deadlock;
  std::vector<ClassSummary> classes;  // mistake_class.h order, then other, then unexplained
  std::vector<IncidentSummary> recent;  // incidents with an observation, newest first
  std::vector<std::pair<std::string, int>> over_time;  // (added time, active rules after it)
  solver::Limits limits;
};

// Audits `input.active` with `checker`. The checker's base is `input.active` afterwards.
BaseAudit AuditBase(const rulebase::Schema& schema, solver::Checker& checker,
                    const AuditInput& input);

// Draws an observation as a standalone <svg> element (e.g. the sim's renderer, wired in cli/).
using SvgRenderer = std::function<std::string(std::span<const double> observation)>;

std::string AuditText(const BaseAudit& audit, const rulebase::Schema& schema);
std::string AuditJson(const BaseAudit& audit, const rulebase::Schema& schema);
// A self-contained HTML page (inline CSS and SVG, no external resources).
std::string AuditHtml(const BaseAudit& audit, const rulebase::Schema& schema,
                      const SvgRenderer& render = nullptr);

}  // namespace rbs::audit
