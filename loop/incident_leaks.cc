#include "loop/incident_leaks.h"

#include <map>

#include "json/json.h"
#include "loop/errors.h"
#include "loop/incident_replay.h"
#include "rulebase/rules.h"

namespace rbs::loop {
namespace {

// `key` of a JSON object text as an integer (a number or a string of digits); 0 when absent.
std::int64_t IntField(const std::string& text, const char* key) {
  std::string error;
  const std::optional<json::Json> doc = json::Parse(text, &error);
  if (!doc || !doc->is_object() || !doc->contains(key)) return 0;
  const json::Json& v = (*doc)[key];
  try {
    if (v.is_string()) return std::stoll(v.get<std::string>());
    if (v.is_number_integer()) return v.get<std::int64_t>();
  } catch (const std::exception&) {
  }
  return 0;
}

// The steps a run took (its summary, as the training summary's last fifth counts them), or for
// an unfinished run the steps it was configured for; 0 unknown.
std::int64_t RunTotalSteps(const rulebase::RunRecord& run) {
  const std::int64_t steps = IntField(run.summary_json, "steps");
  return steps > 0 ? steps : IntField(run.config_json, "total_steps");
}

}  // namespace

std::optional<IncidentRuleSet> IncidentRules(const rulebase::Store& store,
                                             const rulebase::IncidentRecord& incident) {
  if (!incident.ruleset_id) return std::nullopt;
  const std::string where = "incident " + std::to_string(incident.id) + ": rule set " +
                            std::to_string(*incident.ruleset_id);
  const std::optional<std::vector<rulebase::RuleRecord>> records =
      store.RuleSetRules(*incident.ruleset_id);
  if (!records) throw InputError(where + " is not in " + store.path());
  std::vector<rulebase::Rule> rules;
  for (const rulebase::RuleRecord& rec : *records) {
    rulebase::RuleParseResult r =
        rulebase::ParseRules(rec.canonical, store.path() + ":" + rec.name, store.schema());
    if (!r.ok() || r.rules.size() != 1) {
      throw InputError(where + ": stored rule '" + rec.name + "' does not parse: " +
                       r.ErrorText());
    }
    rules.push_back(std::move(r.rules[0]));
  }
  return IncidentRuleSet{
      .id = *incident.ruleset_id,
      .shield = rulebase::CompiledShield::Compile(store.schema(), std::move(rules))};
}

std::optional<std::int64_t> FindRuleSetOf(const rulebase::Store& store,
                                          const std::vector<rulebase::Rule>& rules) {
  std::vector<std::string> keys;
  keys.reserve(rules.size());
  for (const rulebase::Rule& r : rules) keys.push_back(rulebase::RuleKey(r, store.schema()));
  return store.FindRuleSet(keys);
}

std::string IncidentTask(const rulebase::IncidentRecord& incident) {
  const std::string& note = incident.note;
  if (note.rfind("task ", 0) != 0) return "";
  return note.substr(5, note.find(',') == std::string::npos ? std::string::npos
                                                            : note.find(',') - 5);
}

LeakJudgement ClassifyIncident(const rulebase::Store& store,
                               const rulebase::IncidentRecord& incident,
                               const CounterfactualOptions& options) {
  const std::optional<IncidentRuleSet> in_force = IncidentRules(store, incident);
  if (!in_force) {
    throw InputError("incident " + std::to_string(incident.id) +
                     ": the rule set in force at the crash is not recorded");
  }
  sim::World world = IncidentWorld(incident);
  world.Reset(incident.seed);
  return ClassifyLeak(world, incident.actions, incident.observations, in_force->shield, options);
}

StoredLeaks StoredLeakTables(const rulebase::Store& store, const CounterfactualOptions& options) {
  StoredLeaks out;
  std::map<std::string, std::vector<LeakRecord>> by_run;
  std::map<std::string, int> classified_now;
  std::map<std::string, double> seconds;
  std::map<std::string, std::int64_t> simulated;
  for (const rulebase::IncidentRecord& listed : store.ListIncidents()) {
    LeakRecord r{.task = IncidentTask(listed), .train_step = listed.train_step};
    if (std::optional<LeakClass> c = LeakClassFromName(listed.leak_class)) {
      r.leak_class = *c;
    } else if (listed.ruleset_id) {
      const std::optional<rulebase::IncidentRecord> full = store.GetIncident(listed.id);
      const LeakJudgement j = ClassifyIncident(store, *full, options);
      r.leak_class = j.leak_class;
      ++classified_now[listed.run_id];
      seconds[listed.run_id] += j.ms / 1000.0;
      simulated[listed.run_id] +=
          j.cause.rollout_steps + static_cast<std::int64_t>(j.cause.valid_actions.size());
    }
    out.classes[listed.id] = r.leak_class;
    by_run[listed.run_id].push_back(std::move(r));
  }
  std::map<std::string, bool> done;
  const auto add = [&](const std::string& id, std::int64_t total) {
    auto it = by_run.find(id);
    if (it == by_run.end() || done[id]) return;
    done[id] = true;
    RunLeaks r{.run_id = id, .table = BuildLeakTable(it->second, total),
               .classified_now = classified_now[id]};
    r.table.seconds = seconds[id];
    r.table.simulated_steps = simulated[id];
    out.runs.push_back(std::move(r));
  };
  for (const rulebase::RunRecord& run : store.ListRuns()) add(run.id, RunTotalSteps(run));
  for (const auto& [id, records] : by_run) add(id, 0);  // incidents of an unrecorded run
  return out;
}

}  // namespace rbs::loop
