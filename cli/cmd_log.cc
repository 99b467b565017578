// `rbs log import FILE.csv`, `rbs log stats` (rules.md section 5).
#include <cstdio>
#include <map>

#include "cli/args.h"
#include "cli/cmd_rule_common.h"
#include "cli/commands.h"
#include "json/json.h"
#include "loop/store_commands.h"
#include "rulebase/obs_csv.h"
#include "rulebase/schema_json.h"

namespace rbs::cli {
namespace {

int LogImport(int argc, char** argv) {
  Options opts("rbs log import", "add logged safe transitions from a CSV file");
  opts.Positional("FILE", "CSV: header 'action,<feature>,...' (optional task, episode, step)");
  AddStoreOptions(&opts);
  opts.Flag("run", "import", "the run id stored with the transitions");
  opts.Epilog("Columns are the schema's feature names (ego.x, vehicles.0.x, lane_left_exists,\n"
              "...); missing feature columns are 0. The whole file is checked before anything\n"
              "is written.");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  std::string error;
  std::optional<std::string> text = rulebase::ReadTextFile(opts.Positional(0), &error);
  if (!text) throw UsageError(error);
  std::optional<rulebase::ObservationTable> t =
      rulebase::ParseObservationCsv(*text, opts.Positional(0), schema, true, &error);
  if (!t) throw UsageError(error);
  auto store = OpenStore(opts, schema, false, false);
  for (const loop::ImportedTask& task :
       loop::ImportTransitions(store.get(), *t, schema, opts.Get("run"))) {
    std::printf("task %s: %lld transitions read, %lld stored or sampled in\n", task.task.c_str(),
                static_cast<long long>(task.read), static_cast<long long>(task.kept));
  }
  std::printf("imported %d transitions into %s\n", t->rows, store->path().c_str());
  return kOk;
}

int LogStats(int argc, char** argv) {
  Options opts("rbs log stats", "count the logged safe transitions per task and action");
  AddStoreOptions(&opts);
  opts.Switch("json", "print JSON");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  auto store = OpenStore(opts, schema, true, true);
  const rulebase::TransitionStats st = store->GetTransitionStats();
  if (opts.Has("json")) {
    std::printf("%s\n", loop::TransitionStatsJson(st, schema).c_str());
    return kOk;
  }
  std::printf("%-14s %10s %10s", "task", "seen", "stored");
  for (const std::string& a : schema.actions()) std::printf(" %10s", a.c_str());
  std::printf("\n");
  std::int64_t total = 0;
  for (const auto& t : st.tasks) {
    std::printf("%-14s %10lld %10lld", t.task.c_str(), static_cast<long long>(t.seen),
                static_cast<long long>(t.stored));
    for (std::int64_t n : t.per_action) std::printf(" %10lld", static_cast<long long>(n));
    std::printf("\n");
    total += t.stored;
  }
  std::printf("%lld transitions stored in %lld chunks (%.1f MB of observations)\n",
              static_cast<long long>(total), static_cast<long long>(st.chunks),
              static_cast<double>(st.bytes) / 1e6);
  return kOk;
}

int LogRuns(int argc, char** argv) {
  Options opts("rbs log runs", "list the training runs recorded in the database");
  AddStoreOptions(&opts);
  opts.Switch("json", "print a JSON array");
  opts.Epilog("A run is 'finished' once training wrote its summary; a run that was killed or\n"
              "failed stays 'unfinished' (its incidents, rules and transitions are kept).");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  auto store = OpenStore(opts, schema, true, true);
  const std::vector<rulebase::RunRecord> runs = store->ListRuns();
  if (opts.Has("json")) {
    std::string out = "[";
    for (const rulebase::RunRecord& r : runs) {
      out += std::string(out.size() > 1 ? ", " : "") + "{\"id\": " + json::Quote(r.id) +
             ", \"status\": \"" + (r.finished() ? "finished" : "unfinished") +
             "\", \"started_at\": " + json::Quote(r.started_at) + ", \"finished_at\": " +
             (r.finished() ? json::Quote(r.finished_at) : "null") +
             ", \"summary\": " + r.summary_json + "}";
    }
    std::printf("%s]\n", out.c_str());
    return kOk;
  }
  std::printf("%-50s %-10s %-24s %s\n", "run", "status", "started", "finished");
  int unfinished = 0;
  for (const rulebase::RunRecord& r : runs) {
    unfinished += r.finished() ? 0 : 1;
    std::printf("%-50s %-10s %-24s %s\n", r.id.c_str(), r.finished() ? "finished" : "unfinished",
                r.started_at.c_str(), r.finished() ? r.finished_at.c_str() : "-");
  }
  std::printf("%zu run%s, %d unfinished\n", runs.size(), runs.size() == 1 ? "" : "s", unfinished);
  return kOk;
}

}  // namespace

int RunLog(int argc, char** argv) {
  static const std::vector<Subcommand> kSubcommands = {
      {"import", "FILE.csv", "add logged safe transitions from a CSV file", LogImport},
      {"stats", "", "counts per task and action (--json)", LogStats},
      {"runs", "", "the training runs and whether each finished (--json)", LogRuns},
  };
  return RunGroup("rbs log", kSubcommands,
                  "options: (of every subcommand)\n"
                  "  --db PATH        the rule database (default ./rbs.db)\n"
                  "  --schema FILE    a JSON schema file (default: the built-in highway schema)\n"
                  "  --help           show the subcommand's options\n",
                  argc, argv);
}

}  // namespace rbs::cli
