#pragma once
// The SQLite implementation of Store (private to rulebase/).
#include <map>

#include "rulebase/sqlite_util.h"
#include "rulebase/store.h"

namespace rbs::rulebase {

class SqliteStore final : public Store {
 public:
  SqliteStore(const std::string& path, const Schema& schema, const StoreOptions& options);
  ~SqliteStore() override;

  const std::string& path() const override { return path_; }
  const Schema& schema() const override { return schema_; }

  using Store::AddRules;
  std::vector<std::int64_t> AddRules(const std::vector<NewRule>& rules, const std::string& note,
                                     const CommitGuard& guard) override;
  void RetireRule(const std::string& name, const std::string& why) override;
  std::vector<RuleRecord> ListRules(bool include_retired) const override;
  std::optional<RuleRecord> FindRule(const std::string& name) const override;
  std::vector<RuleRecord> ActiveRules() const override;
  RuleSetRecord HeadRuleSet() const override;
  std::optional<std::vector<RuleRecord>> RuleSetRules(std::int64_t ruleset_id) const override;
  std::optional<std::int64_t> FindRuleSet(const std::vector<std::string>& keys) const override;

  std::int64_t RecordCheck(const CheckRecord& check) override;
  std::vector<CheckRecord> Checks(std::int64_t rule_version_id) const override;
  void RecordDecision(const std::string& event, const std::string& payload_json) override;
  std::vector<AuditEvent> AuditLog(std::int64_t limit) const override;

  std::int64_t AddIncident(const IncidentRecord& incident) override;
  std::optional<IncidentRecord> GetIncident(std::int64_t id) const override;
  std::vector<IncidentRecord> ListIncidents() const override;
  void RecordRun(const RunRecord& run) override;
  std::vector<RunRecord> ListRuns() const override;
  void FinishRun(const std::string& run_id, const std::string& summary_json) override;
  void AddFiringCounts(const std::string& run_id,
                       const std::vector<std::pair<std::string, std::int64_t>>& counts) override;
  std::vector<std::pair<std::string, std::int64_t>> FiringCounts() const override;

  std::int64_t AppendTransitions(const TransitionRows& rows) override;
  std::vector<std::int64_t> AppendTransitions(const std::vector<TransitionRows>& batches) override;
  void ForEachTransitionChunk(std::uint32_t action_filter,
                              const std::function<void(const TransitionChunk&)>& visit)
      const override;
  TransitionStats GetTransitionStats() const override;

  bool Changed() override;

 private:
  void RefuseCycle(const std::vector<RuleRecord>& active, const std::vector<NewRule>& rules) const;
  void OpenFile();
  void CheckIdentity(bool fresh);
  // Brings the layout to kStoreVersion in one write transaction (a no-op when another
  // connection already did).
  void Migrate();
  std::int64_t UserVersion();
  void EnsureWal();
  sqlite::Stmt& Prepared(const std::string& sql) const;  // cached prepared statement
  void Audit(const std::string& event, const std::string& payload_json);
  std::int64_t NewRuleSet(const std::vector<std::int64_t>& members, const std::string& note);
  // The digest of a rule set with these member keys (RuleSetRecord::digest).
  static std::string RuleSetDigest(std::vector<std::string> keys);
  std::vector<RuleRecord> QueryRules(const std::string& where, const std::string& arg) const;
  std::int64_t InsertCheck(const CheckRecord& check, std::int64_t version_id);
  void ValidateTransitions(const TransitionRows& rows) const;
  std::int64_t AppendInTransaction(const TransitionRows& rows);  // the caller holds the txn

  std::string path_;
  Schema schema_;
  StoreOptions options_;
  sqlite3* db_ = nullptr;
  mutable std::map<std::string, sqlite::Stmt> cache_;
  std::int64_t data_version_ = -1;
};

}  // namespace rbs::rulebase
