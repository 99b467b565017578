// The SQLite store: incidents, runs, firing counts.
#include <algorithm>
#include <cstring>

#include "json/json.h"
#include "rulebase/sqlite_store.h"

namespace rbs::rulebase {

using sqlite::DecodeActions;
using sqlite::EncodeActions;
using sqlite::Stmt;
using sqlite::Transaction;

// ---- incidents ----

std::int64_t SqliteStore::AddIncident(const IncidentRecord& in) {
  std::vector<double> flat;
  for (const std::vector<double>& o : in.observations) {
    if (static_cast<int>(o.size()) != schema_.size()) {
      throw StoreError("incident: an observation has " + std::to_string(o.size()) +
                       " values, the schema has " + std::to_string(schema_.size()));
    }
    flat.insert(flat.end(), o.begin(), o.end());
  }
  for (int a : in.actions) {
    if (a < 0 || a >= schema_.action_count()) {
      throw StoreError("incident: action " + std::to_string(a) + " is not an action index (0.." +
                       std::to_string(schema_.action_count() - 1) + ")");
    }
  }
  Transaction txn(db_);
  Stmt& st = Prepared(
      "INSERT INTO incident(run_id, scenario, seed, episode, step, actions, obs, obs_rows, "
      "root_cause_step, mistake_class, note, occurred_at, ruleset_id, train_step, leak_class, "
      "leak_step) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  const std::string actions = EncodeActions(in.actions);
  const std::string obs = sqlite::EncodeFloat64(flat);
  st.Bind(1, in.run_id).Bind(2, in.scenario).Bind(3, static_cast<std::int64_t>(in.seed))
      .Bind(4, in.episode).Bind(5, in.step).BindBlob(6, actions.data(), actions.size())
      .BindBlob(7, obs.data(), obs.size())
      .Bind(8, static_cast<std::int64_t>(in.observations.size())).Bind(9, in.root_cause_step)
      .Bind(10, in.mistake_class).Bind(11, in.note)
      .Bind(12, in.occurred_at.empty() ? sqlite::NowUtc() : in.occurred_at);
  if (in.ruleset_id) st.Bind(13, *in.ruleset_id); else st.BindNull(13);
  st.Bind(14, in.train_step).Bind(15, in.leak_class).Bind(16, in.leak_step).Run();
  const std::int64_t id = sqlite3_last_insert_rowid(db_);
  Audit("incident_recorded", "{\"id\": " + std::to_string(id) + ", \"scenario\": " +
                                 json::Quote(in.scenario) + ", \"class\": " +
                                 json::Quote(in.mistake_class) + "}");
  txn.Commit();
  return id;
}

namespace {

// The incident columns both queries select first, in this order.
constexpr const char* kIncidentColumns =
    "id, run_id, scenario, seed, episode, step, root_cause_step, mistake_class, note, occurred_at, "
    "ruleset_id, train_step, leak_class, leak_step";
constexpr int kIncidentColumnCount = 14;

IncidentRecord ReadIncidentColumns(Stmt& st) {
  IncidentRecord r;
  r.id = st.Int(0);
  r.run_id = st.Text(1);
  r.scenario = st.Text(2);
  r.seed = static_cast<std::uint64_t>(st.Int(3));
  r.episode = st.Int(4);
  r.step = st.Int(5);
  r.root_cause_step = st.Int(6);
  r.mistake_class = st.Text(7);
  r.note = st.Text(8);
  r.occurred_at = st.Text(9);
  if (!st.IsNull(10)) r.ruleset_id = st.Int(10);
  r.train_step = st.Int(11);
  r.leak_class = st.Text(12);
  r.leak_step = st.Int(13);
  return r;
}

}  // namespace

std::optional<IncidentRecord> SqliteStore::GetIncident(std::int64_t id) const {
  Stmt& st = Prepared(std::string("SELECT ") + kIncidentColumns +
                      ", actions, obs, obs_rows FROM incident WHERE id = ?");
  st.Bind(1, id);
  if (!st.Step()) {
    st.Reset();
    return std::nullopt;
  }
  IncidentRecord r = ReadIncidentColumns(st);
  r.actions = DecodeActions(st.Blob(kIncidentColumnCount));
  const std::vector<double> flat = sqlite::DecodeFloat64(st.Blob(kIncidentColumnCount + 1));
  const std::int64_t rows = st.Int(kIncidentColumnCount + 2);
  const std::size_t n = static_cast<std::size_t>(schema_.size());
  for (std::int64_t k = 0; k < rows; ++k) {
    r.observations.emplace_back(flat.begin() + static_cast<std::ptrdiff_t>(k * n),
                                flat.begin() + static_cast<std::ptrdiff_t>((k + 1) * n));
  }
  st.Reset();
  return r;
}

std::vector<IncidentRecord> SqliteStore::ListIncidents() const {
  Stmt& st = Prepared(std::string("SELECT ") + kIncidentColumns + " FROM incident ORDER BY id");
  std::vector<IncidentRecord> out;
  while (st.Step()) out.push_back(ReadIncidentColumns(st));
  st.Reset();
  return out;
}

// ---- runs and firing counts ----

void SqliteStore::RecordRun(const RunRecord& run) {
  std::string error;
  if (run.id.empty()) throw StoreError("run: the id must not be empty");
  if (!json::Parse(run.config_json, &error)) throw StoreError("run: config is not JSON: " + error);
  Transaction txn(db_);
  Stmt& st = Prepared("INSERT INTO run(id, started_at, config, seed, versions, ruleset_id) "
                      "VALUES (?, ?, ?, ?, ?, ?)");
  st.Bind(1, run.id).Bind(2, run.started_at.empty() ? sqlite::NowUtc() : run.started_at)
      .Bind(3, run.config_json).Bind(4, static_cast<std::int64_t>(run.seed))
      .Bind(5, run.versions);
  if (run.ruleset_id) st.Bind(6, *run.ruleset_id); else st.BindNull(6);
  try {
    st.Run();
  } catch (const StoreError&) {
    throw StoreError("run '" + run.id + "' is already recorded");
  }
  Audit("run_started", "{\"id\": " + json::Quote(run.id) + "}");
  txn.Commit();
}

std::vector<RunRecord> SqliteStore::ListRuns() const {
  Stmt& st = Prepared("SELECT id, started_at, config, seed, versions, ruleset_id, finished_at, "
                      "summary FROM run ORDER BY started_at, id");
  std::vector<RunRecord> out;
  while (st.Step()) {
    RunRecord r;
    r.id = st.Text(0);
    r.started_at = st.Text(1);
    r.config_json = st.Text(2);
    r.seed = static_cast<std::uint64_t>(st.Int(3));
    r.versions = st.Text(4);
    if (!st.IsNull(5)) r.ruleset_id = st.Int(5);
    r.finished_at = st.Text(6);
    r.summary_json = st.Text(7);
    out.push_back(std::move(r));
  }
  st.Reset();
  return out;
}

void SqliteStore::FinishRun(const std::string& run_id, const std::string& summary_json) {
  if (options_.read_only) throw StoreError("'" + path_ + "' is open read-only");
  std::string error;
  if (!json::Parse(summary_json, &error)) {
    throw StoreError("run '" + run_id + "': the summary is not JSON: " + error);
  }
  Transaction txn(db_);
  Stmt& q = Prepared("SELECT finished_at FROM run WHERE id = ?");
  q.Bind(1, run_id);
  const bool known = q.Step();
  const bool done = known && !q.IsNull(0);
  q.Reset();
  if (!known) throw StoreError("no run '" + run_id + "' is recorded");
  if (done) throw StoreError("run '" + run_id + "' is already finished");
  Prepared("UPDATE run SET finished_at = ?, summary = ? WHERE id = ?")
      .Bind(1, sqlite::NowUtc()).Bind(2, summary_json).Bind(3, run_id).Run();
  Audit("run_finished", "{\"id\": " + json::Quote(run_id) + "}");
  txn.Commit();
}

void SqliteStore::AddFiringCounts(
    const std::string& run_id, const std::vector<std::pair<std::string, std::int64_t>>& counts) {
  Transaction txn(db_);
  for (const auto& [name, n] : counts) {
    if (n < 0) throw StoreError("firing count for '" + name + "' is negative");
    Prepared("INSERT INTO firing(run_id, rule_name, count) VALUES (?, ?, ?) "
             "ON CONFLICT(run_id, rule_name) DO UPDATE SET count = count + excluded.count")
        .Bind(1, run_id).Bind(2, name).Bind(3, n).Run();
  }
  txn.Commit();
}

std::vector<std::pair<std::string, std::int64_t>> SqliteStore::FiringCounts() const {
  Stmt& st = Prepared("SELECT rule_name, sum(count) AS n FROM firing GROUP BY rule_name "
                      "ORDER BY n DESC, rule_name");
  std::vector<std::pair<std::string, std::int64_t>> out;
  while (st.Step()) out.emplace_back(st.Text(0), st.Int(1));
  st.Reset();
  return out;
}

}  // namespace rbs::rulebase
