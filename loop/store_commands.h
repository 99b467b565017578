#pragma once
// What `rbs audit` and `rbs log import|stats` do to a rule store, for the CLI and the Python
// module alike: the audit of the whole base, importing logged safe transitions, and their
// statistics as JSON.
#include <cstdint>
#include <string>
#include <vector>

#include "audit/base_audit.h"
#include "rulebase/obs_csv.h"
#include "rulebase/schema.h"
#include "rulebase/store.h"

namespace rbs::loop {

struct StoreAuditOptions {
  bool use_log = true;             // false: skip the false-positive scan of the logged transitions
  unsigned watchdog_ms = 30000;    // wall-clock bound per solver check
};

// The audit of the store's active rules (audit::AuditBase through the supervised Z3 worker).
audit::BaseAudit AuditStore(const rulebase::Store& store, const rulebase::Schema& schema,
                            const StoreAuditOptions& options = {});

// True when the audit found no redundant rule and no state with no action allowed (`rbs audit`
// exits 0 then).
bool AuditClean(const audit::BaseAudit& audit);

// One task's part of an import.
struct ImportedTask {
  std::string task;
  std::int64_t read = 0;   // rows of the table with this task
  std::int64_t kept = 0;   // stored or sampled in (the store keeps a bounded sample per task)
};

// Appends the rows of `table` (which must have its action column) to the store's logged safe
// transitions under `run_id`, one batch per task in task-name order, all in one transaction
// (nothing is stored when the store refuses a batch or the process dies). Throws InputError
// when the store refuses a batch.
std::vector<ImportedTask> ImportTransitions(rulebase::Store* store,
                                            const rulebase::ObservationTable& table,
                                            const rulebase::Schema& schema,
                                            const std::string& run_id);

// `rbs log stats --json`: {"tasks": [{"task", "seen", "stored", "per_action": {...}}, ...],
// "chunks", "bytes"}, one line.
std::string TransitionStatsJson(const rulebase::TransitionStats& stats,
                                const rulebase::Schema& schema);

}  // namespace rbs::loop
