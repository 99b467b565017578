// `rbs incident list|show|replay|render|explain` (rules.md section 6): an incident's trajectory,
// its root cause (stored, or found by the library analyst), a replay that re-simulates it from
// its scenario, seed and actions and confirms the crash, an SVG picture of its last steps, and
// the counterfactual root cause with the rule the synth analyst would propose (issue 16).
#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "cli/args.h"
#include "cli/cmd_rule_common.h"
#include "cli/commands.h"
#include "cli/train_output.h"
#include "loop/incident_leaks.h"
#include "loop/incident_replay.h"
#include "loop/synth_mae.h"
#include "json/json.h"
#include "sim/render.h"
#include "sim/world.h"

namespace rbs::cli {
namespace {

rulebase::IncidentRecord LoadIncident(const Options& opts, const rulebase::Schema& schema) {
  const auto store = OpenStore(opts, schema, /*read_only=*/true, /*must_exist=*/true);
  const std::string text = opts.Positional(0);
  char* end = nullptr;
  errno = 0;
  const long long id = std::strtoll(text.c_str(), &end, 10);
  // ERANGE: strtoll clamps a longer number to INT64_MAX, which would name another id.
  if (text.empty() || *end != '\0' || id < 1 || errno == ERANGE) {
    throw UsageError("incident id N must be a positive integer up to " +
                     std::to_string(INT64_MAX) + ", got \"" + text + "\"");
  }
  std::optional<rulebase::IncidentRecord> incident = store->GetIncident(id);
  if (!incident) {
    throw UsageError("incident " + std::to_string(id) + ": no such incident in " + store->path());
  }
  return *incident;
}

std::string ActionName(const rulebase::Schema& schema, int a) {
  if (a >= 0 && a < schema.action_count()) return schema.actions()[a];
  return std::string("action ").append(std::to_string(a));
}

// --horizon and --budget of the counterfactual search (explain, show, list).
void AddSearchOptions(Options* opts) {
  opts->Flag("horizon", "5", "steps an alternative action must avoid the crash for (H)");
  opts->Flag("budget", "2000", "simulated policy steps for the root-cause search");
}

loop::CounterfactualOptions SearchOptions(const Options& opts) {
  loop::CounterfactualOptions co;
  co.horizon = static_cast<int>(opts.GetInt("horizon", 1, 100));
  co.max_rollout_steps = static_cast<int>(opts.GetInt("budget", 1, 100000000));
  return co;
}

// "rule set 7 (12 rules)" or the reason there is none.
std::string InForceText(const std::optional<loop::IncidentRuleSet>& in_force) {
  if (!in_force) return "not recorded (forbidden actions and classes cannot be judged)";
  return "rule set " + std::to_string(in_force->id) + " (" +
         std::to_string(in_force->shield->rules().size()) + " rules)";
}

int IncidentList(int argc, char** argv) {
  Options opts("rbs incident list", "list the stored incidents");
  AddStoreOptions(&opts);
  opts.Switch("json", "print a JSON array");
  AddSearchOptions(&opts);
  opts.Epilog(
      "Each incident's leak class (why the shield let it crash, judged against the rule set in\n"
      "force at the crash; docs/rl.md) and, per run, the leak table: counts per class for the\n"
      "whole run and its last fifth, per task. An incident stored without a class is\n"
      "classified now (not stored); --horizon and --budget are that search's.");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  const auto store = OpenStore(opts, schema, true, true);
  const auto incidents = store->ListIncidents();
  const loop::StoredLeaks leaks = loop::StoredLeakTables(*store, SearchOptions(opts));
  const auto leak_of = [&leaks](std::int64_t id) {
    auto it = leaks.classes.find(id);
    return it == leaks.classes.end() ? "undecided" : loop::LeakClassName(it->second);
  };
  // The episode's own task (a multi_task run stores it in the note), else the scenario.
  const auto task_of = [](const rulebase::IncidentRecord& i) {
    const std::string task = loop::IncidentTask(i);
    return task.empty() ? i.scenario : task;
  };
  if (opts.Has("json")) {
    json::Json out = json::Json::array();
    for (const auto& i : incidents) {
      out.push_back({{"id", i.id},
                     {"run", i.run_id},
                     {"scenario", i.scenario},
                     {"task", task_of(i)},
                     {"episode", i.episode},
                     {"step", i.step},
                     {"root_cause_step", i.root_cause_step},
                     {"class", i.mistake_class},
                     {"leak", leak_of(i.id)},
                     {"ruleset", i.ruleset_id ? json::Json(*i.ruleset_id) : json::Json()},
                     {"train_step", i.train_step}});
    }
    std::printf("%s\n", json::Dump(out).c_str());
    return kOk;
  }
  // Grouped by run (a run id is long), one aligned line per incident with its task: the
  // episode's own task for a multi_task run.
  std::string run;
  for (const auto& i : incidents) {
    if (i.run_id != run || &i == &incidents.front()) {
      run = i.run_id;
      std::printf("%srun %s (scenario %s):\n", &i == &incidents.front() ? "" : "\n",
                  run.empty() ? "(none)" : run.c_str(), i.scenario.c_str());
      std::printf("  %-6s %-13s %8s %6s %10s  %-20s %s\n", "id", "task", "episode", "step",
                  "root_cause", "leak", "class");
    }
    std::printf("  %-6lld %-13s %8lld %6lld %10s  %-20s %s\n", static_cast<long long>(i.id),
                task_of(i).c_str(), static_cast<long long>(i.episode),
                static_cast<long long>(i.step),
                i.root_cause_step >= 0 ? std::to_string(i.root_cause_step).c_str() : "-",
                leak_of(i.id), i.mistake_class.empty() ? "(unexplained)" : i.mistake_class.c_str());
  }
  std::printf("%zu incidents\n", incidents.size());
  for (const loop::RunLeaks& r : leaks.runs) {
    std::printf("\nrun %s", r.run_id.c_str());
    if (r.classified_now > 0) std::printf(" (%d incidents classified now)", r.classified_now);
    std::printf(": ");
    std::fputs(loop::LeakTableText(r.table).c_str(), stdout);
  }
  return kOk;
}

int IncidentShow(int argc, char** argv) {
  Options opts("rbs incident show", "an incident's trajectory and root cause");
  opts.Positional("N", "incident id");
  AddStoreOptions(&opts);
  opts.Flag("library", "",
            "rule library for the root cause (default examples/rules/highway.rules)");
  AddSearchOptions(&opts);
  opts.Epilog(
      "Every step: the action, the actions the rules in force at the crash forbade there and\n"
      "the rules that forbade each (\"fallback\": every valid action was forbidden), then the\n"
      "incident's leak class (docs/rl.md) and its root cause.");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  const rulebase::IncidentRecord inc = LoadIncident(opts, schema);
  const auto store = OpenStore(opts, schema, /*read_only=*/true, /*must_exist=*/true);
  std::printf("incident %lld: run %s, scenario %s, seed %llu, episode %lld, crash at step %lld\n",
              static_cast<long long>(inc.id), inc.run_id.c_str(), inc.scenario.c_str(),
              static_cast<unsigned long long>(inc.seed), static_cast<long long>(inc.episode),
              static_cast<long long>(inc.step));
  const std::optional<loop::IncidentRuleSet> in_force = loop::IncidentRules(*store, inc);
  std::printf("rules in force at the crash: %s\n", InForceText(in_force).c_str());
  std::optional<loop::LeakJudgement> leak;
  std::vector<loop::StepForbidden> forbidden;
  if (in_force) {
    leak = loop::ClassifyIncident(*store, inc, SearchOptions(opts));
    forbidden = loop::ForbiddenPerStep(in_force->shield, inc.observations);
  }
  const std::string library = FindLibrary(opts.Get("library"));
  const audit::RootCause cause =
      library.empty() ? audit::RootCause{} : loop::ExplainIncident(schema, library, inc);
  for (size_t t = 0; t < inc.actions.size(); ++t) {
    const bool root = cause.explained ? cause.step == static_cast<int>(t)
                                      : inc.root_cause_step == static_cast<std::int64_t>(t);
    std::string rules;
    if (t < forbidden.size()) {
      const loop::StepForbidden& f = forbidden[t];
      const std::vector<std::uint32_t>& valid = leak->cause.valid_actions;
      const std::uint32_t v = t < valid.size() ? valid[t] : f.forbidden;
      const bool all = (v & ~f.forbidden) == 0;
      rules = all ? "  fallback; forbidden: " : "  forbidden: ";
      if (f.refused) rules += "all (observation refused: outside the schema's domain)";
      if (!f.refused && f.forbidden == 0) rules += "-";
      for (int a = 0; a < schema.action_count() && !f.refused; ++a) {
        if (!(f.forbidden >> a & 1u)) continue;
        std::string by;
        for (const std::string& r : f.rules[static_cast<size_t>(a)]) {
          by += (by.empty() ? "" : ", ") + r;
        }
        rules += (rules.back() == ' ' ? "" : "; ") + ActionName(schema, a) + " (" + by + ")";
      }
    }
    std::printf("  step %3zu  %-10s%s%s\n", t, ActionName(schema, inc.actions[t]).c_str(),
                rules.c_str(), root ? "  <- root cause" : "");
  }
  if (leak) std::printf("leak: %s\n", loop::DescribeLeak(*leak).c_str());
  if (cause.explained) {
    std::string rules;
    for (const auto& r : cause.rules) rules += (rules.empty() ? "" : ", ") + r;
    std::printf("root cause: step %d, %s forbidden by %s (class %s)\n", cause.step,
                ActionName(schema, cause.action).c_str(), rules.c_str(),
                cause.mistake_class.c_str());
  } else if (inc.root_cause_step >= 0) {
    std::printf("root cause (stored): step %lld, class %s\n",
                static_cast<long long>(inc.root_cause_step), inc.mistake_class.c_str());
  } else {
    std::printf("root cause: unexplained (no library rule forbids any of its actions)\n");
  }
  return kOk;
}

int IncidentReplay(int argc, char** argv) {
  Options opts("rbs incident replay", "re-simulate an incident and confirm the crash");
  opts.Positional("N", "incident id");
  AddStoreOptions(&opts);
  opts.Epilog("exit status: 0 the crash is reproduced at the recorded step, 1 it is not");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  const rulebase::IncidentRecord inc = LoadIncident(opts, schema);
  const loop::IncidentReplayResult r = loop::ReplayIncident(inc);
  const bool same = r.reproduced;
  std::printf(
      "incident %lld: %s (recorded crash at step %lld, replay %s)\n",
      static_cast<long long>(inc.id), same ? "crash reproduced" : "NOT reproduced",
      static_cast<long long>(inc.step),
      r.crashed ? ("crashed at step " + std::to_string(r.crash_step)).c_str() : "did not crash");
  return same ? kOk : kNo;
}

int IncidentRender(int argc, char** argv) {
  Options opts("rbs incident render", "an SVG strip of an incident's last steps (re-simulated)");
  opts.Positional("N", "incident id");
  AddStoreOptions(&opts);
  opts.Flag("out", "", "output file (default incident-N.svg)");
  opts.Flag("last", "6", "number of states shown, ending with the crash");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  const rulebase::IncidentRecord inc = LoadIncident(opts, schema);
  const int last = static_cast<int>(opts.GetInt("last", 1, 1000));
  const std::vector<sim::World> frames =
      loop::EpisodeFrames(loop::IncidentWorld(inc), inc.seed, inc.actions, last);
  const std::string svg = sim::RenderEpisodeSvg(frames);
  const std::string path =
      opts.Has("out") ? opts.Get("out")
                      : std::string("incident-").append(std::to_string(inc.id)).append(".svg");
  std::ofstream out(path, std::ios::binary);
  out << svg;
  if (!out.good()) throw UsageError("--out " + path + ": cannot write the file");
  std::printf("wrote %s (%zu states)\n", path.c_str(), frames.size());
  return kOk;
}

int IncidentExplain(int argc, char** argv) {
  Options opts("rbs incident explain",
               "the counterfactual root cause of an incident and the rule synthesized for it "
               "(nothing is added)");
  opts.Positional("N", "incident id");
  AddStoreOptions(&opts);
  AddSearchOptions(&opts);
  opts.Epilog(
      "Replays the incident, finds the latest step at which another valid action avoids the\n"
      "crash for H steps (the mistake), and synthesizes a rule against the database's logged\n"
      "safe transitions, as `rbs train --mae synth` does. Submit it with `rbs rule add`.\n"
      "exit status: 0 a rule was synthesized, 1 the incident is unavoidable or has no rule");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  const loop::CounterfactualOptions co = SearchOptions(opts);
  const rulebase::IncidentRecord inc = LoadIncident(opts, schema);
  const auto store = OpenStore(opts, schema, /*read_only=*/true, /*must_exist=*/true);
  const loop::SynthExplanation e = loop::ExplainBySynthesis(schema, *store, inc, co);
  std::printf("incident %lld: scenario %s, seed %llu, %zu steps\n",
              static_cast<long long>(inc.id), inc.scenario.c_str(),
              static_cast<unsigned long long>(inc.seed), inc.actions.size());
  const std::optional<loop::IncidentRuleSet> in_force = loop::IncidentRules(*store, inc);
  std::printf("rules in force at the crash: %s\n", InForceText(in_force).c_str());
  if (in_force) {
    std::printf("leak: %s\n", loop::DescribeLeak(loop::ClassifyIncident(*store, inc, co)).c_str());
  }
  std::printf("root cause: %s\n", loop::DescribeCause(e.cause, co.horizon).c_str());
  if (!e.rule) return kNo;
  if (e.already_forbidden) {
    std::printf("note: the rules in force at the crash (rule set %lld) already forbid %s there "
                "(the shield fell back to it)\n",
                static_cast<long long>(e.ruleset_id.value_or(0)),
                ActionName(schema, e.cause.action).c_str());
  }
  if (!e.rule->found) {
    std::printf("no rule: %s\n", e.rule->why_not.c_str());
    return kNo;
  }
  std::printf("culprit: %s; %s %s %g (%g at the mistake); %lld logged safe %s steps, %d of %d "
              "candidates feasible\n\n",
              e.rule->culprit.c_str(), e.rule->term.c_str(), e.rule->op.c_str(),
              e.rule->threshold, e.rule->value, static_cast<long long>(e.rule->safe_checked),
              e.rule->action.c_str(), e.rule->feasible, e.rule->candidates);
  std::fputs(e.rule->rule.canonical.c_str(), stdout);
  return kOk;
}

}  // namespace

int RunIncident(int argc, char** argv) {
  static const std::vector<Subcommand> kSubcommands = {
      {"list", "", "the stored incidents, a line each", IncidentList},
      {"show", "N", "an incident's trajectory, root cause and mistake class", IncidentShow},
      {"replay", "N", "re-simulate incident N from its task, seed and actions; confirm the crash",
       IncidentReplay},
      {"render", "N", "write an SVG picture of incident N's episode", IncidentRender},
      {"explain", "N", "the counterfactual root cause and the synthesized rule (not added)",
       IncidentExplain},
  };
  return RunGroup("rbs incident", kSubcommands,
                  "options: (of every subcommand)\n"
                  "  --db PATH       the rule database (default ./rbs.db)\n"
                  "  --help          show the subcommand's options\n",
                  argc, argv);
}

}  // namespace rbs::cli
