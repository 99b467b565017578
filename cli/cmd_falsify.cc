// `rbs falsify`: search the scenario space for the crashes a trained, shielded policy still
// makes (issue 26; loop/falsify.h does the work).
#include <cstdio>
#include <fstream>
#include <map>

#include "cli/args.h"
#include "cli/commands.h"
#include "loop/data.h"
#include "loop/falsify.h"
#include "loop/falsify_loop.h"
#include "rl/ppo_config.h"

namespace rbs::cli {

namespace {

int AvoidableCount(const loop::FalsifyResult& r) {
  int n = 0;
  for (const loop::FoundCrash& c : r.crashes) {
    n += c.leak.leak_class == loop::LeakClass::kGap ||
         c.leak.leak_class == loop::LeakClass::kFallbackResolvable;
  }
  return n;
}

// --analyst: the rounds of loop/falsify_loop.h; DIR/round-N/ per round, DIR/rounds.md.
int RunLoop(const Options& opts, const loop::FalsifyConfig& search, loop::FalsifyAnalyst analyst,
            const std::string& out, bool quiet) {
  loop::FalsifyLoopConfig lc;
  lc.search = search;
  lc.analyst = analyst;
  lc.rounds = static_cast<int>(opts.GetInt("rounds", 1, 1000));
  lc.incidents_per_round = static_cast<int>(opts.GetInt("incidents", 1, 100000));
  lc.verify_timeout_ms = static_cast<int>(opts.GetInt("verify-timeout", 1, 100000000));
  if (analyst == loop::FalsifyAnalyst::kLibrarySynth) {
    lc.library_path = opts.Has("library") ? opts.Get("library")
                                          : loop::FindDataFile("rules/highway.rules");
  }
  std::vector<loop::FalsifyRound> rounds =
      loop::RunFalsifyLoop(lc, [&](int round, const loop::FalsifyProgress& p) {
        if (quiet) return;
        std::fprintf(stderr, "round %d %-12s %6d/%d episodes  %5d crashes\n", round,
                     p.task.c_str(), p.episodes, p.budget, p.crashes);
      });
  std::string md = "# rbs falsify rounds\n\n| round | episodes | crashes | avoidable | groups | "
                   "incidents analysed | rules added |\n|---|---|---|---|---|---|---|\n";
  std::printf("%-6s %9s %8s %10s %7s %10s  %s\n", "round", "episodes", "crashes", "avoidable",
              "groups", "incidents", "rules added");
  for (loop::FalsifyRound& r : rounds) {
    loop::WriteFalsifyReport(search, &r.result, out + "/round-" + std::to_string(r.round));
    std::string added;
    for (const std::string& name : r.rules_added) added += (added.empty() ? "" : " ") + name;
    const std::size_t groups = loop::GroupCrashes(r.result).size();
    std::printf("%-6d %9d %8zu %10d %7zu %10d  %s\n", r.round, r.result.episodes,
                r.result.crashes.size(), AvoidableCount(r.result), groups, r.incidents,
                added.empty() ? "-" : added.c_str());
    md += "| " + std::to_string(r.round) + " | " + std::to_string(r.result.episodes) + " | " +
          std::to_string(r.result.crashes.size()) + " | " +
          std::to_string(AvoidableCount(r.result)) + " | " + std::to_string(groups) + " | " +
          std::to_string(r.incidents) + " | " + (added.empty() ? "-" : added) + " |\n";
  }
  std::ofstream(out + "/rounds.md", std::ios::binary) << md;
  std::printf("wrote %s/rounds.md and %s/round-1..%zu\n", out.c_str(), out.c_str(),
              rounds.size());
  return rounds.back().result.crashes.empty() ? kOk : kNo;
}

// The table of a search: per task, then the crashes by leak class.
void PrintSummary(const loop::FalsifyConfig& c, const loop::FalsifyResult& result,
                  const std::string& out, const char* unit) {
  const std::vector<loop::CrashGroup> groups = loop::GroupCrashes(result);
  std::printf("falsify %s: %d episodes in %.1f s, %d rules, method %s, objective %s, seed %llu\n",
              c.task.c_str(), result.episodes, result.seconds, result.rules,
              loop::FalsifyMethodName(c.method), loop::FalsifyObjectiveName(c.objective),
              static_cast<unsigned long long>(c.seed));
  std::printf("\n%-14s %5s %9s %8s %7s %16s\n", "task", "dims", "episodes", "crashes", "groups",
              "best robustness");
  for (const loop::TaskSearch& t : result.tasks) {
    int g = 0;
    for (const loop::CrashGroup& cg : groups) g += cg.task == t.task ? 1 : 0;
    std::printf("%-14s %5d %9d %8d %7d %14.3f %s\n", t.task.c_str(), t.dims, t.episodes,
                t.crashes, g, t.best_robustness, unit);
  }
  std::map<std::string, int> classes;
  int replayed = 0;
  for (const loop::FoundCrash& f : result.crashes) {
    ++classes[loop::LeakClassName(f.leak.leak_class)];
    replayed += f.replayed ? 1 : 0;
  }
  std::printf("\n%zu crashes (%.1f per 1000 episodes), %zu groups, %d replayed exactly\n",
              result.crashes.size(),
              1000.0 * static_cast<double>(result.crashes.size()) / result.episodes,
              groups.size(), replayed);
  for (const auto& [name, n] : classes) std::printf("  %-20s %d\n", name.c_str(), n);
  std::printf("wrote %s/report.md, %s/report.json and %zu scenes in %s/crashes\n", out.c_str(),
              out.c_str(), result.crashes.size(), out.c_str());
}

// --replay DIR: which saved crashes the current base and policy still make.
int ReplaySuite(const Options& opts, const loop::FalsifyConfig& c) {
  const loop::ShieldedPolicy policy(c.policy, c.db);
  const std::vector<loop::SavedCrashReplay> replays =
      loop::ReplaySavedCrashes(opts.Get("replay"), policy, c.fallback, c.fallback_action);
  int still = 0;
  for (const loop::SavedCrashReplay& r : replays) {
    still += r.crashed ? 1 : 0;
    std::printf("%-48s %s%s\n", r.file.c_str(), r.crashed ? "still crashes" : "no crash",
                r.same_actions ? "" : " (other actions)");
  }
  std::printf("%d of %zu saved crashes still crash with %d rules\n", still, replays.size(),
              policy.rule_count());
  return still > 0 ? kNo : kOk;
}

}  // namespace

int RunFalsify(int argc, char** argv) {
  Options opts("rbs falsify",
               "search the simulator for starts from which a shielded policy still crashes");
  opts.Flag("policy", "", "required: policy file written by rbs train (a highway policy)");
  opts.Flag("db", "", "required: rule base whose active rules shield the policy");
  opts.Flag("task", "multi_task",
            "highway | merge | ego_merge | intersection | two_way | u_turn | multi_task (the "
            "budget split evenly over the six)");
  opts.Flag("budget", "1000", "simulated episodes, all tasks together");
  opts.Flag("method", "cem",
            "random (uniform points of the space) | cem (cross-entropy) | seeds (the task's own "
            "random episodes, as training meets them)");
  opts.Flag("objective", "ttc",
            "robustness: ttc (time to collision, s) | separation (distance, m); -1 on a crash");
  opts.Flag("seed", "1", "search seed");
  opts.Flag("out", "falsify", "output directory: crashes/*.json, report.json, report.md");
  opts.Flag("jobs", "2", "threads (the result does not depend on it)");
  opts.Flag("population", "50", "points per generation (random: per batch)");
  opts.Flag("elite", "0.2", "cem: elite share of a generation, (0, 1]");
  opts.Flag("smoothing", "0.7", "cem: weight of the elite's mean and deviation, (0, 1]");
  opts.Flag("fallback", "declared",
            "every valid action forbidden: declared | least_violated | fixed_action | "
            "uniform_valid | policy_valid (as rbs eval)");
  opts.Flag("fallback-action", "4", "--fallback fixed_action or declared: the action");
  opts.Flag("horizon", "5", "the root-cause search: steps an alternative must stay safe (H)");
  opts.Flag("explain-budget", "2000", "the root-cause search: simulated steps per crash");
  opts.Flag("analyst", "none",
            "none | synth | library+synth: close the loop, each round's avoidable crashes to "
            "this analyst, its verified rules committed to --db, then search again");
  opts.Flag("rounds", "3", "--analyst: search rounds (the last one only measures)");
  opts.Flag("incidents", "20", "--analyst: crashes analysed per round (one per group)");
  opts.Flag("library", "", "--analyst library+synth: the rule library (default: the installed "
                           "rules/highway.rules)");
  opts.Flag("verify-timeout", "10000", "--analyst: Z3 time bound per check, ms");
  opts.Flag("replay", "", "the regression suite: run every saved crash under this directory "
                         "again with --policy and --db; exit 1 when one still crashes");
  opts.Switch("quiet", "no progress lines");
  opts.Switch("json", "print report.json's summary to stdout instead of the table");
  opts.Switch("space", "print the scenario space of --task (every dimension and its range) "
                       "and exit");
  opts.Epilog(
      "The objective is the robustness of \"no collision\": the smallest time to collision (s)\n"
      "or distance (m) between the ego and any other vehicle or obstacle over the episode, -1 on\n"
      "a crash. Each crash is\n"
      "written as a scene that `rbs sim replay` reproduces (the policy's actions are in it),\n"
      "classified (gap, fallback-resolvable, fallback-inevitable, unavoidable, undecided: the\n"
      "counterfactual search of rbs incident explain) and grouped by root cause and rules.\n"
      "Example:\n"
      "  rbs falsify --policy runs/p/policy.bin --db runs/p/rbs.db --budget 600 --method cem\n"
      "exit status: 0 no crash found, 1 crashes found, 2 bad input");
  if (!opts.Parse(argc, argv, 1)) return kOk;
  loop::FalsifyConfig c;
  c.task = opts.GetChoice("task", {"highway", "merge", "ego_merge", "intersection", "two_way",
                                   "u_turn", "multi_task"});
  if (opts.Has("space")) {
    const std::vector<sim::TaskId> tasks =
        c.task == "multi_task"
            ? std::vector<sim::TaskId>{sim::TaskId::kHighway, sim::TaskId::kMerge,
                                       sim::TaskId::kEgoMerge, sim::TaskId::kIntersection,
                                       sim::TaskId::kTwoWay, sim::TaskId::kUTurn}
            : std::vector<sim::TaskId>{*sim::ParseTask(c.task)};
    for (sim::TaskId t : tasks) {
      const loop::ScenarioSpace space(t);
      std::printf("%s: %d dimensions\n%s", std::string(sim::TaskName(t)).c_str(), space.size(),
                  space.Describe().c_str());
    }
    return kOk;
  }
  for (const char* flag : {"policy", "db"}) {
    if (opts.Get(flag).empty()) throw UsageError(std::string("--") + flag + " is required");
  }
  c.policy = opts.Get("policy");
  c.db = opts.Get("db");
  c.budget = static_cast<int>(opts.GetInt("budget", 1, 100000000));
  c.method = *loop::ParseFalsifyMethod(opts.GetChoice("method", loop::FalsifyMethodNames()));
  c.objective =
      *loop::ParseFalsifyObjective(opts.GetChoice("objective", loop::FalsifyObjectiveNames()));
  c.seed = opts.GetSeed("seed");
  c.jobs = static_cast<int>(opts.GetInt("jobs", 1, 256));
  c.population = static_cast<int>(opts.GetInt("population", 2, 100000));
  c.elite_fraction = opts.GetDouble("elite", 1e-9, 1.0);
  c.smoothing = opts.GetDouble("smoothing", 1e-9, 1.0);
  c.fallback = *rl::ParseFallback(opts.GetChoice(
      "fallback", {"declared", "least_violated", "uniform_valid", "policy_valid", "fixed_action"}));
  c.fallback_action = static_cast<int>(opts.GetInt("fallback-action", 0, 4));
  c.explain.horizon = static_cast<int>(opts.GetInt("horizon", 1, 100));
  c.explain.max_rollout_steps = static_cast<int>(opts.GetInt("explain-budget", 1, 100000000));
  if (opts.Has("replay")) return ReplaySuite(opts, c);
  const std::string out = opts.Get("out");
  if (out.empty()) throw UsageError("--out must name a directory, got \"\"");
  const bool quiet = opts.Has("quiet") || opts.Has("json");
  const char* unit = c.objective == loop::FalsifyObjective::kSeparation ? "m" : "s";
  const std::string analyst = opts.GetChoice("analyst", {"none", "synth", "library+synth"});
  if (analyst != "none") return RunLoop(opts, c, *loop::ParseFalsifyAnalyst(analyst), out, quiet);
  loop::Falsifier falsifier(c);
  loop::FalsifyResult result = falsifier.Run([&](const loop::FalsifyProgress& p) {
    if (quiet) return;
    std::fprintf(stderr, "%-12s %6d/%d episodes  %5d crashes  best robustness %.3f %s\n",
                 p.task.c_str(), p.episodes, p.budget, p.crashes, p.best_robustness, unit);
  });
  loop::WriteFalsifyReport(c, &result, out);
  if (opts.Has("json")) {
    std::fputs(loop::FalsifyReportJson(c, result).c_str(), stdout);
    return result.crashes.empty() ? kOk : kNo;
  }
  PrintSummary(c, result, out, unit);
  return result.crashes.empty() ? kOk : kNo;
}

}  // namespace rbs::cli
