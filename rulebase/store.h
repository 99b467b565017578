#pragma once
// The rule store (rules.md section 6): one database holds rules with provenance, immutable
// rule versions, rule-set snapshots behind a head pointer, check results, incidents, logged safe
// transitions, firing counts, runs and an append-only audit log.
//
//   std::unique_ptr<Store> store = Store::Open("rbs.db", schema, {});   // throws StoreError
//   store->AddRules({{rule, "alice"}}, "from incident 12");            // one transaction
//   for (const RuleRecord& r : store->ActiveRules()) ...
//
// The implementation is SQLite (WAL, busy timeout, migrations by user_version, prepared
// statements, one transaction per change); nothing outside rulebase/ may assume it. Several
// processes may share one file on one machine; a reader polls Changed() (cheap) and reloads the
// active rules when it returns true. A Store object is not thread-safe: one per thread.
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "rulebase/expr.h"
#include "rulebase/schema.h"

namespace rbs::rulebase {

// Bad input or a database that cannot be used (foreign, newer, other schema, locked, I/O).
// The message names the problem; the database is unchanged.
class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct StoreOptions {
  bool read_only = false;         // open without writing (agents); the file must exist
  bool create = true;             // create the file when missing (ignored when read_only)
  // Wait this long for another writer before failing. Long: a whole `rbs log import` is one
  // transaction, and a rule add that arrives meanwhile must wait for it, not fail.
  int busy_timeout_ms = 60000;
  std::string actor = "rbs";      // recorded in the audit log and as rule-set creator
  // Logged safe transitions kept per task; beyond it, reservoir sampling keeps a uniform sample.
  std::int64_t transition_cap = 1000000;
  std::uint64_t seed = 1;         // reservoir sampling
};

// The version of the database layout this build writes (PRAGMA user_version).
// 2: runs record when they finished (run.finished_at, run.summary).
// 3: incidents record the rule-set snapshot in force, the training step and the leak class
//    (issue 22); incidents of older files get their snapshot from the audit log on migration.
inline constexpr int kStoreVersion = 3;

// One stored rule version.
struct RuleRecord {
  std::int64_t rule_id = 0;
  std::int64_t version_id = 0;     // the immutable version row
  std::string name;
  int version = 1;                 // 1, 2, ... per name
  std::string canonical;           // standalone canonical text (parse it to get the Rule)
  std::string doc;
  std::string mistake_class;
  std::vector<std::string> actions;  // schema order
  std::string key;                 // RuleKey(): equal keys = equal conditions and actions
  std::string author;
  std::optional<std::int64_t> incident_id;
  std::optional<std::int64_t> parent_version_id;
  std::string created_at;          // ISO-8601 UTC
  bool active = false;             // member of the head rule set
  std::string retired_at, retired_why, retired_by;  // set when retired (latest retirement)
};

// One check result (rules.md section 4), e.g. written by the solver for each check it runs.
struct CheckRecord {
  std::int64_t id = 0;
  std::int64_t rule_version_id = 0;  // 0 while the rule is not stored yet (AddRules fills it)
  std::string kind;                  // duplicate | vacuous | tautology | redundant | ...
  std::string result;                // pass | fail | unknown | skipped
  std::string evidence_json = "{}";  // core, witness, counts, reason_unknown, ...
  std::string solver_version;        // e.g. "z3 4.8.12"; empty for non-solver checks
  std::string limits_json = "{}";    // rlimit, timeout, ...
  double ms = 0.0;
  std::optional<std::int64_t> against_ruleset_id;  // the rule set it was checked against
  std::string created_at;
};

// A rule to commit, with its provenance and the checks run on it.
struct NewRule {
  Rule rule;                         // checked against the store's schema
  std::string author;
  std::optional<std::int64_t> incident_id;
  std::vector<CheckRecord> checks;   // stored with the new version
  std::string key;                   // RuleKey(rule, schema); computed when empty
  // Further audit events (event, JSON payload) written in the same transaction as the rule,
  // before its rule_accepted (e.g. rule_forced): a crash leaves both or neither.
  std::vector<std::pair<std::string, std::string>> audit;
};

struct RuleSetRecord {
  std::int64_t id = 0;
  std::optional<std::int64_t> parent_id;
  std::string digest;                // hex hash over the sorted member keys
  std::string created_at, created_by, note;
  std::vector<std::int64_t> members; // rule version ids
};

// What a commit-time re-check returns: the rules to commit now (fewer than submitted, or the
// same with fresh check records) and the audit events (event, JSON payload) to write in the
// same transaction, e.g. rule_needs_review for a rule the new head sends to review.
struct Recheck {
  std::vector<NewRule> rules;
  std::vector<std::pair<std::string, std::string>> audit;
};

// Commit-time re-verification (issue 28): a submission is verified against one head rule set;
// if another writer moved the head meanwhile, the checks that depend on the base must be run
// again against the new head, in the same transaction as the commit, before anything is
// written. AddRules takes the store's write lock (SQLite: BEGIN IMMEDIATE; a server database:
// a transaction that locks the head row), reads the head, and when its id differs from
// `checked_against` calls `recheck` with it while still holding the lock. The callback may read
// the store (active rules, logged transitions, incidents) through the same Store object; it
// must not write. Without a callback, a moved head is refused with a StoreError that begins
// "the base changed". With `checked_against` empty nothing is compared (a caller that does not
// verify, e.g. tests of the store itself).
struct CommitGuard {
  std::optional<std::int64_t> checked_against;  // RuleSetRecord::id the rules were checked on
  std::function<Recheck(const RuleSetRecord& head)> recheck;
};

struct IncidentRecord {
  std::int64_t id = 0;
  std::string run_id;
  std::string scenario;              // task name
  std::uint64_t seed = 0;            // episode seed (for replay)
  std::int64_t episode = 0;
  std::int64_t step = 0;             // step of the collision
  std::vector<int> actions;          // every action of the episode
  std::vector<std::vector<double>> observations;  // observation before each action
  std::int64_t root_cause_step = -1; // -1: not analysed
  std::string mistake_class;
  std::string note;
  std::string occurred_at;
  // The rule-set snapshot the shield masked with when the crash happened (RuleSetRecord::id);
  // nullopt when unknown (not recorded, and not resolvable from the audit log on migration).
  std::optional<std::int64_t> ruleset_id;
  std::int64_t train_step = -1;      // trainer steps (all environments) at the crash; -1 unknown
  // Leak accounting (loop/leak_accounting.h): "fallback-resolvable", "fallback-inevitable",
  // "gap", "unavoidable", "undecided"; "" when not classified. leak_step: the step judged.
  std::string leak_class;
  std::int64_t leak_step = -1;
};

// Logged safe transitions, as appended by a trainer or `rbs log import`.
struct TransitionRows {
  std::string run_id;
  std::string task;
  std::vector<double> observations;  // rows * schema.size(), stored as float32
  std::vector<int> actions;          // rows
  std::vector<std::int64_t> episodes, steps;  // rows each (may be empty: 0)
};

// A chunk of logged transitions as read back (observations widened to double).
struct TransitionChunk {
  std::string run_id, task;
  int rows = 0;
  std::uint32_t action_mask = 0;     // bit a: some row has action a
  std::vector<double> observations;  // rows * schema.size()
  std::vector<int> actions;
  std::vector<std::int64_t> episodes, steps;
};

struct TransitionStats {
  struct Task {
    std::string task;
    std::int64_t seen = 0;           // offered in total
    std::int64_t stored = 0;         // kept (<= cap)
    std::vector<std::int64_t> per_action;  // stored rows per action
  };
  std::vector<Task> tasks;
  std::int64_t chunks = 0;
  std::int64_t bytes = 0;            // observation bytes stored
};

struct RunRecord {
  std::string id;
  std::string config_json = "{}";
  std::uint64_t seed = 0;
  std::string versions;              // `rbs --version` text
  std::optional<std::int64_t> ruleset_id;
  std::string started_at;
  // Set by FinishRun; empty for a run that has not finished (still running, killed or failed).
  std::string finished_at;
  std::string summary_json = "{}";   // FinishRun's figures
  bool finished() const { return !finished_at.empty(); }
};

struct AuditEvent {
  std::int64_t id = 0;
  std::string at, actor, event, payload_json;
};

class Store {
 public:
  virtual ~Store() = default;

  // Opens (or creates) the database at `path` for `schema`. Refuses, with a message naming the
  // problem, a file that is not an rbs database, one written by a newer rbs, and one created
  // for another schema.
  static std::unique_ptr<Store> Open(const std::string& path, const Schema& schema,
                                     const StoreOptions& options = {});

  virtual const std::string& path() const = 0;
  virtual const Schema& schema() const = 0;

  // --- rules ---
  // Commits new rule versions, a new rule set (head + them) and the audit events in one
  // transaction; returns the new version ids. Throws StoreError (nothing changed) when a name
  // is already active or appears twice, or a key equals an active rule's or another's.
  //
  // With a guard (CommitGuard above) the rules are re-checked when the head moved since
  // `guard.checked_against`; the rules and events the re-check returns are what is committed
  // (none: only the events are written, no new rule set). A re-check that throws leaves the
  // store unchanged.
  virtual std::vector<std::int64_t> AddRules(const std::vector<NewRule>& rules,
                                             const std::string& note,
                                             const CommitGuard& guard) = 0;
  std::vector<std::int64_t> AddRules(const std::vector<NewRule>& rules, const std::string& note) {
    return AddRules(rules, note, CommitGuard{});
  }
  // Removes an active rule from the head rule set (new snapshot), records why.
  virtual void RetireRule(const std::string& name, const std::string& why) = 0;
  virtual std::vector<RuleRecord> ListRules(bool include_retired) const = 0;
  // The latest version of `name` (active or not).
  virtual std::optional<RuleRecord> FindRule(const std::string& name) const = 0;
  virtual std::vector<RuleRecord> ActiveRules() const = 0;
  virtual RuleSetRecord HeadRuleSet() const = 0;
  // The rule versions of snapshot `ruleset_id` (as ActiveRules() lists the head's; `active`
  // still tells membership of the head); nullopt when there is no such snapshot.
  virtual std::optional<std::vector<RuleRecord>> RuleSetRules(std::int64_t ruleset_id) const = 0;
  // The snapshot whose members have exactly these RuleKey()s (in any order): the head when it
  // matches, else the latest such; nullopt when none does.
  virtual std::optional<std::int64_t> FindRuleSet(const std::vector<std::string>& keys) const = 0;

  // --- checks and decisions ---
  virtual std::int64_t RecordCheck(const CheckRecord& check) = 0;
  virtual std::vector<CheckRecord> Checks(std::int64_t rule_version_id) const = 0;
  // Appends an audit event (rule_rejected, review_needed, ...). payload must be JSON.
  virtual void RecordDecision(const std::string& event, const std::string& payload_json) = 0;
  virtual std::vector<AuditEvent> AuditLog(std::int64_t limit) const = 0;

  // --- incidents, runs, firing counts ---
  virtual std::int64_t AddIncident(const IncidentRecord& incident) = 0;
  virtual std::optional<IncidentRecord> GetIncident(std::int64_t id) const = 0;
  virtual std::vector<IncidentRecord> ListIncidents() const = 0;  // without observations
  virtual void RecordRun(const RunRecord& run) = 0;
  virtual std::vector<RunRecord> ListRuns() const = 0;
  // Marks the run finished with its summary (JSON). Throws StoreError for an unknown run id, a
  // run already finished or a payload that is not JSON. A run without it stays "unfinished".
  virtual void FinishRun(const std::string& run_id, const std::string& summary_json) = 0;
  // Adds `count` firings of each named rule under `run_id`.
  virtual void AddFiringCounts(const std::string& run_id,
                               const std::vector<std::pair<std::string, std::int64_t>>& counts) = 0;
  // Total firings per rule name, over all runs, largest first.
  virtual std::vector<std::pair<std::string, std::int64_t>> FiringCounts() const = 0;

  // --- logged safe transitions ---
  // Appends rows (one transaction): kept while the task is under the cap, then reservoir
  // sampled. Returns the rows stored or replaced.
  virtual std::int64_t AppendTransitions(const TransitionRows& rows) = 0;
  // Several batches (e.g. one per task) in one transaction: all of them are stored or, on an
  // error or a crash, none. Returns the rows stored or replaced per batch.
  virtual std::vector<std::int64_t> AppendTransitions(const std::vector<TransitionRows>& batches) = 0;
  // Visits every stored chunk. With action_filter != 0 (bit a: action a) only chunks holding
  // such an action, and only those rows are decoded: the chunk then holds just them.
  virtual void ForEachTransitionChunk(std::uint32_t action_filter,
                                      const std::function<void(const TransitionChunk&)>& visit)
      const = 0;
  virtual TransitionStats GetTransitionStats() const = 0;

  // --- sharing ---
  // True when another connection committed since the last call (PRAGMA data_version).
  virtual bool Changed() = 0;
};

// Rows per stored transition chunk.
inline constexpr int kTransitionChunkRows = 1024;

}  // namespace rbs::rulebase
