// `rbs shield eval OBS.csv [--json]`: the compiled shield on observations from a file
// (rules.md section 6).
#include <algorithm>
#include <cstdio>

#include "cli/args.h"
#include "cli/cmd_rule_common.h"
#include "cli/commands.h"
#include "rulebase/compiled.h"
#include "json/json.h"
#include "rulebase/obs_csv.h"
#include "rulebase/schema_json.h"

namespace rbs::cli {
namespace {

int ShieldEval(int argc, char** argv) {
  Options opts("rbs shield eval", "print the forbidden actions and fired rules per observation");
  opts.Positional("OBS", "CSV of observations, as for 'rbs log import' (action column optional)");
  AddStoreOptions(&opts);
  opts.Flag("rules", "", "evaluate the rules of this file instead of the database's");
  AddPreludeOption(&opts);
  opts.Switch("json", "one JSON array with an object per row");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  std::vector<rulebase::Rule> rules;
  if (opts.Has("rules")) {
    if (!ReadRuleFile(opts.Get("rules"), schema, &rules, PreludeFromOptions(opts))) {
      return kUsage;
    }
  } else {
    rules = LoadActiveRules(*OpenStore(opts, schema, true, true));
  }
  std::string error;
  std::optional<std::string> text = rulebase::ReadTextFile(opts.Positional(0), &error);
  if (!text) throw UsageError(error);
  std::optional<rulebase::ObservationTable> t =
      rulebase::ParseObservationCsv(*text, opts.Positional(0), schema, false, &error);
  if (!t) throw UsageError(error);
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(schema, rules));
  // As in training and in Python: an observation that breaks a domain invariant is refused
  // (every action forbidden), since the verifier's proofs do not cover it.
  eval.set_check_invariants(true);
  const std::size_t dim = static_cast<std::size_t>(schema.size());
  json::Json out = json::Json::array();
  for (int i = 0; i < t->rows; ++i) {
    const std::span<const double> obs(t->observations.data() + static_cast<std::size_t>(i) * dim,
                                      dim);
    const rulebase::ShieldResult r = eval.Evaluate(obs, true);
    std::vector<std::string> forbidden, fired;
    for (int a = 0; a < schema.action_count(); ++a) {
      if (r.forbidden & (1u << a)) forbidden.push_back(schema.actions()[static_cast<std::size_t>(a)]);
    }
    for (int k : r.fired) fired.push_back(rules[static_cast<std::size_t>(k)].name);
    std::sort(fired.begin(), fired.end());
    const std::string refused = r.bad_input.Describe(schema);
    if (opts.Has("json")) {
      json::Json row = {{"row", i}, {"forbidden", forbidden}, {"fired", fired}};
      if (!refused.empty()) row["refused"] = refused;
      out.push_back(std::move(row));
      continue;
    }
    std::string line = "row " + std::to_string(i) + ": forbidden";
    if (forbidden.empty()) line += " (none)";
    for (const std::string& a : forbidden) line += " " + a;
    if (!fired.empty()) {
      line += "; fired";
      for (const std::string& n : fired) line += " " + n;
    }
    if (!refused.empty()) line += "; refused: " + refused;
    std::printf("%s\n", line.c_str());
  }
  if (opts.Has("json")) std::printf("%s\n", json::Dump(out).c_str());
  return kOk;
}

}  // namespace

int RunShield(int argc, char** argv) {
  static const std::vector<Subcommand> kSubcommands = {
      {"eval", "OBS.csv", "forbidden actions and fired rules per observation", ShieldEval},
  };
  return RunGroup("rbs shield", kSubcommands,
                  "options:\n"
                  "  --db PATH      the rule database (default ./rbs.db)\n"
                  "  --schema FILE  a JSON schema file (default: the built-in highway schema)\n"
                  "  --rules FILE   evaluate this rule file instead of the database's rules\n"
                  "  --json         one JSON array with an object per row\n",
                  argc, argv);
}

}  // namespace rbs::cli
