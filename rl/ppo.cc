#include "rl/ppo.h"

#include <bit>
#include <chrono>
#include <sstream>
#include <stdexcept>

#include "rl/categorical.h"
#include "rl/fallback.h"
#include "rl/lagrange.h"

namespace rbs::rl {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

PolicySpec SpecFor(const PpoConfig& c, const std::vector<Env*>& envs) {
  if (envs.empty() || envs[0] == nullptr) throw std::invalid_argument("PpoTrainer: no envs");
  PolicySpec spec;
  spec.observation_size = envs[0]->ObservationSize();
  spec.action_count = envs[0]->ActionCount();
  spec.hidden = c.hidden;
  spec.normalize_observations = c.normalize_observations;
  return spec;
}

std::uint32_t AllActions(int n) { return n >= 32 ? ~0u : (1u << n) - 1u; }

}  // namespace

PpoTrainer::PpoTrainer(const PpoConfig& config, std::vector<Env*> envs, Shield* shield)
    : config_(config),
      envs_(std::move(envs)),
      shield_(shield),
      obs_size_(SpecFor(config, envs_).observation_size),
      action_count_(SpecFor(config, envs_).action_count),
      rng_(config.seed),
      policy_(std::make_unique<ActorCritic>(SpecFor(config, envs_))),
      actor_adam_(policy_->actor().ParameterCount(), {.epsilon = config.adam_epsilon}),
      critic_adam_(policy_->critic().ParameterCount(), {.epsilon = config.adam_epsilon}),
      buffer_(obs_size_, config.num_steps, config.num_envs),
      raw_obs_(Eigen::MatrixXd::Zero(obs_size_, config.num_envs)),
      forbidden_(config.num_envs, 0u),
      forced_(config.num_envs, -1),
      env_state_(config.num_envs) {
  if (auto problems = config.Validate(); !problems.empty()) {
    std::string all;
    for (const auto& p : problems) all += (all.empty() ? "" : "; ") + p;
    throw std::invalid_argument("PpoConfig: " + all);
  }
  if (static_cast<int>(envs_.size()) != config.num_envs) {
    throw std::invalid_argument("PpoTrainer: got " + std::to_string(envs_.size()) +
                                " envs, config.num_envs is " + std::to_string(config.num_envs));
  }
  for (Env* env : envs_) {
    if (env == nullptr || env->ObservationSize() != obs_size_ ||
        env->ActionCount() != action_count_) {
      throw std::invalid_argument("PpoTrainer: environments differ in size");
    }
  }
  if (action_count_ > 32) throw std::invalid_argument("PpoTrainer: more than 32 actions");
  Rng init_rng(MixSeed(config.seed, 0x1417));
  policy_->Init(init_rng);
  stats_.total_iterations = static_cast<int>(config.Iterations());
  if (HasCostCritic()) {
    // Its own stream, so that the actor and critic start as in plain PPO.
    Rng cost_rng(MixSeed(config.seed, 0x1418));
    cost_critic_ = std::make_unique<Mlp>(obs_size_, config.hidden, 1);
    cost_critic_->InitOrthogonal(cost_rng, std::sqrt(2.0), 1.0);
    cost_adam_ = std::make_unique<Adam>(cost_critic_->ParameterCount(),
                                        AdamConfig{.epsilon = config.adam_epsilon});
  }
  if (config.cost_method == CostMethod::kLagrangian) {
    lagrange_ = std::make_unique<Lagrange>(LagrangeConfig{
        .cost_limit = config.cost_limit, .penalty_init = config.penalty_init,
        .penalty_lr = config.penalty_lr, .pid = config.pid_lagrangian, .pid_kp = config.pid_kp,
        .pid_ki = config.pid_ki, .pid_kd = config.pid_kd, .pid_d_delay = config.pid_d_delay});
    stats_.lagrange_multiplier = lagrange_->lambda();
  }
  for (int e = 0; e < config.num_envs; ++e) ResetEnv(e);
}

PpoTrainer::~PpoTrainer() = default;

void PpoTrainer::ResetEnv(int e) {
  EnvState& s = env_state_[e];
  s.episode_seed = MixSeed(MixSeed(config_.seed, 1000 + static_cast<std::uint64_t>(e)),
                           static_cast<std::uint64_t>(s.episode));
  s.episode_return = s.episode_cost = 0.0;
  s.length = 0;
  s.actions.clear();
  s.observations.clear();
  envs_[e]->Reset(s.episode_seed, std::span<double>(raw_obs_.col(e).data(), obs_size_));
  s.task = 0;
}

void PpoTrainer::Train(TrainObserver* observer) {
  while (RunIteration(observer)) {
    if (observer != nullptr && observer->StopRequested()) break;
  }
}

bool PpoTrainer::RunIteration(TrainObserver* observer) {
  if (stats_.iterations >= stats_.total_iterations) return false;
  const auto start = Clock::now();
  const double frac =
      1.0 - static_cast<double>(stats_.iterations) / static_cast<double>(stats_.total_iterations);
  stats_.learning_rate = config_.anneal_lr ? frac * config_.learning_rate : config_.learning_rate;
  Collect(observer);
  const auto collected = Clock::now();
  Update();
  const auto done = Clock::now();
  stats_.seconds_update += Seconds(collected, done);
  stats_.seconds_total += Seconds(start, done);
  ++stats_.iterations;
  if (observer != nullptr) observer->OnIteration(stats_);
  return stats_.iterations < stats_.total_iterations;
}

std::uint32_t PpoTrainer::AllowedMask(int e, std::uint32_t forbidden, bool* policy_sampled) {
  const std::uint32_t valid = envs_[e]->ValidActions() & AllActions(action_count_);
  if (valid == 0) throw std::logic_error("Env::ValidActions() is empty");
  *policy_sampled = true;
  forced_[e] = -1;
  const std::uint32_t blocked = forbidden & valid;
  if (blocked == 0) return valid;
  ++stats_.shield_interventions;
  for (std::uint32_t b = blocked; b != 0; b &= b - 1) {
    ++stats_.forbidden_by_action[std::countr_zero(b)];
  }
  if (const std::uint32_t allowed = valid & ~blocked; allowed != 0) return allowed;
  ++stats_.shield_fallbacks;
  const FallbackChoice c =
      ResolveFallback(config_.fallback, config_.fallback_action, valid, shield_,
                      std::span<const double>(raw_obs_.col(e).data(), obs_size_));
  if (c.declared) ++stats_.shield_declared;
  *policy_sampled = c.policy_sampled;
  forced_[e] = c.action;
  return c.allowed;
}

int PpoTrainer::ChooseAction(std::span<const double> logits, std::uint32_t allowed,
                             bool policy_sampled, int forced, double* log_prob) {
  double lp[32], probs[32];
  std::span<double> log_probs(lp, action_count_);
  MaskedLogSoftmax(logits, allowed, log_probs);
  int action = 0;
  if (forced >= 0) {
    action = forced;
  } else if (policy_sampled) {
    for (int a = 0; a < action_count_; ++a) probs[a] = (allowed >> a & 1u) ? std::exp(lp[a]) : 0;
    action = SampleIndex(std::span<const double>(probs, action_count_), rng_);
  } else {  // uniform among the valid actions
    int k = UniformInt(rng_, std::popcount(allowed));
    std::uint32_t bits = allowed;
    while (k-- > 0) bits &= bits - 1;
    action = std::countr_zero(bits);
  }
  *log_prob = lp[action];
  return action;
}

void PpoTrainer::Collect(TrainObserver* observer) {
  const int n = config_.num_envs;
  Eigen::MatrixXd x, logits, values, cost_values;
  rollout_cost_ = rollout_length_ = 0;
  rollout_episodes_ = 0;
  for (int t = 0; t < config_.num_steps; ++t) {
    const auto t0 = Clock::now();
    if (config_.normalize_observations) policy_->normalizer().Update(raw_obs_);
    policy_->Preprocess(raw_obs_, &x);
    policy_->actor().Forward(x, &logits);
    policy_->critic().Forward(x, &values);
    buffer_.observations.middleCols(static_cast<Eigen::Index>(t) * n, n) = x;
    if (cost_critic_ != nullptr) {
      cost_critic_->Forward(x, &cost_values);
      for (int e = 0; e < n; ++e) buffer_.cost_values[buffer_.Index(t, e)] = cost_values(0, e);
    }
    const auto t1 = Clock::now();
    if (shield_ != nullptr) {
      shield_->ForbiddenBatch(std::span<const double>(raw_obs_.data(), raw_obs_.size()), n,
                              forbidden_);
    }
    const auto t2 = Clock::now();
    stats_.seconds_policy += Seconds(t0, t1);
    stats_.seconds_shield += Seconds(t1, t2);
    for (int e = 0; e < n; ++e) {
      bool policy_sampled = true;
      const std::uint32_t allowed = AllowedMask(e, forbidden_[e], &policy_sampled);
      StepEnv(e, t, allowed, policy_sampled,
              std::span<const double>(logits.col(e).data(), action_count_), values(0, e),
              observer);
    }
    if (shield_ != nullptr) {
      const auto r0 = Clock::now();
      shield_->Refresh();
      stats_.seconds_shield += Seconds(r0, Clock::now());
    }
  }
  policy_->Preprocess(raw_obs_, &x);
  policy_->critic().Forward(x, &values);
  std::vector<double> last_values(values.data(), values.data() + n);
  ComputeGae(last_values, config_.gamma, config_.gae_lambda, &buffer_);
  if (cost_critic_ != nullptr) {
    cost_critic_->Forward(x, &cost_values);
    std::vector<double> last_costs(cost_values.data(), cost_values.data() + n);
    ComputeCostGae(last_costs, config_.cost_gamma, config_.cost_gae_lambda, &buffer_);
  }
  if (rollout_episodes_ > 0) {
    last_mean_cost_ = rollout_cost_ / rollout_episodes_;
    last_mean_length_ = rollout_length_ / rollout_episodes_;
    stats_.mean_episode_cost = last_mean_cost_;
  }
}

void PpoTrainer::StepEnv(int e, int t, std::uint32_t allowed, bool policy_sampled,
                         std::span<const double> logits, double value, TrainObserver* observer) {
  double log_prob = 0.0;
  const int action = ChooseAction(logits, allowed, policy_sampled, forced_[e], &log_prob);
  const int i = buffer_.Index(t, e);
  buffer_.actions[i] = action;
  buffer_.log_probs[i] = log_prob;
  buffer_.values[i] = value;
  buffer_.masks[i] = allowed;
  buffer_.policy_sampled[i] = policy_sampled ? 1 : 0;
  EnvState& s = env_state_[e];
  std::span<double> obs(raw_obs_.col(e).data(), obs_size_);
  if (shield_ != nullptr) {
    s.actions.push_back(action);
    s.observations.emplace_back(obs.begin(), obs.end());
  }
  const auto t0 = Clock::now();
  const StepResult r = envs_[e]->Step(action, obs);
  stats_.seconds_env += Seconds(t0, Clock::now());
  ++stats_.steps;
  ++s.length;
  s.task = r.task;
  s.episode_return += r.reward;
  s.episode_cost += r.cost;
  double reward = r.reward;
  if (r.cost > 0.0 && config_.replace_catastrophe_reward) reward = config_.catastrophe_reward;
  double cost = r.cost;
  const bool done = r.terminated || r.truncated;
  if (r.truncated && !r.terminated && config_.bootstrap_truncation) {
    Eigen::MatrixXd x, v;
    policy_->Preprocess(raw_obs_.col(e), &x);
    policy_->critic().Forward(x, &v);
    reward += config_.gamma * v(0, 0);
    if (cost_critic_ != nullptr) {
      cost_critic_->Forward(x, &v);
      cost += config_.cost_gamma * v(0, 0);
    }
  }
  buffer_.rewards[i] = reward;
  buffer_.costs[i] = cost;
  buffer_.dones[i] = done ? 1 : 0;
  if (r.cost > 0.0) ++stats_.catastrophes;
  if (r.cost > 0.0 && shield_ != nullptr) {
    const auto c0 = Clock::now();
    Incident incident{.env_index = e, .episode = static_cast<int>(s.episode),
                      .episode_seed = s.episode_seed, .task = r.task, .actions = s.actions,
                      .observations = s.observations, .train_step = stats_.steps};
    stats_.rules_taken += shield_->OnIncident(incident);
    stats_.seconds_incident += Seconds(c0, Clock::now());
  }
  if (done) FinishEpisode(e, r, observer);
}

void PpoTrainer::FinishEpisode(int e, const StepResult& result, TrainObserver* observer) {
  EnvState& s = env_state_[e];
  ++stats_.episodes;
  rollout_cost_ += s.episode_cost;
  rollout_length_ += s.length;
  ++rollout_episodes_;
  if (shield_ != nullptr) {
    const auto c0 = Clock::now();
    // ResetEnv clears the trajectory next, so it can be moved out.
    Incident trajectory{.env_index = e, .episode = static_cast<int>(s.episode),
                        .episode_seed = s.episode_seed, .task = s.task,
                        .actions = std::move(s.actions),
                        .observations = std::move(s.observations)};
    shield_->OnEpisodeEnd(trajectory, s.episode_cost > 0.0);
    stats_.seconds_incident += Seconds(c0, Clock::now());
  }
  EpisodeRecord rec{.env_index = e, .episode = s.episode, .episode_seed = s.episode_seed,
                    .task = s.task, .step = stats_.steps, .episode_return = s.episode_return,
                    .cost = s.episode_cost, .length = s.length, .terminated = result.terminated,
                    .active_rules = shield_ != nullptr ? shield_->ActiveRuleCount() : 0};
  if (observer != nullptr) observer->OnEpisode(rec);
  ++s.episode;
  ResetEnv(e);
}

}  // namespace rbs::rl
