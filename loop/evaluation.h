#pragma once
// Episodes of a saved policy without learning (`rbs eval`), optionally shielded by the active
// rules of a rule base, with the figures per task: crash rate, return, how often the shield
// forbade a valid action or every valid action (the fallback chose), and crashes on fallback.
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "loop/rule_shield.h"
#include "rl/env.h"
#include "rl/evaluate.h"
#include "rl/policy.h"
#include "rulebase/store.h"

namespace rbs::loop {

// Totals over episodes (of one task, or of all).
struct EvalTotals {
  int episodes = 0, crashes = 0, crashes_on_fallback = 0;
  double return_sum = 0;
  std::int64_t steps = 0, forbidden_steps = 0, fallback_steps = 0;
};

struct EvalReport {
  rl::EvalResult result;                  // per episode, means
  std::map<std::string, EvalTotals> tasks;  // by task name (loop::TaskName)
  EvalTotals total;
};

class PolicyEvaluation {
 public:
  // Loads `policy_path` (rbs train's policy.bin) and makes one `env` environment; with `db`
  // not empty, opens that rule base read-only and shields the policy with its active rules.
  // Throws InputError for an unreadable policy, an environment of other sizes, a bad base.
  PolicyEvaluation(const std::string& policy_path, const std::string& env, const std::string& db);
  ~PolicyEvaluation();

  // Runs config.episodes episodes (deterministic for config.seed) and sums them up.
  EvalReport Run(const rl::EvalConfig& config);

  const std::string& policy_note() const { return note_; }  // what rbs train wrote with it
  // The shield's rule set, null without a rule base.
  const std::shared_ptr<rulebase::ShieldHolder>& holder() const { return holder_; }
  int shield_rules() const { return shield_ != nullptr ? shield_->ActiveRuleCount() : 0; }
  bool shielded() const { return shield_ != nullptr; }

 private:
  std::string env_name_, note_;
  std::unique_ptr<rl::ActorCritic> policy_;
  std::vector<std::unique_ptr<rl::Env>> envs_;
  std::unique_ptr<rulebase::Store> store_;
  std::shared_ptr<rulebase::ShieldHolder> holder_;
  std::unique_ptr<RuleShield> shield_;
};

}  // namespace rbs::loop
