// `rbs log import FILE.csv`, `rbs log stats`, `rbs log runs`, `rbs log show RUN EPISODE STEP`
// (rules.md section 5).
#include <algorithm>
#include <cstdio>
#include <map>
#include <span>
#include <stdexcept>

#include "cli/args.h"
#include "cli/cmd_rule_common.h"
#include "cli/commands.h"
#include "cli/ego_frame_table.h"
#include "json/json.h"
#include "loop/store_commands.h"
#include "rulebase/compiled.h"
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

// "EPISODE" or "STEP" as a non-negative integer; UsageError naming it otherwise.
std::int64_t NonNegative(const std::string& text, const char* what) {
  std::int64_t v = 0;
  std::size_t used = 0;
  try {
    v = std::stoll(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || v < 0) {
    throw UsageError(std::string(what) + " must be a non-negative integer, got \"" + text + "\"");
  }
  return v;
}

// The rules of `rules` that fired in `r` and forbid action `a`.
std::vector<std::string> ForbiddenBy(const std::vector<rulebase::Rule>& rules,
                                     const rulebase::ShieldResult& r, int a) {
  std::vector<std::string> by;
  for (int f : r.fired) {
    const rulebase::Rule& rule = rules[static_cast<std::size_t>(f)];
    if (std::find(rule.actions.begin(), rule.actions.end(), a) != rule.actions.end()) {
      by.push_back(rule.name);
    }
  }
  return by;
}

// One matching transition: as text on stdout, or appended to `json_out`.
struct ShownTransition {
  const std::string& run;
  std::int64_t episode, step;
  const std::string& task;
  int action;
  std::span<const double> obs;
};

void ShowTransition(const ShownTransition& t, const rulebase::Schema& schema,
                    const std::vector<rulebase::Rule>& rules, rulebase::ShieldEvaluator& eval,
                    const std::string& db, json::Json* json_out) {
  const rulebase::ShieldResult r = eval.Evaluate(t.obs, true);
  const std::string& action = schema.actions().at(static_cast<std::size_t>(t.action));
  json::Json forbidden = json::Json::object();
  std::string text;  // each forbidden action with the rules that forbid it
  for (int a = 0; a < schema.action_count(); ++a) {
    if (!(r.forbidden >> a & 1u)) continue;
    const std::vector<std::string> by = ForbiddenBy(rules, r, a);
    const std::string& name = schema.actions()[static_cast<std::size_t>(a)];
    forbidden[name] = by;
    text += "  " + name + " <- ";
    for (std::size_t j = 0; j < by.size(); ++j) text += (j ? ", " : "") + by[j];
    text += a == t.action ? "   (the action taken)\n" : "\n";
  }
  const std::string refused = r.bad_input.Describe(schema);
  if (json_out != nullptr) {
    json::Json o = json::Json::object();
    for (int f = 0; f < schema.size(); ++f) {
      o[schema.flat()[static_cast<std::size_t>(f)].name] = t.obs[static_cast<std::size_t>(f)];
    }
    json::Json row = {{"run", t.run},       {"episode", t.episode}, {"step", t.step},
                      {"task", t.task},     {"action", action},     {"observation", o},
                      {"forbidden", forbidden}};
    if (!refused.empty()) row["refused"] = refused;
    json_out->push_back(std::move(row));
    return;
  }
  std::printf("run %s episode %lld step %lld, task %s, action %s (logged as safe)\n",
              t.run.c_str(), static_cast<long long>(t.episode), static_cast<long long>(t.step),
              t.task.c_str(), action.c_str());
  if (HasEgoFrame(schema)) {
    std::fputs(EgoFrameTable(schema, t.obs).c_str(), stdout);
  } else {
    std::printf("%s\n", NonZeroFeatures(schema, t.obs).c_str());
  }
  if (!refused.empty()) std::printf("refused by the shield: %s\n", refused.c_str());
  std::printf("forbidden here by the %zu active rules of %s:%s\n%s", rules.size(), db.c_str(),
              text.empty() ? " nothing" : "", text.c_str());
}

// One logged transition, found by (run, episode, step): what the false-positive examples of a
// rule report name.
int LogShow(int argc, char** argv) {
  Options opts("rbs log show", "print a logged safe transition: the observation in the ego's "
                               "frame and the rules of the base that fire there");
  opts.Positional("RUN", "the run id (rbs log runs; a false-positive example names it)");
  opts.Positional("EPISODE", "the episode number within the run");
  opts.Positional("STEP", "the policy step within the episode");
  AddStoreOptions(&opts);
  opts.Switch("json", "print a JSON array (one object per matching transition)");
  opts.Epilog("The rules are the base's active rules now, not those of the run at the time.\n"
              "The log keeps a bounded sample per task, so a transition may have been\n"
              "replaced; exit status 2 when none matches. A run with several environments\n"
              "(rbs train --envs) numbers each one's episodes from 0, so several transitions\n"
              "may match: each is shown.");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  const std::string run = opts.Positional(0);
  const std::int64_t episode = NonNegative(opts.Positional(1), "EPISODE");
  const std::int64_t step = NonNegative(opts.Positional(2), "STEP");
  auto store = OpenStore(opts, schema, true, true);
  const std::vector<rulebase::Rule> rules = LoadActiveRules(*store);
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(schema, rules));
  const std::size_t dim = static_cast<std::size_t>(schema.size());
  json::Json out = json::Json::array();
  int found = 0;
  store->ForEachTransitionChunk(0, [&](const rulebase::TransitionChunk& c) {
    if (c.run_id != run) return;
    for (std::size_t k = 0; k < static_cast<std::size_t>(c.rows); ++k) {
      if (c.episodes.size() <= k || c.episodes[k] != episode || c.steps[k] != step) continue;
      if (++found > 1 && !opts.Has("json")) std::printf("\n");
      ShowTransition({run, episode, step, c.task, c.actions[k],
                      std::span<const double>(c.observations.data() + k * dim, dim)},
                     schema, rules, eval, store->path(), opts.Has("json") ? &out : nullptr);
    }
  });
  if (found == 0) {
    throw UsageError("no logged transition of run '" + run + "' at episode " +
                     std::to_string(episode) + " step " + std::to_string(step) + " in " +
                     store->path() + " (rbs log runs lists the runs; the log keeps a sample)");
  }
  if (opts.Has("json")) {
    std::printf("%s\n", json::Dump(out).c_str());
  } else if (found > 1) {
    std::printf("%d transitions match: the run's environments (rbs train --envs) number their "
                "episodes apart\n", found);
  }
  return kOk;
}

}  // namespace

int RunLog(int argc, char** argv) {
  static const std::vector<Subcommand> kSubcommands = {
      {"import", "FILE.csv", "add logged safe transitions from a CSV file", LogImport},
      {"stats", "", "counts per task and action (--json)", LogStats},
      {"runs", "", "the training runs and whether each finished (--json)", LogRuns},
      {"show", "RUN EPISODE STEP", "a logged transition in the ego's frame, with the rules "
       "that fire there", LogShow},
  };
  return RunGroup("rbs log", kSubcommands,
                  "options: (of every subcommand)\n"
                  "  --db PATH        the rule database (default ./rbs.db)\n"
                  "  --schema FILE    a JSON schema file (default: the built-in highway schema)\n"
                  "  --help           show the subcommand's options\n",
                  argc, argv);
}

}  // namespace rbs::cli
