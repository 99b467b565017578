#include "cli/cmd_rule_common.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "loop/data.h"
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

void AddPreludeOption(Options* opts) {
  opts->Flag("prelude", "",
             "a rule file whose consts and defs the rules may use (its own rules are left out); "
             "'library': the expert library's (examples/rules/highway.rules, found from any "
             "directory), e.g. its ego-frame helpers lon(v), lat(v), gap(v)");
}

std::string PreludeFromOptions(const Options& opts) {
  if (!opts.Has("prelude")) return "";
  if (opts.Get("prelude") != "library") return opts.Get("prelude");
  const std::string path = loop::FindDataFile("rules/highway.rules");
  if (path.empty()) {
    throw UsageError("--prelude library: the expert library rules/highway.rules was found "
                     "neither in ./examples, $RBS_DATA_DIR nor next to this rbs; give its path");
  }
  return path;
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

namespace {

// The consts and defs of a prelude file, its rules blanked out: every other byte of a rule
// becomes a space, so lines and columns stay those of the prelude file.
std::string PreludeDeclarations(const std::string& path, const std::string& text) {
  std::vector<rulebase::Diagnostic> diags;
  const rulebase::SynFile f = rulebase::ParseSyntax(text, path, &diags);
  if (!diags.empty()) {
    throw UsageError("--prelude " + diags.front().ToString());
  }
  // Offsets of each line's start, to turn (line, column) into a byte offset.
  std::vector<std::size_t> line_start{0};
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '\n') line_start.push_back(i + 1);
  }
  const auto offset = [&](const rulebase::SourceLoc& loc) {
    return line_start.at(static_cast<std::size_t>(loc.line - 1)) +
           static_cast<std::size_t>(loc.col - 1);
  };
  std::vector<std::size_t> starts;  // every declaration's first byte, in source order
  for (const auto& [kind, index] : f.order) {
    const auto i = static_cast<std::size_t>(index);
    starts.push_back(offset(kind == 0 ? f.consts[i].loc : kind == 1 ? f.defs[i].loc
                                                                    : f.rules[i].loc));
  }
  std::string out = text;
  for (std::size_t k = 0; k < f.order.size(); ++k) {
    if (f.order[k].first != 2) continue;
    const std::size_t end = k + 1 < starts.size() ? starts[k + 1] : text.size();
    for (std::size_t i = starts[k]; i < end; ++i) {
      if (out[i] != '\n') out[i] = ' ';
    }
  }
  return out;
}

}  // namespace

bool ReadRuleFile(const std::string& path, const rulebase::Schema& schema,
                  std::vector<rulebase::Rule>* rules, const std::string& prelude_path) {
  std::string error;
  std::optional<std::string> text = rulebase::ReadTextFile(path, &error);
  if (!text) throw UsageError(error);
  std::string prelude;
  if (!prelude_path.empty()) {
    std::optional<std::string> p = rulebase::ReadTextFile(prelude_path, &error);
    if (!p) throw UsageError("--prelude: " + error);
    prelude = PreludeDeclarations(prelude_path, *p) + "\n";
  }
  const int prelude_lines =
      static_cast<int>(std::count(prelude.begin(), prelude.end(), '\n'));
  rulebase::RuleParseResult r = rulebase::ParseRules(prelude + *text, path, schema);
  if (!r.ok()) {
    for (rulebase::Diagnostic& d : r.diagnostics) {
      if (d.loc.line <= prelude_lines) {
        d.file = prelude_path;  // a declaration of the prelude (a clash with the file's names)
      } else {
        d.loc.line -= prelude_lines;
      }
    }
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
