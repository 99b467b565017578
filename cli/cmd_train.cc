// `rbs train`: one PPO or PPO-RS training run (cli/training_session.h).
#include <cstdio>

#include "cli/args.h"
#include "cli/commands.h"
#include "cli/human_mae.h"
#include "cli/train_output.h"
#include "loop/training_session.h"

namespace rbs::cli {

int RunTrain(int argc, char** argv) {
  Options opts("rbs train", "train an agent (PPO, PPO-RS or a baseline) and log every episode");
  opts.Flag("algo", "ppo",
            "ppo | ppo-rs (rule shield) | ppo-car | ppo-lag | cpo | shield-ppo-tabular | "
            "shield-ppo");
  opts.Flag("preset", "none", "none | authors (the authors' code settings where they differ)");
  opts.Flag("env", "multi_task", "multi_task | <task> | cartpole");
  opts.Flag("steps", "300000", "environment steps over all envs");
  opts.Flag("seed", "1", "run seed (networks, sampling, episode seeds)");
  opts.Flag("envs", "4", "vectorized environments");
  opts.Flag("db", "", "rule database for ppo-rs (default: <out>/rbs.db)");
  opts.Flag("mae", "library+synth",
            "mistake analyst for ppo-rs: library | synth | library+synth (the library first, "
            "synthesis for what it does not explain) | human | none");
  opts.Flag("library", "",
            "--mae library, library+synth: the rule library (examples/rules/highway.rules)");
  opts.Flag("synth-horizon", "5",
            "--mae synth: steps an alternative action must avoid the crash for (H)");
  opts.Flag("synth-budget", "2000",
            "--mae synth: simulated policy steps per incident for the root-cause search");
  opts.Flag("synth-max-rules", "60",
            "--mae synth: synthesize no rule once the base holds this many (0: no limit)");
  opts.Flag("deadlock-entry", "on",
            "--mae library/synth: on a fallback crash, the rule is for the step that entered "
            "the all-forbidden state (on | off)");
  opts.Flag("review", "force",
            "--mae library/synth, verdict review: force (expert) | skip; synth never forces "
            "false positives");
  opts.Flag("verify-timeout", "10000", "--mae library/synth: Z3 timeout per check, ms");
  opts.Flag("rules", "",
            "ppo-rs: a .rules file submitted to the base before training, checked as by rbs "
            "rule add (a rule not accepted refuses the run)");
  opts.Switch("force", "--rules: also commit rules that need review or were rejected "
                       "(recorded as forced)");
  opts.Flag("out", "runs/latest", "output directory");
  opts.Flag("config", "", "file of \"key = value\" PPO settings (see <out>/config.txt)");
  opts.Flag("fallback", "",
            "when every valid action is forbidden: declared (default: the least severe "
            "actions the rule base declares, brake among them) | least_violated (of those, the "
            "one nearest to allowed) | fixed_action | uniform_valid | policy_valid");
  opts.Flag("agents", "1", "agents trained in parallel threads; agent k uses seed + k");
  opts.Flag("shield", "shared", "--agents > 1 with ppo-rs: shared (one rule base) | individual");
  opts.Switch("quiet", "no progress line and no summary (log files only)");
  opts.Epilog(
      "Writes <out>/episodes.csv, progress.csv, config.txt, run.txt and policy.bin; ppo-rs also\n"
      "the rule database (<out>/rbs.db unless --db) and, with --mae library, synth or\n"
      "library+synth, mae.log (loop/synth_mae.h and docs/rl.md describe the synth analyst).\n"
      "When the shield forbids every valid action, --fallback (or the config key `fallback`)\n"
      "decides: declared (default on the highway tasks: the valid actions whose most severe\n"
      "forbidding rule is least severe, braking when that is among them, else the policy over\n"
      "them; docs/rl.md), least_violated (of the least severe, the action whose worst rule\n"
      "fires least deep: rulebase/deadlock.h), fixed_action (fallback_action = 4: brake),\n"
      "uniform_valid (the paper:\n"
      "random among valid actions) or policy_valid (the authors' code: the unmasked policy).\n"
      "PPO defaults are CleanRL's (lr 2.5e-4 annealed, 128 steps x envs, 4 epochs, 4 minibatches,\n"
      "gamma 0.99, GAE 0.95, clip 0.2, entropy 0.01). Example:\n"
      "  rbs train --algo ppo --env cartpole --steps 500000 --seed 1 --out runs/cp1\n"
      "The baselines (loop/training_session.h): ppo-car (catastrophe_reward = -100), ppo-lag\n"
      "(cost_limit = 0.01 per episode, penalty_init 1, penalty_lr 0.05; pid_lagrangian = true),\n"
      "cpo (cpo_target_kl 0.01, 4 x 512 steps per update), shield-ppo-tabular (exact match),\n"
      "shield-ppo (learned S(o, a) > 0.5, 64-64 ReLU; --preset authors: 256-256-256).\n"
      "episodes.csv's cost column is 1 when the episode ended in a catastrophe.\n"
      "With --agents K, each agent trains --steps steps into <out>/agent-<k>/; <out>/agents.csv\n"
      "has one row per agent. --shield shared: every agent masks with and adds to one rule base\n"
      "(<out>/rbs.db unless --db); individual: each agent has its own. Agents in separate\n"
      "processes share a base through --db (rules committed by one are picked up by the others).");
  if (!opts.Parse(argc, argv)) return kOk;
  loop::TrainOptions o;
  o.algo = opts.GetChoice("algo", loop::Algorithms());
  o.preset = opts.GetChoice("preset", {"none", "authors"});
  if (o.preset == "none") o.preset.clear();
  o.env = opts.Get("env");
  o.steps = opts.GetInt("steps", 1, INT64_MAX);
  o.seed = opts.GetSeed("seed");
  o.envs = static_cast<int>(opts.GetInt("envs", 1, 4096));
  // A --config file may set these as well; a flag not given leaves them to it.
  o.steps_chosen = opts.Has("steps");
  o.seed_chosen = opts.Has("seed");
  o.envs_chosen = opts.Has("envs");
  o.db = opts.Get("db");
  o.mae = opts.GetChoice("mae", loop::AnalystNames());
  o.synth_horizon = static_cast<int>(opts.GetInt("synth-horizon", 1, 100));
  o.synth_budget = static_cast<int>(opts.GetInt("synth-budget", 1, 100000000));
  o.synth_max_rules = static_cast<int>(opts.GetInt("synth-max-rules", 0, 100000));
  o.deadlock_entry = opts.GetChoice("deadlock-entry", {"on", "off"}) == "on";
  o.out = opts.Get("out");
  o.config_file = opts.Get("config");
  if (const std::string f = opts.Get("fallback"); !f.empty()) {
    o.fallback = rl::ParseFallback(
        opts.GetChoice("fallback", {"declared", "least_violated", "fixed_action", "uniform_valid",
                                       "policy_valid"}));
  }
  o.rules_file = opts.Get("rules");
  o.force_rules = opts.Has("force");
  if (o.force_rules && o.rules_file.empty()) {
    throw UsageError("--force needs --rules FILE (it forces that file's rules)");
  }
  o.review = opts.GetChoice("review", {"force", "skip"});
  o.verify_timeout_ms = static_cast<unsigned>(opts.GetInt("verify-timeout", 100, 600000));
  // Parsed once: GetChoice checked both names against the lists they come from.
  const loop::Algorithm algo = *loop::ParseAlgorithm(o.algo);
  const loop::Analyst analyst = *loop::ParseAnalyst(o.mae);
  if (algo == loop::Algorithm::kPpoRs && loop::ReadsLibrary(analyst)) {
    o.library_file = FindLibrary(opts.Get("library"));
    if (o.library_file.empty()) {
      throw UsageError("--mae " + o.mae +
                       ": examples/rules/highway.rules was not found; pass --library");
    }
  }
  const bool quiet = opts.Has("quiet");
  if (!quiet) o.on_progress = ProgressLine();
  if (algo == loop::Algorithm::kPpoRs && analyst == loop::Analyst::kHuman) {
    o.make_analyst = MakeHumanMae;
  }
  o.agents = static_cast<int>(opts.GetInt("agents", 1, 256));
  o.shield_mode = opts.GetChoice("shield", {"shared", "individual"});
  for (int i = 0; i < argc; ++i) o.command_line += std::string(i ? " " : "rbs ") + argv[i];
  if (o.agents > 1) {
    const loop::MultiSummary m = loop::RunMultiAgentTraining(o);
    if (!quiet) std::fputs(FormatMultiSummary(m).c_str(), stdout);
    return kOk;
  }
  const loop::TrainSummary s = loop::RunTraining(o);
  if (!quiet) std::fputs(FormatSummary(s).c_str(), stdout);
  return kOk;
}

}  // namespace rbs::cli
