// The SQLite store: logged safe transitions in chunks of float32 rows, capped per task with
// reservoir sampling (rules.md section 5; reference rule-verification.md section 6.3).
#include <algorithm>
#include <cstring>
#include <functional>
#include <map>
#include <random>

#include "rulebase/sqlite_store.h"

namespace rbs::rulebase {

using sqlite::DecodeActions;
using sqlite::EncodeActions;
using sqlite::Stmt;
using sqlite::Transaction;

namespace {

std::uint64_t Mix(std::uint64_t seed, const std::string& s, std::int64_t n) {
  std::uint64_t h = seed ^ 0x9e3779b97f4a7c15ull;
  for (const char c : s) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return h ^ (static_cast<std::uint64_t>(n) * 0xbf58476d1ce4e5b9ull);
}

// One chunk being filled or edited by an append; written back when dirty.
struct PendingChunk {
  std::int64_t id = 0;  // 0: new
  std::int64_t slot0 = 0;
  std::string run_id;
  std::vector<double> obs;
  std::vector<int> actions;
  std::vector<std::int64_t> episodes, steps;
  bool dirty = false;
};

// The chunks one AppendTransitions call touches, keyed by their first reservoir slot.
class ChunkEditor {
 public:
  ChunkEditor(sqlite3* db, std::function<Stmt&(const std::string&)> prepared, std::string task,
              std::string run_id)
      : db_(db), prepared_(std::move(prepared)), task_(std::move(task)),
        run_id_(std::move(run_id)) {}

  // The chunk that receives the row for a new slot (the task's next free one).
  PendingChunk& ForAppend(std::int64_t slot) {
    if (!chunks_.empty()) {
      PendingChunk& last = chunks_.rbegin()->second;
      if (last.slot0 + static_cast<std::int64_t>(last.actions.size()) == slot && HasRoom(last)) {
        return last;
      }
    }
    if (slot > 0 && chunks_.empty()) {
      PendingChunk& prev = Load(slot - 1);
      if (HasRoom(prev)) return prev;
    }
    PendingChunk c;
    c.slot0 = slot;
    c.run_id = run_id_;
    return chunks_.emplace(slot, std::move(c)).first->second;
  }

  // The chunk holding an existing slot (reservoir replacement).
  PendingChunk& ForReplace(std::int64_t slot) {
    auto it = chunks_.upper_bound(slot);
    if (it != chunks_.begin()) {
      --it;
      if (slot < it->second.slot0 + static_cast<std::int64_t>(it->second.actions.size())) {
        return it->second;
      }
    }
    return Load(slot);
  }

  void Flush();

 private:
  bool HasRoom(const PendingChunk& c) const {
    return c.actions.size() < static_cast<std::size_t>(kTransitionChunkRows) &&
           c.run_id == run_id_;
  }
  PendingChunk& Load(std::int64_t slot);

  sqlite3* db_;
  std::function<Stmt&(const std::string&)> prepared_;
  std::string task_, run_id_;
  std::map<std::int64_t, PendingChunk> chunks_;
};

PendingChunk& ChunkEditor::Load(std::int64_t slot) {
  Stmt& q = prepared_("SELECT id, slot0, run_id, obs, actions, episodes, steps FROM "
                      "transition_chunk WHERE task = ? AND slot0 <= ? ORDER BY slot0 DESC "
                      "LIMIT 1");
  q.Bind(1, task_).Bind(2, slot);
  if (!q.Step()) throw StoreError("transitions: reservoir slot has no chunk (corrupt store)");
  const std::int64_t slot0 = q.Int(1);
  auto it = chunks_.find(slot0);
  if (it == chunks_.end()) {
    PendingChunk c;
    c.id = q.Int(0);
    c.slot0 = slot0;
    c.run_id = q.Text(2);
    c.obs = sqlite::DecodeFloat32(q.Blob(3));
    c.actions = DecodeActions(q.BlobView(4));
    c.episodes = sqlite::DecodeInt64(q.Blob(5));
    c.steps = sqlite::DecodeInt64(q.Blob(6));
    it = chunks_.emplace(slot0, std::move(c)).first;
  }
  q.Reset();
  return it->second;
}

void ChunkEditor::Flush() {
  for (auto& [slot0, c] : chunks_) {
    if (!c.dirty) continue;
    std::uint32_t mask = 0;
    for (int a : c.actions) mask |= 1u << a;
    const std::string obs = sqlite::EncodeFloat32(c.obs), acts = EncodeActions(c.actions),
                      eps = sqlite::EncodeInt64(c.episodes), steps = sqlite::EncodeInt64(c.steps);
    const auto rows = static_cast<std::int64_t>(c.actions.size());
    if (c.id == 0) {
      prepared_("INSERT INTO transition_chunk(task, run_id, slot0, rows, action_mask, actions, "
                "episodes, steps, obs) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)")
          .Bind(1, task_).Bind(2, c.run_id).Bind(3, c.slot0).Bind(4, rows)
          .Bind(5, static_cast<std::int64_t>(mask)).BindBlob(6, acts.data(), acts.size())
          .BindBlob(7, eps.data(), eps.size()).BindBlob(8, steps.data(), steps.size())
          .BindBlob(9, obs.data(), obs.size()).Run();
    } else {
      prepared_("UPDATE transition_chunk SET rows = ?, action_mask = ?, actions = ?, "
                "episodes = ?, steps = ?, obs = ? WHERE id = ?")
          .Bind(1, rows).Bind(2, static_cast<std::int64_t>(mask))
          .BindBlob(3, acts.data(), acts.size()).BindBlob(4, eps.data(), eps.size())
          .BindBlob(5, steps.data(), steps.size()).BindBlob(6, obs.data(), obs.size())
          .Bind(7, c.id).Run();
    }
  }
  (void)db_;
}

}  // namespace

void SqliteStore::ValidateTransitions(const TransitionRows& in) const {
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
}

std::int64_t SqliteStore::AppendTransitions(const TransitionRows& in) {
  return AppendTransitions(std::vector<TransitionRows>{in}).at(0);
}

std::vector<std::int64_t> SqliteStore::AppendTransitions(
    const std::vector<TransitionRows>& batches) {
  if (options_.read_only) throw StoreError("'" + path_ + "' is open read-only");
  for (const TransitionRows& b : batches) ValidateTransitions(b);
  Transaction txn(db_);
  std::vector<std::int64_t> out;
  for (const TransitionRows& b : batches) out.push_back(AppendInTransaction(b));
  txn.Commit();
  return out;
}

std::int64_t SqliteStore::AppendInTransaction(const TransitionRows& in) {
  const std::size_t dim = static_cast<std::size_t>(schema_.size());
  std::int64_t seen = 0, stored = 0;
  Stmt& t = Prepared("SELECT seen, stored FROM transition_task WHERE task = ?");
  t.Bind(1, in.task);
  if (t.Step()) {
    seen = t.Int(0);
    stored = t.Int(1);
  }
  t.Reset();
  std::mt19937_64 rng(Mix(options_.seed, in.task, seen));
  ChunkEditor chunks(db_, [this](const std::string& sql) -> Stmt& { return Prepared(sql); },
                     in.task, in.run_id);
  std::int64_t changed = 0;
  for (std::size_t i = 0; i < in.actions.size(); ++i) {
    ++seen;
    // Reservoir sampling (algorithm R): keep every row under the cap, then replace a uniformly
    // chosen kept row with probability cap / seen.
    std::int64_t slot = -1;
    const bool append = stored < options_.transition_cap;
    if (append) {
      slot = stored++;
    } else {
      const auto j = static_cast<std::int64_t>(rng() % static_cast<std::uint64_t>(seen));
      if (j < options_.transition_cap) slot = j;
    }
    if (slot < 0) continue;
    PendingChunk& c = append ? chunks.ForAppend(slot) : chunks.ForReplace(slot);
    const double* row = in.observations.data() + i * dim;
    const std::int64_t episode = in.episodes.empty() ? 0 : in.episodes[i];
    const std::int64_t step = in.steps.empty() ? 0 : in.steps[i];
    if (append) {
      c.obs.insert(c.obs.end(), row, row + dim);
      c.actions.push_back(in.actions[i]);
      c.episodes.push_back(episode);
      c.steps.push_back(step);
    } else {
      const auto k = static_cast<std::size_t>(slot - c.slot0);
      std::copy(row, row + dim, c.obs.begin() + static_cast<std::ptrdiff_t>(k * dim));
      c.actions[k] = in.actions[i];
      c.episodes[k] = episode;
      c.steps[k] = step;
    }
    c.dirty = true;
    ++changed;
  }
  chunks.Flush();
  Prepared("INSERT INTO transition_task(task, seen, stored) VALUES (?, ?, ?) "
           "ON CONFLICT(task) DO UPDATE SET seen = excluded.seen, stored = excluded.stored")
      .Bind(1, in.task).Bind(2, seen).Bind(3, stored).Run();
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
      for (int a : DecodeActions(c.BlobView(1))) ++s.per_action[static_cast<std::size_t>(a)];
    }
  }
  c.Reset();
  return out;
}

}  // namespace rbs::rulebase
