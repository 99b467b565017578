#pragma once
// One training run of the paper's loop (section 5, figure 1): environments, the policy, the
// rule shield over a rule base, a mistake analyst that turns crashes into verified rules,
// PPO or PPO-RS, per-episode logs, run metadata and the final policy. `rbs train` and
// `rbs demo` are thin front ends over this header.
//
// PPO-RS on multi_task with the expert library as the analyst, from C++ (the whole program is
// examples/embed/train_ppo_rs.cc):
//
//   #include "loop/data.h"
//   #include "loop/training_session.h"
//
//   rbs::loop::TrainOptions o;
//   o.algo = "ppo-rs";                          // PPO with the rule shield
//   o.env = "multi_task";                       // the paper's six-task mix
//   o.steps = 100000;
//   o.seed = 1;
//   o.mae = "library";                          // crashes -> library rules -> Z3 -> the shield
//   o.library_file = rbs::loop::FindDataFile("rules/highway.rules");
//   o.out = "runs/embedded";                    // CSVs, run.txt, policy.bin, rbs.db, mae.log
//   o.on_progress = [](const rbs::loop::TrainProgress& p) {
//     if (p.last) std::printf("%lld steps\n", (long long)p.steps);
//   };
//   const rbs::loop::TrainSummary s = rbs::loop::RunTraining(o);  // throws InputError
//   std::printf("crash rate %.3f -> %.3f, %d rules\n", s.first_fifth_crash_rate,
//               s.last_fifth_crash_rate, s.rules_accepted);
//
// Link `rbs::loop` (CMake: find_package(rbs CONFIG REQUIRED)). Runs are reproducible: the same
// options and seed give the same episodes.csv, progress.csv (but its steps/s column) and
// policy.bin, provided no verifier call runs into `verify_timeout_ms` (its answer would then be
// "unknown", the rule would go to review, and the run could differ on a slower machine).
//
// Files written into `out` (created if missing):
//   episodes.csv  one row per episode (rl/episode_log.h's columns)
//   progress.csv  one row per PPO iteration: step, episodes, crash rate and mean return over
//                 the last 50 episodes, active rules, steps/s, refused steps (ppo-rs)
//   config.txt    the effective PPO config (loadable with `config_file`)
//   run.txt       command, versions, algorithm, environment, seed, timings and the summary
//   policy.bin    the final policy (rl::LoadPolicy, `rbs eval --policy`)
//   rbs.db        ppo-rs: the rule base (unless `db`), with incidents, rules and checks
//   mae.log       ppo-rs with the library or synth analyst: one line per incident and every
//                 report
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "loop/leak_accounting.h"
#include "loop/rule_shield.h"
#include "loop/training_store.h"
#include "rl/ppo_config.h"
#include "rulebase/schema.h"

namespace rbs::loop {

// What the live progress line shows; TrainOptions::on_progress receives it.
struct TrainProgress {
  int agents = 1;                  // RunMultiAgentTraining: the number of agents
  std::string shield_mode;         // RunMultiAgentTraining: none | shared | individual
  std::int64_t steps = 0;          // environment steps so far (over all agents)
  std::int64_t total_steps = 0;    // steps the run will take
  std::int64_t episodes = 0;       // finished episodes so far
  std::int64_t catastrophes = 0;   // episodes that ended in a crash
  double crash_rate = 0;           // RunTraining: over the last `window` episodes
  int window = 0;                  // RunTraining: min(50, episodes)
  int rules = 0;                   // active rules
  std::int64_t refused = 0;        // ppo-rs: steps the shield refused (bad observation)
  double steps_per_second = 0;     // since the start
  bool last = false;               // the final call of the run
};

// What a custom analyst is built with (TrainOptions::make_analyst).
struct AnalystSetup {
  const rulebase::Schema& schema;  // the highway schema
  std::string env;                 // the environment name (replays incidents)
  std::string out;                 // the output directory
  TrainingStore* store;            // the run's rule base (records incidents and rules)
};

// The seven algorithms of the paper's section 7 (rl.md), as `algo` spells them:
//   ppo                 the PPO core (rl/ppo.h), task-valid masks only
//   ppo-rs              PPO + the rule shield over the rule base, rules from the analyst
//   ppo-car             PPOCaR: a catastrophe's reward replaced by catastrophe_reward (-100)
//   ppo-lag             PPO-Lagrangian (rl/lagrange.h): cost critic, softplus penalty with
//                       Adam on the mean episodic cost against cost_limit C = 0.01
//   cpo                 CPO (rl/cpo_math.h): trust region 0.01, CG 10, batch 4 x 512 steps
//   shield-ppo-tabular  ShieldPPO with the exact (observation, action) table (rl/tabular_shield.h)
//   shield-ppo          parametric ShieldPPO, the learned shield S(o, a) (rl/learned_shield.h)
// The PPO settings of each are the config file's keys (<out>/config.txt lists them all).
// `preset` "authors" applies the authors' code settings where they differ (safe-rl.md 1.3,
// 1.6, 1.7, 1.10; AuthorsPresetText() lists them per algorithm); what their code does that our
// core cannot (the double softmax, standardized Monte-Carlo returns, two learning rates,
// ReLU policies for ppo-lag and cpo) is not reproduced.
const std::vector<std::string>& Algorithms();

// The algorithms as a type, in the order of Algorithms(); ParseAlgorithm gives nullopt for a
// name that is not one of them.
enum class Algorithm { kPpo, kPpoRs, kPpoCar, kPpoLag, kCpo, kShieldPpoTabular, kShieldPpo };
std::optional<Algorithm> ParseAlgorithm(const std::string& name);

// The mistake analyst of a ppo-rs run (TrainOptions::mae), parsed once from its name:
// AnalystNames() is the one list, "library", "synth", "library+synth", "human", "none", in the
// order of the enum; ParseAnalyst gives nullopt for any other text.
enum class Analyst { kLibrary, kSynth, kLibrarySynth, kHuman, kNone };
const std::vector<std::string>& AnalystNames();
std::optional<Analyst> ParseAnalyst(const std::string& name);
// library and library+synth read the expert library; library, synth and library+synth write
// mae.log.
bool ReadsLibrary(Analyst analyst);
bool WritesMaeLog(Analyst analyst);

// The "key = value" lines `preset = authors` applies for `algo` (empty for ppo and ppo-rs).
std::string AuthorsPresetText(const std::string& algo);

struct TrainOptions {
  std::string algo = "ppo";        // one of Algorithms()
  std::string preset;              // "" (the defaults) | "authors"
  std::string env = "multi_task";  // multi_task | <task> | cartpole
  std::int64_t steps = 100000;     // >= one batch
  std::uint64_t seed = 1;
  int envs = 4;                    // vectorized environments
  std::string db;                  // rule database (ppo-rs); "" = <out>/rbs.db
  // library | synth | library+synth (the default: the library first, synthesis for the rest;
  // docs/rl.md measured the three) | human | none (ppo-rs)
  std::string mae = "library+synth";
  std::string out = "runs/latest";
  std::string config_file;         // "key = value" PPO settings on top of the defaults
  // The same settings as text instead of a file (the Python rbs.train(config={...})); at most
  // one of config_file and config_text may be given.
  std::string config_text;
  // When every valid action is forbidden (rl/fallback.h); nullopt: the default, `declared`
  // (the rule base's deadlock semantics, then brake) on the highway tasks. When set it is
  // applied after --config, and a config file that sets `fallback` otherwise is an error.
  std::optional<rl::ShieldFallback> fallback;
  // Whether the caller chose `steps`, `seed` and `envs` (rbs train: the flag was given). The
  // config file may set them too (total_steps, seed, num_envs, as config.txt writes them): a
  // value the caller did not choose is taken from the file, one it chose differently is an
  // error. Nothing is silently replaced.
  bool steps_chosen = true, seed_chosen = true, envs_chosen = true;
  // ppo-rs: a .rules file submitted to the base before training, as `rbs rule add` does it
  // (loop/rule_verification.h): its rules that the base holds already (same name and
  // condition) are skipped, one whose name is active with another condition is an error, and
  // the run is refused (nothing written) unless every other rule is accepted or `force_rules`.
  std::string rules_file;
  bool force_rules = false;        // commit rules_file's review/reject verdicts, recorded forced
  std::string library_file;        // ppo-rs --mae library, library+synth: the library (.rules)
  // --mae synth, library+synth (loop/synth_mae.h): the counterfactual horizon H (policy steps
  // an alternative action must stay safe) and the search budget (simulated policy steps per
  // incident).
  int synth_horizon = 5;
  int synth_budget = 2000;
  int synth_max_rules = 60;        // no rule synthesized once the base holds this many (0: none)
  // --mae library, synth, library+synth: on a fallback crash, submit the rule for the step that
  // entered the all-forbidden state (loop/deadlock_entry.h; H and the budget are synth_horizon
  // and synth_budget, the lookback H).
  bool deadlock_entry = true;
  std::string review = "force";    // --mae library, verdict review: force | skip (library_mae.h)
  unsigned verify_timeout_ms = 10000;  // Z3's soft timeout per solver call (unknown -> review)
  std::string command_line;        // for run.txt
  // Called after every PPO iteration (RunTraining) or every 250 ms (RunMultiAgentTraining, from
  // a monitor thread), and once more with `last` set. May be empty.
  std::function<void(const TrainProgress&)> on_progress;
  // Polled after every PPO iteration by every agent (from its own thread; must be thread-safe);
  // true stops the run there: the files are written as for a finished run, run.txt records
  // `stopped = true` and the summary's `stopped` is set (the Python rbs.train on Ctrl-C). May
  // be empty.
  std::function<bool()> stop_requested;
  // ppo-rs: builds the analyst instead of `mae` when set (`rbs train --mae human` passes the
  // terminal dialogue here). Called once, after the rule base is open.
  std::function<std::unique_ptr<MistakeAnalyst>(const AnalystSetup&)> make_analyst;
  // Several agents, each in its own thread with its own networks and environments; agent k
  // trains with seed `seed + k` into <out>/agent-<k>/. ppo-rs: `shield_mode` "shared" (one rule
  // base for all: <out>/rbs.db or --db, one in-memory rule set swapped atomically) or
  // "individual" (agent k's own <out>/agent-<k>/rbs.db).
  int agents = 1;
  std::string shield_mode = "shared";
};

struct TrainSummary {
  std::string algo, env;
  Algorithm algorithm = Algorithm::kPpo;  // `algo`, parsed
  std::uint64_t seed = 0;
  std::int64_t steps = 0, episodes = 0, catastrophes = 0;
  double seconds = 0, steps_per_second = 0;
  // Shares of wall time (0..1).
  double env_share = 0, policy_share = 0, shield_share = 0, mae_share = 0, update_share = 0;
  int first_fifth_episodes = 0, last_fifth_episodes = 0;
  double first_fifth_crash_rate = 0, last_fifth_crash_rate = 0;
  double first_fifth_return = 0, last_fifth_return = 0, mean_return = 0;
  double last100_return = 0;  // mean return of the last 100 episodes (CleanRL's figure)
  int active_rules = 0, rules_accepted = 0, rules_forced = 0, rules_rejected = 0;
  int incidents = 0, incidents_unexplained = 0;
  std::map<std::string, int> accepted_by_class, rejected_by_class;
  std::int64_t shield_interventions = 0, shield_fallbacks = 0;
  // ppo-rs: steps whose observation the shield could not judge (not finite or out of range);
  // answered with every action forbidden, so they are among the fallbacks too.
  std::int64_t shield_refused = 0;
  std::string first_refusal;  // which feature and value, "" when none
  std::vector<std::pair<std::string, std::int64_t>> block_counts;  // rule -> times it fired
  // ppo-rs: every crash classified by cause (loop/leak_accounting.h), with the time it took.
  std::optional<LeakTable> leak;
  // ppo-rs with an analyst that searches deadlock entries: its searches and their cost.
  std::optional<DeadlockEntryStats> deadlock_entry;
  std::string out_dir, db_path, audit_path;
  bool mae_log = false;  // <out>/mae.log was written (library analyst); audit_path "" when no
                         // audit was written
  std::vector<std::string> notes;   // plain statements about what was (not) done
  bool stopped = false;  // TrainOptions::stop_requested ended the run before `steps`
  // The baselines: ppo-lag's final penalty; cpo's rejected steps; the tabular shield's
  // lookups and matches; the learned shield's updates and unsafe pairs.
  double lagrange_multiplier = 0;
  std::int64_t cpo_rejected = 0, tabular_lookups = 0, tabular_hits = 0;
  int learned_updates = 0;
};

// Runs the training. Bad options throw InputError (nothing written); I/O failures throw
// std::runtime_error.
TrainSummary RunTraining(const TrainOptions& options);

// The PPO-RS parts of a run without the trainer, for a front end that steps its own
// environment (the Python rbs.Env with a live rule base): the rule base (`db`, or <out>/rbs.db),
// the mistake analyst (`mae`, `library_file`, `synth_*`, `review`, `verify_timeout_ms`,
// `deadlock_entry`, or `make_analyst`; mae.log in `out`), the safe-transition log, the leak
// accounting and the rule shield over them, built as RunTraining builds them. Incidents are
// stored under a run id made of `algo`, `env`, `seed`, the time and the process id; `env` is
// the scenario they are replayed with. The caller drives shield(): Forbidden before a step,
// OnIncident on a crash, OnEpisodeEnd at an episode's end, Refresh(true) to adopt the rules
// other processes committed. Throws InputError for bad options or a database the store refuses.
class LiveRuleShield {
 public:
  ~LiveRuleShield();
  RuleShield& shield();
  TrainingStore& store();
  const std::shared_ptr<rulebase::ShieldHolder>& holder() const;

  struct Parts;  // defined in training_session.cc
  explicit LiveRuleShield(std::unique_ptr<Parts> parts);

 private:
  std::unique_ptr<Parts> parts_;
};
std::unique_ptr<LiveRuleShield> OpenLiveRuleShield(const TrainOptions& options);

// Several agents (options.agents > 1): one summary per agent, in agent order.
struct MultiSummary {
  std::string mode;               // none (ppo) | shared | individual
  double seconds = 0;
  std::vector<TrainSummary> agents;
  int rules_in_shared_base = 0;   // shared mode: rules active at the end
};

// Trains options.agents agents (>= 2) in threads: agent k with seed `seed + k` into
// <out>/agent-<k>/, and writes <out>/agents.csv (one row per agent). Errors as RunTraining.
MultiSummary RunMultiAgentTraining(const TrainOptions& options);

}  // namespace rbs::loop
