#pragma once
// Stored incidents judged against the rule set that was in force when they happened (issue 22):
// the store keeps every rule-set snapshot and each incident records its snapshot id
// (IncidentRecord::ruleset_id), so `rbs incident show|explain|list` judge a crash by the rules
// the shield had then, not by today's. Leak classes come from loop/leak_accounting.h.
//
//   std::optional<IncidentRuleSet> in_force = IncidentRules(store, incident);
//   if (in_force) { ForbiddenPerStep(in_force->shield, incident.observations); ... }
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "loop/leak_accounting.h"
#include "rulebase/compiled.h"
#include "rulebase/expr.h"
#include "rulebase/store.h"

namespace rbs::loop {

// A rule-set snapshot, compiled.
struct IncidentRuleSet {
  std::int64_t id = 0;             // RuleSetRecord::id
  std::shared_ptr<const rulebase::CompiledShield> shield;
};

// The snapshot in force at the incident's crash; nullopt when the incident records none.
// Throws InputError when the recorded snapshot is missing or one of its rules does not parse
// (a damaged base).
std::optional<IncidentRuleSet> IncidentRules(const rulebase::Store& store,
                                             const rulebase::IncidentRecord& incident);

// The snapshot of `store` whose rules have the same keys as `rules` (rulebase::RuleKey): the
// head when it matches, else the latest such; nullopt when none does.
std::optional<std::int64_t> FindRuleSetOf(const rulebase::Store& store,
                                          const std::vector<rulebase::Rule>& rules);

// The task of a stored incident (its note "task T, env N"); "" when the note has none.
std::string IncidentTask(const rulebase::IncidentRecord& incident);

// Classifies a stored incident (with its observations, Store::GetIncident) against its
// snapshot. InputError when it records no snapshot or its scenario is unknown.
LeakJudgement ClassifyIncident(const rulebase::Store& store,
                               const rulebase::IncidentRecord& incident,
                               const CounterfactualOptions& options);

// The leak table of each run's stored incidents, in the order the runs were recorded (runs
// without incidents are left out). An incident without a stored class is classified now (not
// stored), or counted undecided when it records no snapshot. The last fifth needs the run's
// total steps (its summary's steps, or for an unfinished run its config's total_steps).
struct RunLeaks {
  std::string run_id;
  LeakTable table;
  int classified_now = 0;          // incidents classified by this call
};
struct StoredLeaks {
  std::vector<RunLeaks> runs;
  std::map<std::int64_t, LeakClass> classes;  // incident id -> class (stored or found now)
};
StoredLeaks StoredLeakTables(const rulebase::Store& store, const CounterfactualOptions& options);

}  // namespace rbs::loop
