#include "loop/store_commands.h"

#include <map>

#include "audit/store_bridge.h"
#include "json/json.h"
#include "loop/errors.h"
#include "loop/training_store.h"
#include "solver/supervised.h"

namespace rbs::loop {

audit::BaseAudit AuditStore(const rulebase::Store& store, const rulebase::Schema& schema,
                            const StoreAuditOptions& options) {
  solver::SupervisorOptions supervisor;
  supervisor.watchdog_ms = options.watchdog_ms;
  solver::SupervisedVerifier checker(schema, {}, supervisor);
  audit::AuditInput input = audit::AuditInputFromStore(store, LoadActiveRules(store));
  const audit::StoreTransitionLog log(store);
  if (options.use_log && log.size() > 0) input.log = &log;
  return audit::AuditBase(schema, checker, input);
}

bool AuditClean(const audit::BaseAudit& audit) {
  bool clean = audit.deadlock.check.result == solver::Result::kPass;
  for (const auto& r : audit.rules) clean = clean && r.redundant.result == solver::Result::kPass;
  return clean;
}

std::vector<ImportedTask> ImportTransitions(rulebase::Store* store,
                                            const rulebase::ObservationTable& table,
                                            const rulebase::Schema& schema,
                                            const std::string& run_id) {
  std::map<std::string, rulebase::TransitionRows> by_task;
  const std::size_t dim = static_cast<std::size_t>(schema.size());
  for (int i = 0; i < table.rows; ++i) {
    const auto k = static_cast<std::size_t>(i);
    rulebase::TransitionRows& r = by_task[table.tasks[k]];
    r.run_id = run_id;
    r.task = table.tasks[k];
    r.observations.insert(r.observations.end(), table.observations.begin() + k * dim,
                          table.observations.begin() + (k + 1) * dim);
    r.actions.push_back(table.actions[k]);
    r.episodes.push_back(table.episodes[k]);
    r.steps.push_back(table.steps[k]);
  }
  // One transaction for the whole file: a failure or a crash leaves none of it stored.
  std::vector<rulebase::TransitionRows> batches;
  for (auto& [task, rows] : by_task) batches.push_back(std::move(rows));
  std::vector<std::int64_t> kept;
  try {
    kept = store->AppendTransitions(batches);
  } catch (const rulebase::StoreError& e) {
    throw InputError(e.what());
  }
  std::vector<ImportedTask> out;
  for (std::size_t i = 0; i < batches.size(); ++i) {
    out.push_back({batches[i].task, static_cast<std::int64_t>(batches[i].actions.size()), kept[i]});
  }
  return out;
}

std::string TransitionStatsJson(const rulebase::TransitionStats& stats,
                                const rulebase::Schema& schema) {
  using json::Json;
  Json tasks = Json::array();
  for (const auto& t : stats.tasks) {
    Json per = Json::object();
    for (std::size_t a = 0; a < t.per_action.size(); ++a) per[schema.actions()[a]] = t.per_action[a];
    tasks.push_back({{"task", t.task}, {"seen", t.seen}, {"stored", t.stored}, {"per_action", per}});
  }
  return json::Dump(Json{{"tasks", tasks}, {"chunks", stats.chunks}, {"bytes", stats.bytes}});
}

}  // namespace rbs::loop
