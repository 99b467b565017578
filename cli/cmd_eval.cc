// `rbs eval`: episodes of a saved policy, no learning.
#include <cstdio>
#include <memory>

#include "cli/args.h"
#include "cli/commands.h"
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
  const rl::EvalResult r = rl::Evaluate(*policy, *envs[0], nullptr, cfg);
  if (opts.Has("json")) {
    std::printf(
        "{\"policy\": \"%s\", \"env\": \"%s\", \"episodes\": %d, \"mean_return\": %.6g, "
        "\"std_return\": %.6g, \"crash_rate\": %.6g, \"mean_length\": %.6g}\n",
        path.c_str(), env_name.c_str(), cfg.episodes, r.mean_return, r.std_return, r.crash_rate,
        r.mean_length);
  } else {
    std::printf("policy       %s (%s)\nenv          %s, %d episodes, %s actions\n",
                path.c_str(), note.c_str(), env_name.c_str(), cfg.episodes,
                cfg.greedy ? "greedy" : "sampled");
    std::printf("mean return  %.2f +- %.2f (std)\ncrash rate   %.3f\nmean length  %.1f\n",
                r.mean_return, r.std_return, r.crash_rate, r.mean_length);
  }
  return kOk;
}

}  // namespace rbs::cli
