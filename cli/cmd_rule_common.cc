#include "cli/cmd_rule_common.h"

#include <cstdio>
#include <filesystem>

#include "loop/sim_env.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"

namespace rbs::cli {

using loop::HighwaySchema;

void AddStoreOptions(Options* opts) {
  opts->Flag("db", "./rbs.db", "the rule database (SQLite file)");
  opts->Flag("schema", "", "a JSON schema file (default: the built-in highway schema)");
}

rulebase::Schema SchemaFromOptions(const Options& opts) {
  if (!opts.Has("schema")) return HighwaySchema();
  std::string error;
  std::optional<rulebase::Schema> s = rulebase::LoadSchemaFile(opts.Get("schema"), &error);
  if (!s) throw UsageError("--schema: " + error);
  return *s;
}

bool StoreExists(const Options& opts) { return std::filesystem::exists(opts.Get("db")); }

std::unique_ptr<rulebase::Store> OpenStore(const Options& opts, const rulebase::Schema& schema,
                                           bool read_only, bool must_exist) {
  const std::string path = opts.Get("db");
  if (must_exist && !std::filesystem::exists(path)) {
    throw UsageError("no rule database at '" + path + "' (create one with 'rbs rule add FILE', "
                     "or pass --db PATH)");
  }
  rulebase::StoreOptions so;
  so.read_only = read_only;
  const char* user = std::getenv("USER");
  so.actor = user != nullptr && *user != '\0' ? user : "rbs";
  try {
    return rulebase::Store::Open(path, schema, so);
  } catch (const rulebase::StoreError& e) {
    throw UsageError(std::string("--db: ") + e.what());
  }
}

bool ReadRuleFile(const std::string& path, const rulebase::Schema& schema,
                  std::vector<rulebase::Rule>* rules) {
  std::string error;
  std::optional<std::string> text = rulebase::ReadTextFile(path, &error);
  if (!text) throw UsageError(error);
  rulebase::RuleParseResult r = rulebase::ParseRules(*text, path, schema);
  if (!r.ok()) {
    std::fputs(r.ErrorText().c_str(), stderr);
    return false;
  }
  *rules = std::move(r.rules);
  return true;
}

std::string ActionNames(const rulebase::Rule& rule, const rulebase::Schema& schema) {
  std::string out;
  for (int a : rule.actions) {
    out += (out.empty() ? "" : " ") + schema.actions().at(static_cast<std::size_t>(a));
  }
  return out;
}

}  // namespace rbs::cli
