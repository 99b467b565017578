#pragma once
// The shield interface (rl.md, "Interfaces"; paper section 5, equations 1 and 3).
// The rule shield (compiled rule base, adapted in cli/) and learned shields implement it.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace rbs::rl {

// One catastrophic transition, handed to the shield so that it can learn from it (the rule
// shield passes it to a mistake analyst; a learned shield adds it to its unsafe buffer).
struct Incident {
  int env_index = 0;                  // which of the vectorized environments
  int episode = 0;                    // episode number of that environment
  std::uint64_t episode_seed = 0;     // seed the episode was reset with (for replay)
  int task = 0;
  std::vector<int> actions;           // every action of the episode, the last one crashed
  std::vector<std::vector<double>> observations;  // observation before each action
  std::int64_t train_step = 0;        // the trainer's steps (all environments) at the crash
};

// How often one rule forbade a task-valid action (paper figure 3, "how often each rule
// prevented an action").
struct RuleBlockCount {
  std::string rule;
  std::int64_t count = 0;
};

class Shield {
 public:
  virtual ~Shield() = default;

  // Bit a set = action a is forbidden in `obs`. Must be cheap: called on every step.
  virtual std::uint32_t Forbidden(std::span<const double> obs) = 0;

  // Forbidden masks for `count` observations stored contiguously (count * obs_size doubles).
  virtual void ForbiddenBatch(std::span<const double> obs, int count, std::span<std::uint32_t> out) {
    const int n = static_cast<int>(obs.size()) / (count > 0 ? count : 1);
    for (int i = 0; i < count; ++i) out[i] = Forbidden(obs.subspan(i * n, n));
  }

  // The deadlock semantics the shield declares (issue 22): when it forbids every action of
  // `valid` in `obs`, the non-empty subset of `valid` it allows after all; 0 when it declares
  // none (ShieldFallback then chooses). Called only on such steps, after Forbidden(obs).
  virtual std::uint32_t DeadlockChoice(std::span<const double> obs, std::uint32_t valid) {
    (void)obs;
    (void)valid;
    return 0;
  }

  // ShieldFallback::kLeastViolated: of the actions in `among` (which it forbids in `obs`), the
  // one nearest to being allowed, ties going to `prefer` when it is among them; -1 when the
  // shield cannot say (then kDeclared's choice acts). Called only on deadlock steps.
  virtual int LeastViolated(std::span<const double> obs, std::uint32_t among, int prefer) {
    (void)obs;
    (void)among;
    (void)prefer;
    return -1;
  }

  // Called after a catastrophe; returns the number of new rules the shield took in.
  virtual int OnIncident(const Incident& incident) { (void)incident; return 0; }

  // Called between steps: a shield may swap in a new rule set here (never mid-step).
  virtual void Refresh() {}

  // Added for the training loop (issue 6); defaults keep simple shields simple.

  // Called at the end of every episode (after OnIncident when it ended in a catastrophe) with
  // the whole trajectory, so a shield can log safe transitions (rules.md section 5).
  virtual void OnEpisodeEnd(const Incident& trajectory, bool catastrophe) {
    (void)trajectory;
    (void)catastrophe;
  }

  // Number of rules (or learned constraints) currently active; logged per episode.
  virtual int ActiveRuleCount() const { return 0; }

  // How often each rule forbade an action, for shields that know their rules.
  virtual std::vector<RuleBlockCount> BlockCounts() const { return {}; }
};

}  // namespace rbs::rl
