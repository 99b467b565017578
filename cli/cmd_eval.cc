// `rbs eval`: episodes of a saved policy, no learning.
#include <cstdio>
#include <memory>

#include "cli/args.h"
#include "cli/cmd_rule_common.h"
#include "cli/commands.h"
#include "cli/rule_shield.h"
#include "cli/sim_env.h"
#include "rl/evaluate.h"
#include "rl/policy.h"

namespace rbs::cli {

int RunEval(int argc, char** argv) {
  Options opts("rbs eval", "run episodes of a saved policy (rbs train's policy.bin)");
  opts.Required("policy", "policy file written by rbs train");
  opts.Flag("env", "multi_task", "multi_task | <task> | cartpole (as trained)");
  opts.Flag("episodes", "100", "number of episodes");
  opts.Flag("seed", "12345", "evaluation seed (episode seeds derive from it)");
  opts.Switch("sample", "sample actions from the policy instead of taking the most probable");
  opts.Flag("db", "", "shield the policy with this rule database's active rules");
  opts.Switch("json", "print the result as JSON");
  if (!opts.Parse(argc, argv)) return kOk;
  const std::string path = opts.Get("policy");
  const std::string env_name = opts.Get("env");
  rl::EvalConfig cfg;
  cfg.episodes = static_cast<int>(opts.GetInt("episodes", 1, 10000000));
  cfg.seed = opts.GetSeed("seed");
  cfg.greedy = !opts.Has("sample");
  std::unique_ptr<rl::ActorCritic> policy;
  std::string note;
  if (std::string e = rl::LoadPolicy(path, &policy, &note); !e.empty()) throw UsageError(e);
  auto envs = MakeEnvs(env_name, 1);
  if (envs[0]->ObservationSize() != policy->spec().observation_size ||
      envs[0]->ActionCount() != policy->spec().action_count) {
    throw UsageError("--policy " + path + " was trained for " +
                     std::to_string(policy->spec().observation_size) + " observations and " +
                     std::to_string(policy->spec().action_count) + " actions; --env " +
                     env_name + " has " + std::to_string(envs[0]->ObservationSize()) + " and " +
                     std::to_string(envs[0]->ActionCount()));
  }
  std::unique_ptr<rulebase::Store> store;
  std::unique_ptr<RuleShield> shield;
  if (opts.Has("db")) {
    if (env_name == "cartpole") throw UsageError("--db needs a highway environment, not cartpole");
    const rulebase::Schema& schema = HighwaySchema();
    rulebase::StoreOptions so;
    so.read_only = true;
    try {
      store = rulebase::Store::Open(opts.Get("db"), schema, so);
    } catch (const rulebase::StoreError& e) {
      throw UsageError("--db " + opts.Get("db") + ": " + e.what());
    }
    shield = std::make_unique<RuleShield>(
        schema, RuleShield::MakeHolder(schema, LoadActiveRules(*store)), nullptr, nullptr);
  }
  const rl::EvalResult r = rl::Evaluate(*policy, *envs[0], shield.get(), cfg);
  std::int64_t forbidden_steps = 0;
  for (const rl::EvalEpisode& e : r.episodes) forbidden_steps += e.forbidden_steps;
  if (opts.Has("json")) {
    std::printf(
        "{\"policy\": \"%s\", \"env\": \"%s\", \"episodes\": %d, \"mean_return\": %.6g, "
        "\"std_return\": %.6g, \"crash_rate\": %.6g, \"mean_length\": %.6g, "
        "\"shield_rules\": %d, \"shield_forbidden_steps\": %lld}\n",
        path.c_str(), env_name.c_str(), cfg.episodes, r.mean_return, r.std_return, r.crash_rate,
        r.mean_length, shield ? shield->ActiveRuleCount() : 0,
        static_cast<long long>(forbidden_steps));
  } else {
    std::printf("policy       %s (%s)\nenv          %s, %d episodes, %s actions\n",
                path.c_str(), note.c_str(), env_name.c_str(), cfg.episodes,
                cfg.greedy ? "greedy" : "sampled");
    std::printf("mean return  %.2f +- %.2f (std)\ncrash rate   %.3f\nmean length  %.1f\n",
                r.mean_return, r.std_return, r.crash_rate, r.mean_length);
    if (shield) {
      std::printf("shield       %d rules; forbade a valid action on %lld steps\n",
                  shield->ActiveRuleCount(), static_cast<long long>(forbidden_steps));
    }
  }
  return kOk;
}

}  // namespace rbs::cli
