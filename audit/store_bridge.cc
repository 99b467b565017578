#include "audit/store_bridge.h"

#include <algorithm>
#include <limits>
#include <map>
#include <set>

#include "json/json.h"

namespace rbs::audit {

void StoreTransitionLog::ForEachBatch(
    const std::function<void(const TransitionBatch&)>& visit) const {
  store_.ForEachTransitionChunk(0, [&](const rulebase::TransitionChunk& c) {
    TransitionBatch b;
    b.count = c.rows;
    b.observations = c.observations;
    b.actions = c.actions;
    b.ref = [&c](int i) {
      TransitionRef r;
      r.run = c.run_id;
      r.task = c.task;
      if (i < static_cast<int>(c.episodes.size())) r.episode = c.episodes[i];
      if (i < static_cast<int>(c.steps.size())) r.step = c.steps[i];
      return r;
    };
    visit(b);
  });
}

std::int64_t StoreTransitionLog::size() const {
  std::int64_t n = 0;
  for (const auto& t : store_.GetTransitionStats().tasks) n += t.stored;
  return n;
}

std::optional<IncidentTarget> IncidentTargetFromStore(const rulebase::Store& store,
                                                      std::int64_t id, std::string* error) {
  const auto incident = store.GetIncident(id);
  if (!incident) {
    *error = "--incident " + std::to_string(id) + ": no such incident in " + store.path();
    return std::nullopt;
  }
  if (incident->actions.empty() || incident->observations.size() != incident->actions.size()) {
    *error = "--incident " + std::to_string(id) + ": the incident has no trajectory";
    return std::nullopt;
  }
  const std::int64_t last = static_cast<std::int64_t>(incident->actions.size()) - 1;
  const std::int64_t step =
      incident->root_cause_step >= 0 && incident->root_cause_step <= last
          ? incident->root_cause_step
          : last;
  return IncidentTarget{id, incident->observations[step], incident->actions[step]};
}

namespace {

std::string Strings(const std::vector<std::string>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + json::Quote(v[i]);
  return s + "]";
}

rulebase::CheckRecord Record(const std::string& kind, const solver::CheckResult& c,
                             const std::string& evidence, const std::string& version,
                             const std::string& limits) {
  rulebase::CheckRecord r;
  r.kind = kind;
  r.result = solver::ResultName(c.result);
  r.ms = c.ms;
  std::string e = "{\"reason\": " + json::Quote(c.reason) + ", \"rlimit_used\": " +
                  std::to_string(c.rlimit_used) + ", \"fallback\": " +
                  (c.fallback_used ? "true" : "false");
  if (!evidence.empty()) e += ", " + evidence;
  r.evidence_json = e + "}";
  r.solver_version = version;
  r.limits_json = limits;
  return r;
}

}  // namespace

std::vector<rulebase::CheckRecord> CheckRecords(const RuleReport& rr, const solver::Limits& l,
                                                const rulebase::Schema& schema) {
  const std::string version = "z3 " + l.z3_version;
  const std::string limits =
      "{\"rlimit\": " + std::to_string(l.rlimit) + ", \"fallback_rlimit\": " +
      std::to_string(l.fallback_rlimit) + ", \"timeout_ms\": " + std::to_string(l.timeout_ms) +
      ", \"watchdog_ms\": " + std::to_string(l.watchdog_ms) + ", \"symmetry_reduction\": " +
      (l.symmetry_reduction ? "true" : "false") + "}";
  std::vector<rulebase::CheckRecord> out;
  out.push_back(Record("duplicate", rr.duplicate, "", "", "{}"));
  out.push_back(Record("vacuous", rr.vacuous, "", version, limits));
  out.push_back(Record("tautology", rr.tautology, "", version, limits));
  out.push_back(Record("incident", rr.incident, "", "", "{}"));
  out.push_back(Record("redundant", rr.redundant, "\"implied_by\": " + Strings(rr.redundant.rules),
                       version, limits));
  out.push_back(Record("subsumes", rr.subsumes, "\"rules\": " + Strings(rr.subsumes.rules),
                       version, limits));
  std::string witness = "\"witness\": null";
  if (rr.deadlock.witness) {
    witness = "\"witness\": " + ObservationJson(schema, rr.deadlock.witness->observation) +
              ", \"fired\": " + Strings(rr.deadlock.witness->fired);
  }
  out.push_back(Record("deadlock", rr.deadlock.check, witness, version, limits));
  const FalsePositiveResult& fp = rr.false_positives;
  solver::CheckResult fpc;
  fpc.result = fp.skipped ? solver::Result::kSkipped
               : fp.exceeds ? solver::Result::kFail
                                  : solver::Result::kPass;
  fpc.ms = fp.ms;
  out.push_back(Record("false_positives", fpc,
                       "\"checked\": " + std::to_string(fp.checked) + ", \"forbidden\": " +
                           std::to_string(fp.forbidden),
                       "", "{}"));
  return out;
}

namespace {

// The rule versions committed past a review or reject verdict. Whoever commits with --force
// records `rule_forced` {"name": N, ...} before the store's `rule_accepted` {"name": N,
// "version_id": V, ...} of the same commit; an accept without a pending override is not forced.
std::set<std::int64_t> ForcedVersions(const rulebase::Store& store) {
  std::set<std::int64_t> forced;
  std::set<std::string> pending;
  for (const rulebase::AuditEvent& e : store.AuditLog(std::numeric_limits<std::int64_t>::max())) {
    if (e.event != "rule_forced" && e.event != "rule_accepted") continue;
    std::string error;
    const std::optional<json::Json> payload = json::Parse(e.payload_json, &error);
    const json::Json* name = payload ? json::Find(*payload, "name") : nullptr;
    if (name == nullptr || !name->is_string()) continue;
    if (e.event == "rule_forced") {
      pending.insert(name->get<std::string>());
      continue;
    }
    const json::Json* version = json::Find(*payload, "version_id");
    if (pending.erase(name->get<std::string>()) > 0 && version != nullptr &&
        version->is_number()) {
      forced.insert(version->get<std::int64_t>());
    }
  }
  return forced;
}

}  // namespace

AuditInput AuditInputFromStore(const rulebase::Store& store, std::vector<rulebase::Rule> active) {
  AuditInput in;
  in.active = std::move(active);
  std::map<std::string, std::int64_t> firings;
  for (const auto& [name, n] : store.FiringCounts()) firings[name] = n;
  const std::set<std::int64_t> forced = ForcedVersions(store);
  std::map<std::int64_t, std::vector<std::string>> explained_by;
  for (const auto& r : store.ActiveRules()) {
    RuleMeta m;
    m.name = r.name;
    m.author = r.author;
    m.incident = r.incident_id;
    m.added = r.created_at;
    m.firings = firings[r.name];
    m.forced = forced.count(r.version_id) > 0;
    in.meta.push_back(m);
    if (r.incident_id) explained_by[*r.incident_id].push_back(r.name);
  }
  const std::vector<rulebase::IncidentRecord> incidents = store.ListIncidents();
  for (size_t k = 0; k < incidents.size(); ++k) {
    const rulebase::IncidentRecord& i = incidents[k];
    IncidentSummary s;
    s.id = i.id;
    s.task = i.scenario;
    s.mistake_class = i.mistake_class;
    s.explained = !i.mistake_class.empty() && i.root_cause_step >= 0;
    s.rules = explained_by[i.id];
    s.crash_step = i.step;
    s.root_cause_step = s.explained ? i.root_cause_step : -1;
    if (k + kIncidentPictures >= incidents.size()) {
      // The most recent ones carry the observation the audit page draws.
      if (const auto full = store.GetIncident(i.id); full && !full->observations.empty()) {
        const std::int64_t at = s.root_cause_step >= 0 ? s.root_cause_step : i.step;
        const size_t row = static_cast<size_t>(std::clamp<std::int64_t>(
            at, 0, static_cast<std::int64_t>(full->observations.size()) - 1));
        s.observation = full->observations[row];
      }
    }
    in.incidents.push_back(std::move(s));
  }
  return in;
}

}  // namespace rbs::audit
