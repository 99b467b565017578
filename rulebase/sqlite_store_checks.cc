// The SQLite store: check results and the append-only audit log.
#include <algorithm>

#include "json/json.h"
#include "rulebase/sqlite_store.h"

namespace rbs::rulebase {

using sqlite::Stmt;
using sqlite::Transaction;

// ---- checks and the audit log ----

std::int64_t SqliteStore::InsertCheck(const CheckRecord& c, std::int64_t version_id) {
  std::string error;
  if (!json::Parse(c.evidence_json, &error) || !json::Parse(c.limits_json, &error)) {
    throw StoreError("check '" + c.kind + "': evidence and limits must be JSON (" + error + ")");
  }
  Stmt& st = Prepared(
      "INSERT INTO check_result(rule_version_id, against_ruleset_id, kind, result, evidence, "
      "solver_version, limits, elapsed_ms, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)");
  st.Bind(1, version_id);
  if (c.against_ruleset_id) st.Bind(2, *c.against_ruleset_id); else st.BindNull(2);
  st.Bind(3, c.kind).Bind(4, c.result).Bind(5, c.evidence_json).Bind(6, c.solver_version)
      .Bind(7, c.limits_json).Bind(8, c.ms)
      .Bind(9, c.created_at.empty() ? sqlite::NowUtc() : c.created_at);
  try {
    st.Run();
  } catch (const StoreError&) {
    throw StoreError("check '" + c.kind + "' on rule version " + std::to_string(version_id) +
                     ": result must be pass, fail, unknown or skipped (got '" + c.result +
                     "') and the rule version must exist");
  }
  return sqlite3_last_insert_rowid(db_);
}

std::int64_t SqliteStore::RecordCheck(const CheckRecord& check) {
  Transaction txn(db_);
  const std::int64_t id = InsertCheck(check, check.rule_version_id);
  Audit("check_run", "{\"rule_version_id\": " + std::to_string(check.rule_version_id) +
                         ", \"kind\": " + json::Quote(check.kind) + ", \"result\": " +
                         json::Quote(check.result) + "}");
  txn.Commit();
  return id;
}

std::vector<CheckRecord> SqliteStore::Checks(std::int64_t rule_version_id) const {
  Stmt& st = Prepared("SELECT id, rule_version_id, against_ruleset_id, kind, result, evidence, "
                      "solver_version, limits, elapsed_ms, created_at FROM check_result "
                      "WHERE rule_version_id = ? ORDER BY id");
  st.Bind(1, rule_version_id);
  std::vector<CheckRecord> out;
  while (st.Step()) {
    CheckRecord c;
    c.id = st.Int(0);
    c.rule_version_id = st.Int(1);
    if (!st.IsNull(2)) c.against_ruleset_id = st.Int(2);
    c.kind = st.Text(3);
    c.result = st.Text(4);
    c.evidence_json = st.Text(5);
    c.solver_version = st.Text(6);
    c.limits_json = st.Text(7);
    c.ms = st.Real(8);
    c.created_at = st.Text(9);
    out.push_back(std::move(c));
  }
  st.Reset();
  return out;
}

void SqliteStore::RecordDecision(const std::string& event, const std::string& payload_json) {
  std::string error;
  if (!json::Parse(payload_json, &error)) {
    throw StoreError("audit payload for '" + event + "' is not JSON: " + error);
  }
  Transaction txn(db_);
  Audit(event, payload_json);
  txn.Commit();
}

std::vector<AuditEvent> SqliteStore::AuditLog(std::int64_t limit) const {
  Stmt& st = Prepared("SELECT id, at, actor, event, payload FROM audit ORDER BY id DESC LIMIT ?");
  st.Bind(1, limit);
  std::vector<AuditEvent> out;
  while (st.Step()) out.push_back({st.Int(0), st.Text(1), st.Text(2), st.Text(3), st.Text(4)});
  st.Reset();
  std::reverse(out.begin(), out.end());
  return out;
}

}  // namespace rbs::rulebase
