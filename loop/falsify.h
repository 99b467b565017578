#pragma once
// Falsification (`rbs falsify`, issue 26): a search of the scenario space (loop/scenario_space.h)
// for the starts from which a trained policy, shielded by a rule base's active rules and its
// fallback exactly as `rbs eval` runs it (rl::Evaluate, greedy), still crashes.
//
//   FalsifyConfig config{.policy = "runs/p/policy.bin", .db = "runs/p/rbs.db", .budget = 600};
//   Falsifier falsifier(config);                 // InputError for a bad policy or base
//   FalsifyResult result = falsifier.Run(nullptr);
//   WriteFalsifyReport(config, &result, "falsify");  // crash scenes, report.json, report.md
//
// The objective is the robustness of "no collision" over the episode, -1 when the ego crashes,
// else (FalsifyObjective) the smallest over every simulation frame of
//   separation  the distance between the ego's rectangle and any other vehicle's or obstacle's
//               (m, at most kFarSeparation);
//   ttc         the time to collision: that distance over the closing speed of the two centres,
//               for every pair that closes in (s, at most kFarTimeToCollision). A vehicle driving
//               alongside in the next lane is 2 m away but never closes in: it counts for
//               separation, not for ttc.
// Deterministic for a scene. The search minimizes it:
//   random  uniform points of the unit cube (the baseline);
//   seeds   the task's own random episodes (sim::World::Reset with episode seeds drawn from the
//           search seed), as training and `rbs eval` meet them: the baseline of training's
//           seeds. Its crashes are (task, seed, actions) records, not scenes (the intersection
//           spawns traffic during an episode, which a scene does not), replayed by
//           sim::ReplayEpisode; they are classified and grouped like the others;
//   cem     the cross-entropy method: the first generation uniform, then points from a
//           per-dimension normal (reflected into [0, 1]) whose mean and deviation move toward
//           the generation's elite (the lowest robustness, ties by index) with a smoothing
//           factor; the deviation never drops below kCemMinSigma. When the elite's mean
//           robustness has not gone down for kCemRestartAfter generations in a row (its points
//           all crash already, or the search is stuck short of a crash), the search restarts
//           from uniform points.
// Episodes run in `jobs` threads; points are drawn in batches of `population` by the one
// seeded generator and the results are read in index order, so the result does not depend on
// the thread count. multi_task splits the budget evenly over the six tasks (the first tasks
// take the remainder) and searches each apart.
//
// Every crash is written as a scene file whose actions are the ones the shielded policy chose:
// `rbs sim replay` reproduces it without the policy (it is replayed here once to confirm the
// final state digest). It is then classified with the leak classes of loop/leak_accounting.h
// (the counterfactual search of `rbs incident explain`) against the rules in force, and grouped
// by task, class, root-cause step (action and surviving alternative) and the rules that forbid
// either there.
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "loop/counterfactual.h"
#include "loop/leak_accounting.h"
#include "loop/scenario_space.h"
#include "rl/ppo_config.h"
#include "rl/shield.h"
#include "sim/world.h"

namespace rbs::loop {

inline constexpr double kFarSeparation = 100.0;      // m: the separation cap
inline constexpr double kFarTimeToCollision = 20.0;  // s: the time-to-collision cap
inline constexpr double kCemMinSigma = 0.02;     // in unit-cube coordinates
inline constexpr int kCemRestartAfter = 3;

enum class FalsifyMethod { kRandom, kCem, kSeeds };
// "random", "cem", "seeds".
const char* FalsifyMethodName(FalsifyMethod method);
std::optional<FalsifyMethod> ParseFalsifyMethod(std::string_view name);
const std::vector<std::string>& FalsifyMethodNames();

enum class FalsifyObjective { kSeparation, kTimeToCollision };
// "separation", "ttc".
const char* FalsifyObjectiveName(FalsifyObjective objective);
std::optional<FalsifyObjective> ParseFalsifyObjective(std::string_view name);
const std::vector<std::string>& FalsifyObjectiveNames();

struct FalsifyConfig {
  std::string policy;              // rbs train's policy.bin (an 88-feature highway policy)
  std::string db;                  // the rule base whose active rules shield it; "" unshielded
  std::string task = "multi_task"; // a task name or multi_task
  int budget = 1000;               // simulated episodes, >= 1 (per run, all tasks together)
  std::uint64_t seed = 1;
  FalsifyMethod method = FalsifyMethod::kCem;
  FalsifyObjective objective = FalsifyObjective::kTimeToCollision;
  int jobs = 2;                    // threads, 1..256
  int population = 50;             // points per generation (random: per batch), 2..100000
  double elite_fraction = 0.2;     // cem: share of a generation that is elite, (0, 1]
  double smoothing = 0.7;          // cem: weight of the elite's statistics, (0, 1]
  rl::ShieldFallback fallback = rl::ShieldFallback::kDeclared;  // as rbs eval's default
  int fallback_action = 4;         // slower
  CounterfactualOptions explain;   // the classification's search (rbs incident explain's)
  // Every problem, one line each, naming the field; empty when valid.
  std::vector<std::string> Validate() const;
};

// One simulated episode of a scene under the shielded policy.
struct ScenarioEpisode {
  double robustness = kFarSeparation;  // of the config's objective (see the header comment)
  double separation = kFarSeparation;  // m, the smallest over the frames (0 after a crash)
  double time_to_collision = kFarTimeToCollision;  // s, the smallest over the frames
  bool crashed = false;
  int length = 0;                      // policy steps
  std::vector<int> actions;            // the ego's actions, in order
  std::vector<std::vector<double>> observations;  // the observation before each action
  std::int64_t fallback_steps = 0;     // steps where the shield forbade every valid action
  bool crashed_on_fallback = false;
  std::uint64_t final_digest = 0;      // sim::World::Digest() after the last step
};

// The smallest distance (m) between the ego's rectangle and any other vehicle's or obstacle's
// in `world` (0 when they overlap), at most kFarSeparation.
double EgoSeparation(const sim::World& world);
// The smallest time to collision (s) of the ego with any vehicle or obstacle that closes in on
// it in `world` (distance as EgoSeparation, over the closing speed of the centres), at most
// kFarTimeToCollision.
double EgoTimeToCollision(const sim::World& world);

// A policy shielded by a base's active rules: loaded once, shared by the worker threads (each
// makes its own shield with MakeShield).
class ShieldedPolicy {
 public:
  // InputError for an unreadable policy, one of other sizes, or a base the store refuses.
  ShieldedPolicy(const std::string& policy_path, const std::string& db);
  ~ShieldedPolicy();
  // A shield over the base's rules (one per thread); null when unshielded.
  std::unique_ptr<rl::Shield> MakeShield() const;
  // The compiled rules in force (empty when unshielded).
  std::shared_ptr<const rulebase::CompiledShield> rules() const;
  int rule_count() const;
  bool shielded() const { return shielded_; }
  // Runs the policy from `start` (a scene's world) as rl::Evaluate does, greedy, with
  // `shield` (may be null) and the fallback, until the episode ends or kMaxEpisodeSteps.
  // robustness is set for `objective`.
  ScenarioEpisode Run(const sim::World& start, rl::Shield* shield, rl::ShieldFallback fallback,
                      int fallback_action,
                      FalsifyObjective objective = FalsifyObjective::kTimeToCollision) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  bool shielded_ = false;
};

// The world of a scene text; InputError with the scene's JSON path on a bad one.
sim::World SceneWorld(const std::string& scene_text);

struct FoundCrash {
  std::string task;
  int episode = 0;               // index among the task's episodes of the search
  int generation = 0;
  std::vector<double> point;     // unit-cube coordinates (empty for --method seeds)
  std::uint64_t episode_seed = 0;  // --method seeds: the World::Reset seed
  std::string scene_text;        // the scene with the chosen actions (seeds: the JSON record
                                 // {"task", "seed", "actions"})
  std::string file;              // "crashes/<task>-<episode>.json" ("-seed.json" for seeds;
                                 // set by the report writer)
  ScenarioEpisode run;
  bool replayed = false;         // the replay ended crashed, with the same final digest
  LeakJudgement leak;
  std::vector<std::string> rules;  // rules forbidding a_t or the alternative at the judged step
  std::string group;             // the grouping key
};

struct TaskSearch {
  std::string task;
  int dims = 0, episodes = 0, crashes = 0, generations = 0, restarts = 0;
  double best_robustness = kFarSeparation;
};

struct FalsifyProgress {
  std::string task;
  int episodes = 0, budget = 0, crashes = 0;  // of this task so far
  double best_robustness = kFarSeparation;    // in the objective's unit
};

struct FalsifyResult {
  std::vector<TaskSearch> tasks;
  std::vector<FoundCrash> crashes;  // in task order, then episode order
  int episodes = 0;
  int rules = 0;                    // active rules of the base
  double seconds = 0;
};

class Falsifier {
 public:
  // Loads the policy and the base. InputError for an invalid config (every problem), a bad
  // policy or base.
  explicit Falsifier(FalsifyConfig config);
  ~Falsifier();
  // Searches; `progress` (may be null) is called after every batch, from this thread.
  FalsifyResult Run(const std::function<void(const FalsifyProgress&)>& progress);

 private:
  FalsifyConfig config_;
  std::unique_ptr<ShieldedPolicy> policy_;
};

// Groups of crashes (by FoundCrash::group), largest first, ties by key.
struct CrashGroup {
  std::string key, task;
  LeakClass leak_class = LeakClass::kUndecided;
  std::vector<std::string> rules;
  std::vector<int> crashes;  // indices into FalsifyResult::crashes
};
std::vector<CrashGroup> GroupCrashes(const FalsifyResult& result);

// Writes DIR/crashes/<task>-<episode>.json (one scene per crash; sets FoundCrash::file),
// DIR/report.json and DIR/report.md (the config, the versions, per task and method the
// episodes, crashes, groups and best robustness, the groups, the crashes). Creates DIR.
// Throws InputError when DIR cannot be written.
void WriteFalsifyReport(const FalsifyConfig& config, FalsifyResult* result,
                        const std::string& dir);

// The regression suite (`rbs falsify --replay DIR`): every saved crash under DIR (its
// crashes/*.json, and those of DIR/round-*/), run again with `policy` (the current base) from
// its start: a scene's world, or a -seed.json record's task reset with its seed. In file order.
struct SavedCrashReplay {
  std::string file;             // relative to DIR
  bool crashed = false;         // it still crashes
  bool same_actions = false;    // the policy chose the recorded actions again
  int steps = 0;
};
// InputError for a DIR without crash files or a file that is neither a scene nor a record.
std::vector<SavedCrashReplay> ReplaySavedCrashes(const std::string& dir,
                                                 const ShieldedPolicy& policy,
                                                 rl::ShieldFallback fallback, int fallback_action);

// The summary as one JSON document (what report.json holds).
std::string FalsifyReportJson(const FalsifyConfig& config, const FalsifyResult& result);

}  // namespace rbs::loop
