#pragma once
// The audit's view of the rule store (rulebase/store.h): logged transitions as a TransitionLog,
// check results as CheckRecords to commit with a rule, incidents and rule metadata for the
// base audit. cli/ opens the store; these functions only read from it.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "audit/base_audit.h"
#include "audit/report.h"
#include "audit/transitions.h"
#include "rulebase/store.h"

namespace rbs::audit {

// The store's logged safe transitions (every chunk, observations as stored).
class StoreTransitionLog final : public TransitionLog {
 public:
  explicit StoreTransitionLog(const rulebase::Store& store) : store_(store) {}
  void ForEachBatch(const std::function<void(const TransitionBatch&)>& visit) const override;
  std::int64_t size() const override;

 private:
  const rulebase::Store& store_;
};

// The incident check's target: the incident's root-cause step (its observation and action), or
// the last step when it was not analysed. std::nullopt (with *error) when the incident does not
// exist or has no trajectory.
std::optional<IncidentTarget> IncidentTargetFromStore(const rulebase::Store& store,
                                                      std::int64_t id, std::string* error);

// Every check of `report` as a store record (evidence as JSON, Z3 version and limits).
std::vector<rulebase::CheckRecord> CheckRecords(const RuleReport& report,
                                                const solver::Limits& limits,
                                                const rulebase::Schema& schema);

// How many of the most recent incidents AuditInputFromStore loads with their observation.
inline constexpr std::size_t kIncidentPictures = 12;

// Metadata, firing counts and incidents of the store for AuditBase. RuleMeta::forced comes
// from the audit log: a `rule_forced` entry for the rule's name before the `rule_accepted`
// entry that committed its active version.
AuditInput AuditInputFromStore(const rulebase::Store& store,
                               std::vector<rulebase::Rule> active);

}  // namespace rbs::audit
