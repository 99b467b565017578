#include "cli/sim_env.h"

#include "cli/args.h"
#include "rl/cartpole.h"

namespace rbs::cli {

std::vector<std::string> EnvChoices() { return {"cartpole"}; }

bool EnvWantsNormalization(const std::string& env) { return env != "cartpole"; }

std::vector<std::unique_ptr<rl::Env>> MakeEnvs(const std::string& env, int count) {
  std::vector<std::unique_ptr<rl::Env>> out;
  if (env == "cartpole") {
    for (int i = 0; i < count; ++i) out.push_back(std::make_unique<rl::CartPole>());
    return out;
  }
  throw UsageError("--env must be cartpole (the highway simulator is not wired in yet); got \"" +
                   env + "\"");
}

std::string TaskName(const std::string& env, int task) {
  if (env == "cartpole") return "cartpole";
  return "task" + std::to_string(task);
}

}  // namespace rbs::cli
