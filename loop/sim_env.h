#pragma once
// The environments `rbs train` and `rbs eval` can run, as rl::Env objects: CartPole-v1 (rl/)
// and, once the simulator is wired in, the highway tasks and multi_task (sim::World).
#include <memory>
#include <string>
#include <vector>

#include "rl/env.h"
#include "rulebase/schema.h"

namespace rbs::loop {

// Highway episodes are truncated after this many policy steps (the two-way task ends only on a
// crash; the authors' trainer uses max_ep_len 500).
inline constexpr int kMaxEpisodeSteps = 500;

// Names accepted by --env, for messages.
std::vector<std::string> EnvChoices();

// True for environments whose observation is in raw physical units (the highway tasks): the
// training session turns on observation normalization for them.
bool EnvWantsNormalization(const std::string& env);

// `count` independent environments named `env`. Throws InputError for an unknown name or an
// environment that is not built.
std::vector<std::unique_ptr<rl::Env>> MakeEnvs(const std::string& env, int count);

// The task name for a task id of `env` ("cartpole", "highway", ...), used in the CSV logs.
std::string TaskName(const std::string& env, int task);

// The rule schema of the highway observation, built from sim::FeatureSchema() and the
// simulator's action names (identical to examples/schemas/highway.json). Built once.
const rulebase::Schema& HighwaySchema();

}  // namespace rbs::loop
