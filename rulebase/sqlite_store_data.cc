// The SQLite store: incidents, runs, firing counts, logged safe transitions.
#include <algorithm>
#include <cstring>
#include <map>
#include <random>

#include "rulebase/json.h"
#include "rulebase/sqlite_store.h"

namespace rbs::rulebase {

using sqlite::Stmt;
using sqlite::Transaction;

namespace {

std::string EncodeActions(const std::vector<int>& actions) {
  std::string out(actions.size(), '\0');
  for (std::size_t i = 0; i < actions.size(); ++i) out[i] = static_cast<char>(actions[i]);
  return out;
}

std::vector<int> DecodeActions(const std::string& blob) {
  std::vector<int> out(blob.size());
  for (std::size_t i = 0; i < blob.size(); ++i) out[i] = static_cast<unsigned char>(blob[i]);
  return out;
}

std::uint64_t Mix(std::uint64_t seed, const std::string& s, std::int64_t n) {
  std::uint64_t h = seed ^ 0x9e3779b97f4a7c15ull;
  for (const char c : s) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return h ^ (static_cast<std::uint64_t>(n) * 0xbf58476d1ce4e5b9ull);
}

}  // namespace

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
      "root_cause_step, mistake_class, note, occurred_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, "
      "?, ?)");
  const std::string actions = EncodeActions(in.actions);
  const std::string obs = sqlite::EncodeFloat64(flat);
  st.Bind(1, in.run_id).Bind(2, in.scenario).Bind(3, static_cast<std::int64_t>(in.seed))
      .Bind(4, in.episode).Bind(5, in.step).BindBlob(6, actions.data(), actions.size())
      .BindBlob(7, obs.data(), obs.size())
      .Bind(8, static_cast<std::int64_t>(in.observations.size())).Bind(9, in.root_cause_step)
      .Bind(10, in.mistake_class).Bind(11, in.note)
      .Bind(12, in.occurred_at.empty() ? sqlite::NowUtc() : in.occurred_at).Run();
  const std::int64_t id = sqlite3_last_insert_rowid(db_);
  Audit("incident_recorded", "{\"id\": " + std::to_string(id) + ", \"scenario\": " +
                                 JsonQuote(in.scenario) + ", \"class\": " +
                                 JsonQuote(in.mistake_class) + "}");
  txn.Commit();
  return id;
}

std::optional<IncidentRecord> SqliteStore::GetIncident(std::int64_t id) const {
  Stmt& st = Prepared("SELECT id, run_id, scenario, seed, episode, step, actions, obs, obs_rows, "
                      "root_cause_step, mistake_class, note, occurred_at FROM incident "
                      "WHERE id = ?");
  st.Bind(1, id);
  if (!st.Step()) {
    st.Reset();
    return std::nullopt;
  }
  IncidentRecord r;
  r.id = st.Int(0);
  r.run_id = st.Text(1);
  r.scenario = st.Text(2);
  r.seed = static_cast<std::uint64_t>(st.Int(3));
  r.episode = st.Int(4);
  r.step = st.Int(5);
  r.actions = DecodeActions(st.Blob(6));
  const std::vector<double> flat = sqlite::DecodeFloat64(st.Blob(7));
  const std::int64_t rows = st.Int(8);
  const std::size_t n = static_cast<std::size_t>(schema_.size());
  for (std::int64_t k = 0; k < rows; ++k) {
    r.observations.emplace_back(flat.begin() + static_cast<std::ptrdiff_t>(k * n),
                                flat.begin() + static_cast<std::ptrdiff_t>((k + 1) * n));
  }
  r.root_cause_step = st.Int(9);
  r.mistake_class = st.Text(10);
  r.note = st.Text(11);
  r.occurred_at = st.Text(12);
  st.Reset();
  return r;
}

std::vector<IncidentRecord> SqliteStore::ListIncidents() const {
  Stmt& st = Prepared("SELECT id, run_id, scenario, seed, episode, step, root_cause_step, "
                      "mistake_class, note, occurred_at FROM incident ORDER BY id");
  std::vector<IncidentRecord> out;
  while (st.Step()) {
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
    out.push_back(std::move(r));
  }
  st.Reset();
  return out;
}

// ---- runs and firing counts ----

void SqliteStore::RecordRun(const RunRecord& run) {
  std::string error;
  if (run.id.empty()) throw StoreError("run: the id must not be empty");
  if (!ParseJson(run.config_json, &error)) throw StoreError("run: config is not JSON: " + error);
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
  Audit("run_started", "{\"id\": " + JsonQuote(run.id) + "}");
  txn.Commit();
}

std::vector<RunRecord> SqliteStore::ListRuns() const {
  Stmt& st = Prepared("SELECT id, started_at, config, seed, versions, ruleset_id FROM run "
                      "ORDER BY started_at, id");
  std::vector<RunRecord> out;
  while (st.Step()) {
    RunRecord r;
    r.id = st.Text(0);
    r.started_at = st.Text(1);
    r.config_json = st.Text(2);
    r.seed = static_cast<std::uint64_t>(st.Int(3));
    r.versions = st.Text(4);
    if (!st.IsNull(5)) r.ruleset_id = st.Int(5);
    out.push_back(std::move(r));
  }
  st.Reset();
  return out;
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

// ---- logged safe transitions ----

namespace {

struct PendingChunk {
  std::int64_t id = 0;  // 0: new
  std::int64_t slot0 = 0;
  std::string run_id;
  std::vector<double> obs;
  std::vector<int> actions;
  std::vector<std::int64_t> episodes, steps;
  bool dirty = false;
};

}  // namespace

std::int64_t SqliteStore::AppendTransitions(const TransitionRows& in) {
  const std::size_t dim = static_cast<std::size_t>(schema_.size());
  const std::size_t rows = in.actions.size();
  if (in.observations.size() != rows * dim) {
    throw StoreError("transitions: " + std::to_string(in.observations.size()) +
                     " observation values for " + std::to_string(rows) + " rows of " +
                     std::to_string(dim));
  }
  if ((!in.episodes.empty() && in.episodes.size() != rows) ||
      (!in.steps.empty() && in.steps.size() != rows)) {
    throw StoreError("transitions: episodes and steps must have one entry per row");
  }
  for (int a : in.actions) {
    if (a < 0 || a >= schema_.action_count()) {
      throw StoreError("transitions: action " + std::to_string(a) + " is not an action index");
    }
  }
  if (in.task.empty()) throw StoreError("transitions: the task must not be empty");
  Transaction txn(db_);
  std::int64_t seen = 0, stored = 0;
  {
    Stmt& t = Prepared("SELECT seen, stored FROM transition_task WHERE task = ?");
    t.Bind(1, in.task);
    if (t.Step()) {
      seen = t.Int(0);
      stored = t.Int(1);
    }
    t.Reset();
  }
  std::mt19937_64 rng(Mix(options_.seed, in.task, seen));
  // Chunks touched by this call, keyed by slot0.
  std::map<std::int64_t, PendingChunk> chunks;
  auto load_chunk_of = [&](std::int64_t slot) -> PendingChunk& {
    Stmt& q = Prepared("SELECT id, slot0, run_id, obs, actions, episodes, steps FROM "
                       "transition_chunk WHERE task = ? AND slot0 <= ? ORDER BY slot0 DESC "
                       "LIMIT 1");
    q.Bind(1, in.task).Bind(2, slot);
    if (!q.Step()) throw StoreError("transitions: reservoir slot has no chunk (corrupt store)");
    const std::int64_t slot0 = q.Int(1);
    auto it = chunks.find(slot0);
    if (it == chunks.end()) {
      PendingChunk c;
      c.id = q.Int(0);
      c.slot0 = slot0;
      c.run_id = q.Text(2);
      c.obs = sqlite::DecodeFloat32(q.Blob(3));
      c.actions = DecodeActions(q.Blob(4));
      c.episodes = sqlite::DecodeInt64(q.Blob(5));
      c.steps = sqlite::DecodeInt64(q.Blob(6));
      it = chunks.emplace(slot0, std::move(c)).first;
    }
    q.Reset();
    return it->second;
  };
  // Slots appended by this call live in chunks not yet written; find or open the tail chunk.
  auto tail_for_append = [&](std::int64_t slot) -> PendingChunk& {
    if (!chunks.empty()) {
      PendingChunk& last = chunks.rbegin()->second;
      if (last.slot0 + static_cast<std::int64_t>(last.actions.size()) == slot &&
          last.actions.size() < static_cast<std::size_t>(kTransitionChunkRows) &&
          last.run_id == in.run_id) {
        return last;
      }
    }
    if (slot > 0 && chunks.empty()) {
      PendingChunk& prev = load_chunk_of(slot - 1);
      if (prev.actions.size() < static_cast<std::size_t>(kTransitionChunkRows) &&
          prev.run_id == in.run_id) {
        return prev;
      }
    }
    PendingChunk c;
    c.slot0 = slot;
    c.run_id = in.run_id;
    return chunks.emplace(slot, std::move(c)).first->second;
  };
  auto locate = [&](std::int64_t slot) -> PendingChunk& {
    auto it = chunks.upper_bound(slot);
    if (it != chunks.begin()) {
      --it;
      if (slot < it->second.slot0 + static_cast<std::int64_t>(it->second.actions.size())) {
        return it->second;
      }
    }
    return load_chunk_of(slot);
  };
  std::int64_t changed = 0;
  for (std::size_t i = 0; i < rows; ++i) {
    ++seen;
    std::int64_t slot = -1;
    bool append = false;
    if (stored < options_.transition_cap) {
      slot = stored++;
      append = true;
    } else {
      const std::int64_t j = static_cast<std::int64_t>(rng() % static_cast<std::uint64_t>(seen));
      if (j < options_.transition_cap) slot = j;
    }
    if (slot < 0) continue;
    PendingChunk& c = append ? tail_for_append(slot) : locate(slot);
    const std::size_t k = static_cast<std::size_t>(slot - c.slot0);
    const double* row = in.observations.data() + i * dim;
    if (append) {
      c.obs.insert(c.obs.end(), row, row + dim);
      c.actions.push_back(in.actions[i]);
      c.episodes.push_back(in.episodes.empty() ? 0 : in.episodes[i]);
      c.steps.push_back(in.steps.empty() ? 0 : in.steps[i]);
    } else {
      std::copy(row, row + dim, c.obs.begin() + static_cast<std::ptrdiff_t>(k * dim));
      c.actions[k] = in.actions[i];
      c.episodes[k] = in.episodes.empty() ? 0 : in.episodes[i];
      c.steps[k] = in.steps.empty() ? 0 : in.steps[i];
    }
    c.dirty = true;
    ++changed;
  }
  for (auto& [slot0, c] : chunks) {
    if (!c.dirty) continue;
    std::uint32_t mask = 0;
    for (int a : c.actions) mask |= 1u << a;
    const std::string obs = sqlite::EncodeFloat32(c.obs), acts = EncodeActions(c.actions),
                      eps = sqlite::EncodeInt64(c.episodes), steps = sqlite::EncodeInt64(c.steps);
    if (c.id == 0) {
      Prepared("INSERT INTO transition_chunk(task, run_id, slot0, rows, action_mask, actions, "
               "episodes, steps, obs) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)")
          .Bind(1, in.task).Bind(2, c.run_id).Bind(3, c.slot0)
          .Bind(4, static_cast<std::int64_t>(c.actions.size()))
          .Bind(5, static_cast<std::int64_t>(mask)).BindBlob(6, acts.data(), acts.size())
          .BindBlob(7, eps.data(), eps.size()).BindBlob(8, steps.data(), steps.size())
          .BindBlob(9, obs.data(), obs.size()).Run();
    } else {
      Prepared("UPDATE transition_chunk SET rows = ?, action_mask = ?, actions = ?, episodes = ?, "
               "steps = ?, obs = ? WHERE id = ?")
          .Bind(1, static_cast<std::int64_t>(c.actions.size()))
          .Bind(2, static_cast<std::int64_t>(mask)).BindBlob(3, acts.data(), acts.size())
          .BindBlob(4, eps.data(), eps.size()).BindBlob(5, steps.data(), steps.size())
          .BindBlob(6, obs.data(), obs.size()).Bind(7, c.id).Run();
    }
  }
  Prepared("INSERT INTO transition_task(task, seen, stored) VALUES (?, ?, ?) "
           "ON CONFLICT(task) DO UPDATE SET seen = excluded.seen, stored = excluded.stored")
      .Bind(1, in.task).Bind(2, seen).Bind(3, stored).Run();
  txn.Commit();
  return changed;
}

void SqliteStore::ForEachTransitionChunk(
    std::uint32_t action_filter, const std::function<void(const TransitionChunk&)>& visit) const {
  Stmt& st = Prepared("SELECT task, run_id, rows, action_mask, obs, actions, episodes, steps "
                      "FROM transition_chunk WHERE (? = 0 OR (action_mask & ?) != 0) "
                      "ORDER BY task, slot0");
  st.Bind(1, static_cast<std::int64_t>(action_filter))
      .Bind(2, static_cast<std::int64_t>(action_filter));
  const std::size_t dim = static_cast<std::size_t>(schema_.size());
  TransitionChunk c;
  while (st.Step()) {
    c.task = st.Text(0);
    c.run_id = st.Text(1);
    const int stored = static_cast<int>(st.Int(2));
    c.action_mask = static_cast<std::uint32_t>(st.Int(3));
    const std::string_view obs = st.BlobView(4), acts = st.BlobView(5);
    const std::string_view eps = st.BlobView(6), steps = st.BlobView(7);
    if (obs.size() != static_cast<std::size_t>(stored) * dim * 4 ||
        acts.size() != static_cast<std::size_t>(stored)) {
      throw StoreError("transition chunk of task '" + c.task + "' has a bad size (corrupt)");
    }
    c.rows = 0;
    c.observations.resize(static_cast<std::size_t>(stored) * dim);
    c.actions.resize(static_cast<std::size_t>(stored));
    c.episodes.resize(static_cast<std::size_t>(stored));
    c.steps.resize(static_cast<std::size_t>(stored));
    for (int i = 0; i < stored; ++i) {
      const int a = static_cast<unsigned char>(acts[static_cast<std::size_t>(i)]);
      if (action_filter != 0 && !((action_filter >> a) & 1u)) continue;  // skip undecoded
      const std::size_t k = static_cast<std::size_t>(c.rows++);
      const char* src = obs.data() + static_cast<std::size_t>(i) * dim * 4;
      double* dst = c.observations.data() + k * dim;
      for (std::size_t j = 0; j < dim; ++j) {
        float f;
        std::memcpy(&f, src + j * 4, 4);
        dst[j] = f;
      }
      c.actions[k] = a;
      std::memcpy(&c.episodes[k], eps.data() + static_cast<std::size_t>(i) * 8, 8);
      std::memcpy(&c.steps[k], steps.data() + static_cast<std::size_t>(i) * 8, 8);
    }
    c.observations.resize(static_cast<std::size_t>(c.rows) * dim);
    c.actions.resize(static_cast<std::size_t>(c.rows));
    c.episodes.resize(static_cast<std::size_t>(c.rows));
    c.steps.resize(static_cast<std::size_t>(c.rows));
    visit(c);
  }
  st.Reset();
}

TransitionStats SqliteStore::GetTransitionStats() const {
  TransitionStats out;
  Stmt& t = Prepared("SELECT task, seen, stored FROM transition_task ORDER BY task");
  while (t.Step()) {
    TransitionStats::Task task;
    task.task = t.Text(0);
    task.seen = t.Int(1);
    task.stored = t.Int(2);
    task.per_action.assign(static_cast<std::size_t>(schema_.action_count()), 0);
    out.tasks.push_back(std::move(task));
  }
  t.Reset();
  Stmt& c = Prepared("SELECT task, actions, length(obs) FROM transition_chunk");
  while (c.Step()) {
    const std::string task = c.Text(0);
    ++out.chunks;
    out.bytes += c.Int(2);
    for (TransitionStats::Task& s : out.tasks) {
      if (s.task != task) continue;
      for (int a : DecodeActions(c.Blob(1))) ++s.per_action[static_cast<std::size_t>(a)];
    }
  }
  c.Reset();
  return out;
}

}  // namespace rbs::rulebase
