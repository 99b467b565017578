#include "loop/evaluation.h"

#include "loop/errors.h"
#include "loop/sim_env.h"
#include "loop/training_store.h"

namespace rbs::loop {

PolicyEvaluation::PolicyEvaluation(const std::string& path, const std::string& env,
                                   const std::string& db)
    : env_name_(env) {
  if (std::string e = rl::LoadPolicy(path, &policy_, &note_); !e.empty()) throw InputError(e);
  envs_ = MakeEnvs(env, 1);
  if (envs_[0]->ObservationSize() != policy_->spec().observation_size ||
      envs_[0]->ActionCount() != policy_->spec().action_count) {
    throw InputError("--policy " + path + " was trained for " +
                     std::to_string(policy_->spec().observation_size) + " observations and " +
                     std::to_string(policy_->spec().action_count) + " actions; --env " + env +
                     " has " + std::to_string(envs_[0]->ObservationSize()) + " and " +
                     std::to_string(envs_[0]->ActionCount()));
  }
  if (db.empty()) return;
  if (env == "cartpole") throw InputError("--db needs a highway environment, not cartpole");
  const rulebase::Schema& schema = HighwaySchema();
  rulebase::StoreOptions so;
  so.read_only = true;
  try {
    store_ = rulebase::Store::Open(db, schema, so);
  } catch (const rulebase::StoreError& e) {
    throw InputError("--db " + db + ": " + e.what());
  }
  holder_ = RuleShield::MakeHolder(schema, LoadActiveRules(*store_));
  shield_ = std::make_unique<RuleShield>(schema, holder_, nullptr, nullptr);
}

PolicyEvaluation::~PolicyEvaluation() = default;

EvalReport PolicyEvaluation::Run(const rl::EvalConfig& config) {
  EvalReport out;
  out.result = rl::Evaluate(*policy_, *envs_[0], shield_.get(), config);
  for (const rl::EvalEpisode& e : out.result.episodes) {
    for (EvalTotals* row : {&out.tasks[TaskName(env_name_, e.task)], &out.total}) {
      ++row->episodes;
      row->crashes += e.cost > 0 ? 1 : 0;
      row->crashes_on_fallback += e.cost > 0 && e.crashed_on_fallback ? 1 : 0;
      row->return_sum += e.episode_return;
      row->steps += e.length;
      row->forbidden_steps += e.forbidden_steps;
      row->fallback_steps += e.fallback_steps;
    }
  }
  return out;
}

}  // namespace rbs::loop
