// The SQLite store: opening, identity and migrations, rules, rule sets, checks, audit log.
#include "rulebase/sqlite_store.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <set>
#include <thread>

#include "json/json.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"
#include "rulebase/strata.h"

namespace rbs::rulebase {

using sqlite::Exec;
using sqlite::Stmt;
using sqlite::Transaction;

namespace {

constexpr std::int64_t kApplicationId = 0x52425331;  // "RBS1"

// Layout version 1. Immutable tables get triggers that refuse UPDATE and DELETE.
const char* const kSchemaV1 = R"sql(
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE incident(
  id INTEGER PRIMARY KEY, run_id TEXT NOT NULL, scenario TEXT NOT NULL, seed INTEGER NOT NULL,
  episode INTEGER NOT NULL, step INTEGER NOT NULL, actions BLOB NOT NULL, obs BLOB NOT NULL,
  obs_rows INTEGER NOT NULL, root_cause_step INTEGER NOT NULL, mistake_class TEXT NOT NULL,
  note TEXT NOT NULL, occurred_at TEXT NOT NULL);
CREATE TABLE rule(id INTEGER PRIMARY KEY, name TEXT UNIQUE NOT NULL, created_at TEXT NOT NULL);
CREATE TABLE rule_version(
  id INTEGER PRIMARY KEY, rule_id INTEGER NOT NULL REFERENCES rule(id), version INTEGER NOT NULL,
  source TEXT NOT NULL, doc TEXT NOT NULL, mistake_class TEXT NOT NULL, actions TEXT NOT NULL,
  rule_key TEXT NOT NULL, key_hash TEXT NOT NULL, schema_digest TEXT NOT NULL,
  language_version INTEGER NOT NULL, author TEXT NOT NULL,
  incident_id INTEGER REFERENCES incident(id),
  parent_version_id INTEGER REFERENCES rule_version(id), created_at TEXT NOT NULL,
  UNIQUE(rule_id, version));
CREATE TABLE ruleset(
  id INTEGER PRIMARY KEY, parent_id INTEGER REFERENCES ruleset(id), digest TEXT NOT NULL,
  created_at TEXT NOT NULL, created_by TEXT NOT NULL, note TEXT NOT NULL);
CREATE TABLE ruleset_member(
  ruleset_id INTEGER NOT NULL REFERENCES ruleset(id),
  rule_version_id INTEGER NOT NULL REFERENCES rule_version(id),
  PRIMARY KEY(ruleset_id, rule_version_id)) WITHOUT ROWID;
CREATE TABLE head(id INTEGER PRIMARY KEY CHECK (id = 1),
                  ruleset_id INTEGER NOT NULL REFERENCES ruleset(id));
CREATE TABLE retirement(
  id INTEGER PRIMARY KEY, rule_id INTEGER NOT NULL REFERENCES rule(id),
  version_id INTEGER NOT NULL REFERENCES rule_version(id), at TEXT NOT NULL,
  actor TEXT NOT NULL, why TEXT NOT NULL);
CREATE TABLE check_result(
  id INTEGER PRIMARY KEY, rule_version_id INTEGER NOT NULL REFERENCES rule_version(id),
  against_ruleset_id INTEGER REFERENCES ruleset(id), kind TEXT NOT NULL,
  result TEXT NOT NULL CHECK (result IN ('pass', 'fail', 'unknown', 'skipped')),
  evidence TEXT NOT NULL, solver_version TEXT NOT NULL, limits TEXT NOT NULL,
  elapsed_ms REAL NOT NULL, created_at TEXT NOT NULL);
CREATE INDEX check_result_version ON check_result(rule_version_id);
CREATE TABLE run(id TEXT PRIMARY KEY, started_at TEXT NOT NULL, config TEXT NOT NULL,
                 seed INTEGER NOT NULL, versions TEXT NOT NULL,
                 ruleset_id INTEGER REFERENCES ruleset(id));
CREATE TABLE firing(run_id TEXT NOT NULL, rule_name TEXT NOT NULL, count INTEGER NOT NULL,
                    PRIMARY KEY(run_id, rule_name)) WITHOUT ROWID;
CREATE TABLE transition_task(task TEXT PRIMARY KEY, seen INTEGER NOT NULL,
                             stored INTEGER NOT NULL);
CREATE TABLE transition_chunk(
  id INTEGER PRIMARY KEY, task TEXT NOT NULL, run_id TEXT NOT NULL, slot0 INTEGER NOT NULL,
  rows INTEGER NOT NULL, action_mask INTEGER NOT NULL, actions BLOB NOT NULL,
  episodes BLOB NOT NULL, steps BLOB NOT NULL, obs BLOB NOT NULL);
CREATE INDEX transition_chunk_task ON transition_chunk(task, slot0);
CREATE TABLE audit(id INTEGER PRIMARY KEY, at TEXT NOT NULL, actor TEXT NOT NULL,
                   event TEXT NOT NULL, payload TEXT NOT NULL);
CREATE TRIGGER audit_no_update BEFORE UPDATE ON audit
  BEGIN SELECT RAISE(ABORT, 'audit is append-only'); END;
CREATE TRIGGER audit_no_delete BEFORE DELETE ON audit
  BEGIN SELECT RAISE(ABORT, 'audit is append-only'); END;
CREATE TRIGGER rule_version_no_update BEFORE UPDATE ON rule_version
  BEGIN SELECT RAISE(ABORT, 'rule versions are immutable'); END;
CREATE TRIGGER rule_version_no_delete BEFORE DELETE ON rule_version
  BEGIN SELECT RAISE(ABORT, 'rule versions are immutable'); END;
CREATE TRIGGER check_result_no_update BEFORE UPDATE ON check_result
  BEGIN SELECT RAISE(ABORT, 'check results are immutable'); END;
CREATE TRIGGER check_result_no_delete BEFORE DELETE ON check_result
  BEGIN SELECT RAISE(ABORT, 'check results are immutable'); END;
CREATE TRIGGER ruleset_no_update BEFORE UPDATE ON ruleset
  BEGIN SELECT RAISE(ABORT, 'rule sets are immutable'); END;
CREATE TRIGGER ruleset_member_no_change BEFORE DELETE ON ruleset_member
  BEGIN SELECT RAISE(ABORT, 'rule sets are immutable'); END;
)sql";

// Version 2: a run records when it finished; a run row without finished_at is unfinished.
const char* const kSchemaV2 = R"sql(
ALTER TABLE run ADD COLUMN finished_at TEXT;
ALTER TABLE run ADD COLUMN summary TEXT NOT NULL DEFAULT '{}';
)sql";

// Version 3 (issue 22): an incident records the rule-set snapshot in force at the crash, the
// trainer's step and its leak class. An incident of an older file gets the snapshot that was
// the head when it was recorded (the last head_moved before its incident_recorded in the audit
// log, or the initial empty set): the analysts record an incident before they commit the rules
// it gives, so for one process that is the set the shield masked with.
const char* const kSchemaV3 = R"sql(
ALTER TABLE incident ADD COLUMN ruleset_id INTEGER REFERENCES ruleset(id);
ALTER TABLE incident ADD COLUMN train_step INTEGER NOT NULL DEFAULT -1;
ALTER TABLE incident ADD COLUMN leak_class TEXT NOT NULL DEFAULT '';
ALTER TABLE incident ADD COLUMN leak_step INTEGER NOT NULL DEFAULT -1;
UPDATE incident SET ruleset_id = (
  SELECT COALESCE((SELECT CAST(json_extract(h.payload, '$.to') AS INTEGER) FROM audit h
                   WHERE h.event = 'head_moved' AND h.id < r.id ORDER BY h.id DESC LIMIT 1),
                  (SELECT min(id) FROM ruleset))
  FROM audit r WHERE r.event = 'incident_recorded' AND json_extract(r.payload, '$.id') = incident.id
  ORDER BY r.id LIMIT 1);
)sql";

// Migrations: kMigrations[k] takes the layout from version k to k + 1.
const char* const kMigrations[] = {kSchemaV1, kSchemaV2, kSchemaV3};
static_assert(sizeof(kMigrations) / sizeof(kMigrations[0]) == kStoreVersion);

std::string DigestHex(std::uint64_t d) {
  char buf[20];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(d));
  return buf;
}

std::vector<std::string> SplitSpaces(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (const char c : s) {
    if (c == ' ') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else {
      cur.push_back(c);
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

}  // namespace

std::unique_ptr<Store> Store::Open(const std::string& path, const Schema& schema,
                                   const StoreOptions& options) {
  return std::make_unique<SqliteStore>(path, schema, options);
}

SqliteStore::SqliteStore(const std::string& path, const Schema& schema,
                         const StoreOptions& options)
    : path_(path), schema_(schema), options_(options) {
  try {
    OpenFile();
  } catch (...) {
    cache_.clear();
    sqlite3_close_v2(db_);
    db_ = nullptr;
    throw;
  }
}

SqliteStore::~SqliteStore() {
  cache_.clear();
  sqlite3_close_v2(db_);
}

Stmt& SqliteStore::Prepared(const std::string& sql) const {
  auto it = cache_.find(sql);
  if (it == cache_.end()) it = cache_.emplace(sql, Stmt(db_, sql)).first;
  it->second.Reset();
  return it->second;
}

namespace {

// The directory that holds `path` ("." for a bare file name).
std::string DirectoryOf(const std::string& path) {
  const std::string dir = std::filesystem::path(path).parent_path().string();
  return dir.empty() ? "." : dir;
}

// A file: URI for `path` (percent-escapes what URIs reserve).
std::string FileUri(const std::string& path) {
  std::string out = "file:";
  for (const char c : path) {
    if (c == '%' || c == '?' || c == '#') {
      char hex[4];
      std::snprintf(hex, sizeof hex, "%%%02X", static_cast<unsigned char>(c));
      out += hex;
    } else {
      out.push_back(c);
    }
  }
  return out;
}

}  // namespace

void SqliteStore::OpenFile() {
  if (std::error_code ec; std::filesystem::is_directory(path_, ec)) {
    throw StoreError("'" + path_ + "' is a directory, not a database file");
  }
  // A writer needs the file and its directory writable (the WAL and its index live beside it):
  // say so before SQLite's generic "unable to open database file".
  if (!options_.read_only) {
    const bool exists = std::filesystem::exists(path_);
    const std::string dir = DirectoryOf(path_);
    if (exists && ::access(path_.c_str(), W_OK) != 0) {
      throw StoreError("cannot write '" + path_ + "': " + std::strerror(errno));
    }
    if ((exists || options_.create) && std::filesystem::is_directory(dir) &&
        ::access(dir.c_str(), W_OK) != 0) {
      throw StoreError("cannot write '" + path_ + "': its directory '" + dir + "' is not "
                       "writable (" + std::strerror(errno) + "; the database keeps its "
                       "write-ahead log beside it)");
    }
  }
  int flags = options_.read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE;
  if (!options_.read_only && options_.create) flags |= SQLITE_OPEN_CREATE;
  int rc = sqlite3_open_v2(path_.c_str(), &db_, flags | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    throw StoreError("cannot open database '" + path_ + "': " +
                     (db_ != nullptr ? sqlite3_errmsg(db_) : sqlite3_errstr(rc)));
  }
  sqlite3_busy_timeout(db_, options_.busy_timeout_ms);
  std::int64_t app_id = 0, tables = 0;
  const auto identify = [&] {
    Stmt a(db_, "PRAGMA application_id");
    if (a.Step()) app_id = a.Int(0);
    Stmt t(db_, "SELECT count(*) FROM sqlite_master");
    if (t.Step()) tables = t.Int(0);
  };
  try {
    try {
      identify();
    } catch (const StoreError&) {
      // A reader of a WAL database in a directory it cannot write (a read-only mount, a
      // backup medium) cannot create the WAL index; nobody can change the file there, so read
      // it as immutable.
      const std::string dir = DirectoryOf(path_);
      if (!options_.read_only || (sqlite3_errcode(db_) & 0xff) != SQLITE_CANTOPEN ||
          ::access(dir.c_str(), W_OK) == 0) {
        throw;
      }
      std::error_code ec;
      const auto wal = std::filesystem::file_size(path_ + "-wal", ec);
      if (!ec && wal > 0) {  // committed changes that only the WAL holds: immutable would miss them
        throw StoreError("cannot read '" + path_ + "' in the read-only directory '" + dir +
                         "': its write-ahead log '" + path_ + "-wal' holds changes; copy both "
                         "files to a writable directory");
      }
      cache_.clear();
      sqlite3_close_v2(db_);
      db_ = nullptr;
      rc = sqlite3_open_v2((FileUri(path_) + "?immutable=1").c_str(), &db_,
                           SQLITE_OPEN_READONLY | SQLITE_OPEN_URI | SQLITE_OPEN_NOMUTEX,
                           nullptr);
      if (rc != SQLITE_OK) {
        throw StoreError("cannot open database '" + path_ + "': " +
                         (db_ != nullptr ? sqlite3_errmsg(db_) : sqlite3_errstr(rc)));
      }
      identify();
    }
  } catch (const StoreError&) {
    const int code = sqlite3_errcode(db_) & 0xff;
    const std::string why = sqlite3_errmsg(db_);
    if (code == SQLITE_CORRUPT) {
      throw StoreError("'" + path_ + "' is damaged or truncated (" + why +
                       "); restore it from a backup");
    }
    if (code == SQLITE_IOERR || code == SQLITE_FULL) {
      throw StoreError("cannot use '" + path_ + "': " + why + " (is the disk full or failing? "
                       "nothing was changed)");
    }
    if (code == SQLITE_CANTOPEN) throw StoreError("cannot open '" + path_ + "': " + why);
    throw StoreError("'" + path_ + "' is not an rbs database (" +
                     std::string(sqlite3_errmsg(db_)) + ")");
  }
  if (app_id != kApplicationId && !(app_id == 0 && tables == 0)) {
    throw StoreError("'" + path_ + "' is not an rbs database: it was written by another program "
                     "(application_id " + std::to_string(app_id) + ", " +
                     std::to_string(tables) + " schema objects)");
  }
  CheckIdentity(app_id == 0);
  Exec(db_, "PRAGMA foreign_keys = ON");
  // Scans of logged transitions read through a memory map instead of a read() per page.
  Exec(db_, "PRAGMA mmap_size = 1073741824");
  if (!options_.read_only) Exec(db_, "PRAGMA synchronous = NORMAL");
  Changed();  // remember the current data_version
}

void SqliteStore::CheckIdentity(bool fresh) {
  if (fresh) {
    if (options_.read_only) {
      throw StoreError("'" + path_ + "' is empty: create it first (rbs rule add)");
    }
    // Large pages keep the 360 KB observation BLOBs of a transition chunk in short overflow
    // chains (set before the first table exists).
    Exec(db_, "PRAGMA page_size = 65536");
    EnsureWal();
  }
  const std::int64_t version = UserVersion();
  if (version > kStoreVersion) {
    throw StoreError("'" + path_ + "' was written by a newer rbs (store version " +
                     std::to_string(version) + "; this rbs reads versions up to " +
                     std::to_string(kStoreVersion) + ")");
  }
  if (version < kStoreVersion) {
    if (options_.read_only) {
      throw StoreError("'" + path_ + "' has store version " + std::to_string(version) +
                       " and needs a migration: open it once without read-only");
    }
    Migrate();
  }
  Stmt m(db_, "SELECT value FROM meta WHERE key = 'schema_digest'");
  const std::string stored = m.Step() ? m.Text(0) : "";
  if (stored != DigestHex(schema_.Digest())) {
    Stmt n(db_, "SELECT value FROM meta WHERE key = 'schema_name'");
    const std::string name = n.Step() ? n.Text(0) : "?";
    throw StoreError("'" + path_ + "' was created for schema '" + name + "' (digest " + stored +
                     "), not for the schema in use '" + schema_.name() + "' (digest " +
                     DigestHex(schema_.Digest()) + "); pass --schema with the schema it was "
                     "created for");
  }
}

void SqliteStore::EnsureWal() {
  // Switching the journal mode needs the file to itself; SQLite reports BUSY at once instead of
  // waiting, so wait here while another connection is creating the same new file.
  for (int waited_ms = 0;; waited_ms += 5) {
    const int rc = sqlite3_exec(db_, "PRAGMA journal_mode = WAL", nullptr, nullptr, nullptr);
    if (rc == SQLITE_OK) return;
    if ((rc != SQLITE_BUSY && rc != SQLITE_LOCKED) || waited_ms >= options_.busy_timeout_ms) {
      throw StoreError("cannot switch '" + path_ + "' to WAL: " + sqlite3_errmsg(db_));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

std::int64_t SqliteStore::UserVersion() {
  Stmt v(db_, "PRAGMA user_version");
  return v.Step() ? v.Int(0) : 0;
}

void SqliteStore::Migrate() {
  Transaction txn(db_);
  // Under the write lock: another process opening the same new file may have migrated it
  // between our first look and now.
  const int from = static_cast<int>(UserVersion());
  if (from >= kStoreVersion) {
    txn.Commit();
    return;
  }
  for (int v = from; v < kStoreVersion; ++v) Exec(db_, kMigrations[v]);
  if (from == 0) {
    const std::string now = sqlite::NowUtc();
    Stmt meta(db_, "INSERT INTO meta(key, value) VALUES (?, ?)");
    const std::pair<std::string, std::string> rows[] = {
        {"schema_name", schema_.name()},
        {"schema_digest", DigestHex(schema_.Digest())},
        {"schema_json", SchemaToJson(schema_)},
        {"created_at", now},
        {"created_by", options_.actor},
        {"language_version", std::to_string(kLanguageVersion)}};
    for (const auto& [k, v] : rows) meta.Bind(1, k).Bind(2, v).Run();
    Stmt rs(db_, "INSERT INTO ruleset(id, parent_id, digest, created_at, created_by, note) "
                 "VALUES (1, NULL, ?, ?, ?, 'empty rule base')");
    rs.Bind(1, sqlite::HashHex("")).Bind(2, now).Bind(3, options_.actor).Run();
    Exec(db_, "INSERT INTO head(id, ruleset_id) VALUES (1, 1)");
  }
  Exec(db_, "PRAGMA user_version = " + std::to_string(kStoreVersion));
  Exec(db_, "PRAGMA application_id = " + std::to_string(kApplicationId));
  Audit("store_migrated", "{\"from\": " + std::to_string(from) + ", \"to\": " +
                              std::to_string(kStoreVersion) + "}");
  txn.Commit();
}

void SqliteStore::Audit(const std::string& event, const std::string& payload_json) {
  Prepared("INSERT INTO audit(at, actor, event, payload) VALUES (?, ?, ?, ?)")
      .Bind(1, sqlite::NowUtc()).Bind(2, options_.actor).Bind(3, event).Bind(4, payload_json)
      .Run();
}

bool SqliteStore::Changed() {
  Stmt& st = Prepared("PRAGMA data_version");
  const std::int64_t v = st.Step() ? st.Int(0) : -1;
  st.Reset();
  const bool changed = data_version_ != -1 && v != data_version_;
  data_version_ = v;
  return changed;
}

// ---- rules ----

std::vector<RuleRecord> SqliteStore::QueryRules(const std::string& where,
                                                const std::string& arg) const {
  const std::string sql =
      "SELECT r.id, v.id, r.name, v.version, v.source, v.doc, v.mistake_class, v.actions, "
      "v.rule_key, v.author, v.incident_id, v.parent_version_id, v.created_at, "
      "v.id IN (SELECT rule_version_id FROM ruleset_member WHERE ruleset_id = "
      "(SELECT ruleset_id FROM head)), "
      "(SELECT at FROM retirement t WHERE t.version_id = v.id ORDER BY t.id DESC LIMIT 1), "
      "(SELECT why FROM retirement t WHERE t.version_id = v.id ORDER BY t.id DESC LIMIT 1), "
      "(SELECT actor FROM retirement t WHERE t.version_id = v.id ORDER BY t.id DESC LIMIT 1) "
      "FROM rule_version v JOIN rule r ON v.rule_id = r.id WHERE " + where +
      " ORDER BY r.name, v.version";
  Stmt& st = Prepared(sql);
  if (!arg.empty()) st.Bind(1, arg);
  std::vector<RuleRecord> out;
  while (st.Step()) {
    RuleRecord r;
    r.rule_id = st.Int(0);
    r.version_id = st.Int(1);
    r.name = st.Text(2);
    r.version = static_cast<int>(st.Int(3));
    r.canonical = st.Text(4);
    r.doc = st.Text(5);
    r.mistake_class = st.Text(6);
    r.actions = SplitSpaces(st.Text(7));
    r.key = st.Text(8);
    r.author = st.Text(9);
    if (!st.IsNull(10)) r.incident_id = st.Int(10);
    if (!st.IsNull(11)) r.parent_version_id = st.Int(11);
    r.created_at = st.Text(12);
    r.active = st.Int(13) != 0;
    r.retired_at = st.Text(14);
    r.retired_why = st.Text(15);
    r.retired_by = st.Text(16);
    out.push_back(std::move(r));
  }
  st.Reset();
  return out;
}

std::vector<RuleRecord> SqliteStore::ActiveRules() const {
  return QueryRules("v.id IN (SELECT rule_version_id FROM ruleset_member WHERE ruleset_id = "
                    "(SELECT ruleset_id FROM head))", "");
}

std::vector<RuleRecord> SqliteStore::ListRules(bool include_retired) const {
  if (!include_retired) return ActiveRules();
  return QueryRules("v.version = (SELECT max(version) FROM rule_version w WHERE w.rule_id = "
                    "v.rule_id)", "");
}

std::optional<RuleRecord> SqliteStore::FindRule(const std::string& name) const {
  std::vector<RuleRecord> r = QueryRules(
      "r.name = ?1 AND v.version = (SELECT max(version) FROM rule_version w WHERE w.rule_id = "
      "v.rule_id)", name);
  if (r.empty()) return std::nullopt;
  return r.front();
}

RuleSetRecord SqliteStore::HeadRuleSet() const {
  RuleSetRecord rs;
  Stmt& st = Prepared("SELECT s.id, s.parent_id, s.digest, s.created_at, s.created_by, s.note "
                      "FROM ruleset s JOIN head h ON h.ruleset_id = s.id");
  if (st.Step()) {
    rs.id = st.Int(0);
    if (!st.IsNull(1)) rs.parent_id = st.Int(1);
    rs.digest = st.Text(2);
    rs.created_at = st.Text(3);
    rs.created_by = st.Text(4);
    rs.note = st.Text(5);
  }
  st.Reset();
  Stmt& m = Prepared("SELECT rule_version_id FROM ruleset_member WHERE ruleset_id = ? "
                     "ORDER BY rule_version_id");
  m.Bind(1, rs.id);
  while (m.Step()) rs.members.push_back(m.Int(0));
  m.Reset();
  return rs;
}

std::optional<std::vector<RuleRecord>> SqliteStore::RuleSetRules(std::int64_t ruleset_id) const {
  Stmt& st = Prepared("SELECT count(*) FROM ruleset WHERE id = ?");
  st.Bind(1, ruleset_id);
  const bool exists = st.Step() && st.Int(0) > 0;
  st.Reset();
  if (!exists) return std::nullopt;
  return QueryRules("v.id IN (SELECT rule_version_id FROM ruleset_member WHERE ruleset_id = ?1)",
                    std::to_string(ruleset_id));
}

std::string SqliteStore::RuleSetDigest(std::vector<std::string> keys) {
  std::sort(keys.begin(), keys.end());
  std::string all;
  for (const std::string& k : keys) all += k + "\n";
  return sqlite::HashHex(all);
}

std::optional<std::int64_t> SqliteStore::FindRuleSet(const std::vector<std::string>& keys) const {
  Stmt& st = Prepared("SELECT id FROM ruleset WHERE digest = ? "
                      "ORDER BY id = (SELECT ruleset_id FROM head) DESC, id DESC LIMIT 1");
  st.Bind(1, RuleSetDigest(keys));
  std::optional<std::int64_t> id;
  if (st.Step()) id = st.Int(0);
  st.Reset();
  return id;
}

std::int64_t SqliteStore::NewRuleSet(const std::vector<std::int64_t>& members,
                                     const std::string& note) {
  const RuleSetRecord head = HeadRuleSet();
  std::vector<std::string> keys;
  for (std::int64_t id : members) {
    Stmt& k = Prepared("SELECT rule_key FROM rule_version WHERE id = ?");
    k.Bind(1, id);
    if (k.Step()) keys.push_back(k.Text(0));
    k.Reset();
  }
  Prepared("INSERT INTO ruleset(parent_id, digest, created_at, created_by, note) "
           "VALUES (?, ?, ?, ?, ?)")
      .Bind(1, head.id).Bind(2, RuleSetDigest(std::move(keys))).Bind(3, sqlite::NowUtc())
      .Bind(4, options_.actor).Bind(5, note).Run();
  const std::int64_t id = sqlite3_last_insert_rowid(db_);
  for (std::int64_t m : members) {
    Prepared("INSERT INTO ruleset_member(ruleset_id, rule_version_id) VALUES (?, ?)")
        .Bind(1, id).Bind(2, m).Run();
  }
  Prepared("UPDATE head SET ruleset_id = ? WHERE id = 1").Bind(1, id).Run();
  Audit("head_moved", "{\"from\": " + std::to_string(head.id) + ", \"to\": " +
                          std::to_string(id) + ", \"rules\": " +
                          std::to_string(members.size()) + ", \"note\": " + json::Quote(note) +
                          "}");
  return id;
}

// A rule set with a cycle through forbidden/allowed has no meaning (strata.h): refused even
// when forced, since no shield could be compiled from it. Only chained rules can close one, so
// the active rules are parsed only when some rule involved is chained.
void SqliteStore::RefuseCycle(const std::vector<RuleRecord>& active,
                              const std::vector<NewRule>& rules) const {
  auto chained_text = [](const std::string& t) {
    return t.find("forbidden(") != std::string::npos || t.find("allowed(") != std::string::npos;
  };
  bool any = false;
  for (const NewRule& n : rules) any = any || n.rule.tests != 0;
  for (const RuleRecord& a : active) any = any || chained_text(a.canonical);
  if (!any) return;
  std::vector<Rule> set;
  for (const RuleRecord& a : active) {
    RuleParseResult p = ParseRules(a.canonical, a.name, schema_);
    if (p.ok() && p.rules.size() == 1) set.push_back(std::move(p.rules.front()));
  }
  for (const NewRule& n : rules) set.push_back(n.rule);
  std::string cycle;
  if (!Stratify(set, &cycle, &schema_)) {
    throw StoreError("the rules would depend on each other in a cycle through forbidden/"
                     "allowed: " + cycle);
  }
}

std::vector<std::int64_t> SqliteStore::AddRules(const std::vector<NewRule>& submitted,
                                                const std::string& note,
                                                const CommitGuard& guard) {
  if (options_.read_only) throw StoreError("'" + path_ + "' is open read-only");
  Transaction txn(db_);  // BEGIN IMMEDIATE: no other writer until it ends
  std::optional<Recheck> recheck;
  if (guard.checked_against) {
    const RuleSetRecord head = HeadRuleSet();
    if (head.id != *guard.checked_against) {
      if (!guard.recheck) {
        throw StoreError("the base changed since the rules were checked (rule set " +
                         std::to_string(*guard.checked_against) + ", now " +
                         std::to_string(head.id) + "); nothing was committed: check them again");
      }
      recheck = guard.recheck(head);  // may read through this connection, inside the txn
    }
  }
  const std::vector<NewRule>& rules = recheck ? recheck->rules : submitted;
  if (recheck) {
    for (const auto& [event, payload] : recheck->audit) {
      std::string error;
      if (!json::Parse(payload, &error)) {
        throw StoreError("audit payload for '" + event + "' is not JSON: " + error);
      }
      Audit(event, payload);
    }
    if (rules.empty()) {
      txn.Commit();
      return {};
    }
  }
  const std::vector<RuleRecord> active = ActiveRules();
  std::vector<std::string> keys;
  std::set<std::string> names;
  for (const NewRule& n : rules) {
    const std::string key = n.key.empty() ? RuleKey(n.rule, schema_) : n.key;
    if (!names.insert(n.rule.name).second) {
      throw StoreError("rule '" + n.rule.name + "' appears twice in one submission");
    }
    for (const RuleRecord& a : active) {
      if (a.name == n.rule.name) {
        throw StoreError("rule '" + n.rule.name + "' is already active (version " +
                         std::to_string(a.version) + "); retire it first to replace it");
      }
      if (a.key == key) {
        throw StoreError("rule '" + n.rule.name + "' duplicates the active rule '" + a.name +
                         "' (same actions and condition)");
      }
    }
    for (std::size_t k = 0; k < keys.size(); ++k) {
      if (keys[k] == key) {
        throw StoreError("rule '" + n.rule.name + "' duplicates rule '" +
                         rules[k].rule.name + "' of the same submission");
      }
    }
    keys.push_back(key);
  }
  RefuseCycle(active, rules);
  std::vector<std::int64_t> ids;
  const std::string now = sqlite::NowUtc();
  for (std::size_t i = 0; i < rules.size(); ++i) {
    const NewRule& n = rules[i];
    Prepared("INSERT OR IGNORE INTO rule(name, created_at) VALUES (?, ?)")
        .Bind(1, n.rule.name).Bind(2, now).Run();
    Stmt& q = Prepared("SELECT r.id, (SELECT max(version) FROM rule_version w WHERE w.rule_id = "
                       "r.id), (SELECT id FROM rule_version w WHERE w.rule_id = r.id ORDER BY "
                       "version DESC LIMIT 1) FROM rule r WHERE r.name = ?");
    q.Bind(1, n.rule.name);
    q.Step();
    const std::int64_t rule_id = q.Int(0);
    const std::int64_t version = q.IsNull(1) ? 1 : q.Int(1) + 1;
    const std::int64_t parent = q.IsNull(2) ? 0 : q.Int(2);
    q.Reset();
    std::string actions;
    for (int a : n.rule.actions) {
      actions += (actions.empty() ? "" : " ") + schema_.actions().at(static_cast<std::size_t>(a));
    }
    Stmt& ins = Prepared(
        "INSERT INTO rule_version(rule_id, version, source, doc, mistake_class, actions, "
        "rule_key, key_hash, schema_digest, language_version, author, incident_id, "
        "parent_version_id, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
    ins.Bind(1, rule_id).Bind(2, version).Bind(3, n.rule.canonical).Bind(4, n.rule.doc)
        .Bind(5, n.rule.mistake_class).Bind(6, actions).Bind(7, keys[i])
        .Bind(8, sqlite::HashHex(keys[i])).Bind(9, DigestHex(schema_.Digest()))
        .Bind(10, static_cast<std::int64_t>(kLanguageVersion)).Bind(11, n.author);
    if (n.incident_id) ins.Bind(12, *n.incident_id); else ins.BindNull(12);
    if (parent != 0) ins.Bind(13, parent); else ins.BindNull(13);
    ins.Bind(14, now).Run();
    const std::int64_t vid = sqlite3_last_insert_rowid(db_);
    ids.push_back(vid);
    for (const CheckRecord& c : n.checks) InsertCheck(c, vid);
    for (const auto& [event, payload] : n.audit) {
      std::string error;
      if (!json::Parse(payload, &error)) {
        throw StoreError("audit payload for '" + event + "' is not JSON: " + error);
      }
      Audit(event, payload);
    }
    Audit("rule_accepted", "{\"name\": " + json::Quote(n.rule.name) + ", \"version\": " +
                               std::to_string(version) + ", \"version_id\": " +
                               std::to_string(vid) + ", \"author\": " + json::Quote(n.author) +
                               "}");
  }
  std::vector<std::int64_t> members;
  for (const RuleRecord& a : active) members.push_back(a.version_id);
  members.insert(members.end(), ids.begin(), ids.end());
  NewRuleSet(members, note);
  txn.Commit();
  return ids;
}

void SqliteStore::RetireRule(const std::string& name, const std::string& why) {
  if (options_.read_only) throw StoreError("'" + path_ + "' is open read-only");
  if (why.empty()) throw StoreError("a retirement needs a reason (--why TEXT)");
  Transaction txn(db_);
  const std::vector<RuleRecord> active = ActiveRules();
  std::vector<std::int64_t> members;
  const RuleRecord* target = nullptr;
  for (const RuleRecord& a : active) {
    if (a.name == name) {
      target = &a;
    } else {
      members.push_back(a.version_id);
    }
  }
  if (target == nullptr) {
    std::vector<std::string> names;
    for (const RuleRecord& a : active) names.push_back(a.name);
    std::string hint;
    int best = 4;
    for (const std::string& n : names) {
      const int d = EditDistance(n, name);
      if (d < best) {
        best = d;
        hint = " (did you mean '" + n + "'?)";
      }
    }
    throw StoreError("no active rule named '" + name + "'" + hint);
  }
  Prepared("INSERT INTO retirement(rule_id, version_id, at, actor, why) VALUES (?, ?, ?, ?, ?)")
      .Bind(1, target->rule_id).Bind(2, target->version_id).Bind(3, sqlite::NowUtc())
      .Bind(4, options_.actor).Bind(5, why).Run();
  Audit("rule_retired", "{\"name\": " + json::Quote(name) + ", \"version_id\": " +
                            std::to_string(target->version_id) + ", \"why\": " + json::Quote(why) +
                            "}");
  NewRuleSet(members, "retired " + name);
  txn.Commit();
}

}  // namespace rbs::rulebase
