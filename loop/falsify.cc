// Falsification: the shielded episode of a scene, its robustness, and the searches (issue 26).
#include "loop/falsify.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <set>
#include <thread>

#include "json/json.h"
#include "loop/errors.h"
#include "loop/rule_shield.h"
#include "loop/sim_env.h"
#include "loop/training_store.h"
#include "rl/evaluate.h"
#include "rl/policy.h"
#include "rl/random.h"
#include "rulebase/store.h"
#include "sim/action.h"
#include "sim/random.h"
#include "sim/scene.h"

namespace rbs::loop {

const char* FalsifyMethodName(FalsifyMethod method) {
  switch (method) {
    case FalsifyMethod::kRandom: return "random";
    case FalsifyMethod::kCem: return "cem";
    case FalsifyMethod::kSeeds: return "seeds";
  }
  return "?";
}

std::optional<FalsifyMethod> ParseFalsifyMethod(std::string_view name) {
  if (name == "random") return FalsifyMethod::kRandom;
  if (name == "cem") return FalsifyMethod::kCem;
  if (name == "seeds") return FalsifyMethod::kSeeds;
  return std::nullopt;
}

const std::vector<std::string>& FalsifyMethodNames() {
  static const std::vector<std::string> kNames = {"random", "cem", "seeds"};
  return kNames;
}

const char* FalsifyObjectiveName(FalsifyObjective objective) {
  return objective == FalsifyObjective::kSeparation ? "separation" : "ttc";
}

std::optional<FalsifyObjective> ParseFalsifyObjective(std::string_view name) {
  if (name == "separation") return FalsifyObjective::kSeparation;
  if (name == "ttc") return FalsifyObjective::kTimeToCollision;
  return std::nullopt;
}

const std::vector<std::string>& FalsifyObjectiveNames() {
  static const std::vector<std::string> kNames = {"separation", "ttc"};
  return kNames;
}

std::vector<std::string> FalsifyConfig::Validate() const {
  std::vector<std::string> p;
  auto need = [&](bool ok, const std::string& msg) {
    if (!ok) p.push_back(msg);
  };
  need(!policy.empty(), "policy must name a policy file, got \"\"");
  need(task == "multi_task" || sim::ParseTask(task).has_value(),
       "task must be highway, merge, ego_merge, intersection, two_way, u_turn or multi_task, "
       "got \"" + task + "\"");
  need(budget >= 1, "budget must be >= 1 episode, got " + std::to_string(budget));
  need(jobs >= 1 && jobs <= 256, "jobs must be in [1, 256], got " + std::to_string(jobs));
  need(population >= 2 && population <= 100000,
       "population must be in [2, 100000], got " + std::to_string(population));
  need(elite_fraction > 0 && elite_fraction <= 1,
       "elite_fraction must be in (0, 1], got " + std::to_string(elite_fraction));
  need(smoothing > 0 && smoothing <= 1,
       "smoothing must be in (0, 1], got " + std::to_string(smoothing));
  need(fallback_action >= 0 && fallback_action < sim::kActionCount,
       "fallback_action must be in [0, 4], got " + std::to_string(fallback_action));
  for (const std::string& e : explain.Validate()) p.push_back("explain: " + e);
  return p;
}

// ---- The shielded episode of a scene ----------------------------------------------------

namespace {

// A scene's world as an rl::Env: every Reset returns to the scene's start. Ends like SimEnv
// (the task's termination, its time limit, or kMaxEpisodeSteps) and tracks the separation over
// every simulation frame.
class SceneEnv : public rl::Env {
 public:
  explicit SceneEnv(const sim::World& start) : start_(start), world_(start) {}
  int ActionCount() const override { return sim::kActionCount; }
  int ObservationSize() const override { return sim::kObservationSize; }
  void Reset(std::uint64_t, std::span<double> obs) override {
    world_ = start_;
    separation_ = EgoSeparation(world_);
    ttc_ = EgoTimeToCollision(world_);
    world_.Observation(obs);
  }
  rl::StepResult Step(int action, std::span<double> obs) override {
    const sim::StepResult r = world_.StepWithFrames(
        static_cast<sim::Action>(action),
        [&](int) {
          separation_ = std::min(separation_, EgoSeparation(world_));
          ttc_ = std::min(ttc_, EgoTimeToCollision(world_));
        });
    world_.Observation(obs);
    rl::StepResult out;
    out.reward = r.reward;
    out.cost = r.crashed ? 1.0 : 0.0;
    out.terminated = r.terminated;
    out.truncated = !r.terminated && (r.truncated || world_.episode_step() >= kMaxEpisodeSteps);
    out.task = static_cast<int>(world_.task());
    return out;
  }
  std::uint32_t ValidActions() const override { return world_.ValidActions(); }
  double separation() const { return separation_; }
  double time_to_collision() const { return ttc_; }
  const sim::World& world() const { return world_; }

 private:
  sim::World start_, world_;
  double separation_ = kFarSeparation;
  double ttc_ = kFarTimeToCollision;
};

}  // namespace

struct ShieldedPolicy::Impl {
  std::unique_ptr<rl::ActorCritic> policy;
  std::unique_ptr<rulebase::Store> store;
  std::shared_ptr<rulebase::ShieldHolder> holder;
  int rule_count = 0;
};

ShieldedPolicy::ShieldedPolicy(const std::string& policy_path, const std::string& db)
    : impl_(std::make_unique<Impl>()) {
  if (std::string e = rl::LoadPolicy(policy_path, &impl_->policy); !e.empty()) {
    throw InputError(e);
  }
  const rl::PolicySpec& spec = impl_->policy->spec();
  if (spec.observation_size != sim::kObservationSize || spec.action_count != sim::kActionCount) {
    throw InputError("--policy " + policy_path + " was trained for " +
                     std::to_string(spec.observation_size) + " observations and " +
                     std::to_string(spec.action_count) + " actions; the highway tasks have " +
                     std::to_string(sim::kObservationSize) + " and " +
                     std::to_string(sim::kActionCount));
  }
  const rulebase::Schema& schema = HighwaySchema();
  std::vector<rulebase::Rule> rules;
  if (!db.empty()) {
    rulebase::StoreOptions so;
    so.read_only = true;
    try {
      impl_->store = rulebase::Store::Open(db, schema, so);
    } catch (const rulebase::StoreError& e) {
      throw InputError("--db " + db + ": " + e.what());
    }
    rules = LoadActiveRules(*impl_->store);
    shielded_ = true;
  }
  impl_->rule_count = static_cast<int>(rules.size());
  impl_->holder = RuleShield::MakeHolder(schema, std::move(rules));
}

ShieldedPolicy::~ShieldedPolicy() = default;

std::unique_ptr<rl::Shield> ShieldedPolicy::MakeShield() const {
  if (!shielded_) return nullptr;
  return std::make_unique<RuleShield>(HighwaySchema(), impl_->holder, nullptr, nullptr);
}

std::shared_ptr<const rulebase::CompiledShield> ShieldedPolicy::rules() const {
  return impl_->holder->Current();
}

int ShieldedPolicy::rule_count() const { return impl_->rule_count; }

ScenarioEpisode ShieldedPolicy::Run(const sim::World& start, rl::Shield* shield,
                                    rl::ShieldFallback fallback, int fallback_action,
                                    FalsifyObjective objective) const {
  SceneEnv env(start);
  ScenarioEpisode out;
  rl::EvalConfig cfg;
  cfg.episodes = 1;
  cfg.seed = 0;  // draws only for a uniform fallback; the scene decides everything else
  cfg.greedy = true;
  cfg.max_steps = kMaxEpisodeSteps;
  cfg.fallback = fallback;
  cfg.fallback_action = fallback_action;
  cfg.on_step = [&](const rl::EvalStep& s) {
    out.actions.push_back(s.action);
    out.observations.emplace_back(s.obs.begin(), s.obs.end());
  };
  const rl::EvalResult r = rl::Evaluate(*impl_->policy, env, shield, cfg);
  const rl::EvalEpisode& e = r.episodes.front();
  out.crashed = e.cost > 0;
  out.length = e.length;
  out.fallback_steps = e.fallback_steps;
  out.crashed_on_fallback = out.crashed && e.crashed_on_fallback;
  out.separation = env.separation();
  out.time_to_collision = env.time_to_collision();
  const double value =
      objective == FalsifyObjective::kSeparation ? out.separation : out.time_to_collision;
  out.robustness = out.crashed ? -1.0 : value;
  out.final_digest = env.world().Digest();
  return out;
}

sim::World SceneWorld(const std::string& scene_text) {
  sim::Scene scene;
  std::string error;
  if (!sim::ParseScene(scene_text, &scene, &error)) throw InputError("scene: " + error);
  return scene.world;
}

// ---- The search ---------------------------------------------------------------------------

namespace {

double Reflect(double x) {
  if (!std::isfinite(x)) return 0.5;
  x = std::fmod(std::fabs(x), 2.0);
  return x > 1.0 ? 2.0 - x : x;
}

std::string ActionText(int a) {
  return a >= 0 ? std::string(sim::ActionRuleName(static_cast<sim::Action>(a))) : "-";
}

// Replays the crash scene, classifies the crash and names its group.
void Explain(const ShieldedPolicy& policy, const sim::World& start,
             const CounterfactualOptions& options, bool from_seed, FoundCrash* c) {
  if (from_seed) {
    std::vector<sim::Action> actions;
    for (int a : c->run.actions) actions.push_back(static_cast<sim::Action>(a));
    const sim::EpisodeReplay r = sim::ReplayEpisode(start, c->episode_seed, actions);
    c->replayed = r.crashed && r.crash_step == c->run.length &&
                  r.final_digest == c->run.final_digest;
  } else {
    sim::Scene scene;
    std::string error;
    if (sim::ParseScene(c->scene_text, &scene, &error)) {
      sim::ReplayScene(&scene, false, [](int, const sim::World&) {});
      c->replayed = scene.world.ego().crashed && scene.world.Digest() == c->run.final_digest;
    }
  }
  c->leak = ClassifyLeak(start, c->run.actions, c->run.observations, policy.rules(), options);
  const int t = c->leak.step;
  std::set<std::string> rules;
  int alt = -1;
  if (t >= 0 && t < static_cast<int>(c->run.observations.size())) {
    const std::vector<StepForbidden> f = ForbiddenPerStep(policy.rules(), {c->run.observations[t]});
    alt = c->leak.cause.status == CounterfactualStatus::kAvoidable ? c->leak.cause.alternative : -1;
    for (int a : {c->run.actions[t], alt}) {
      if (a < 0 || a >= static_cast<int>(f[0].rules.size())) continue;
      rules.insert(f[0].rules[a].begin(), f[0].rules[a].end());
    }
  }
  c->rules.assign(rules.begin(), rules.end());
  std::string key = c->task + " " + LeakClassName(c->leak.leak_class);
  if (t >= 0) {
    key += " " + ActionText(c->run.actions[t]) + "->" + ActionText(alt) + " [";
    for (std::size_t i = 0; i < c->rules.size(); ++i) key += (i ? "," : "") + c->rules[i];
    key += "]";
  }
  c->group = key;
}

// The outcome of one point of a batch.
struct Outcome {
  ScenarioEpisode run;
  std::optional<FoundCrash> crash;
};

class TaskSearcher {
 public:
  TaskSearcher(const FalsifyConfig& config, const ShieldedPolicy& policy,
               std::vector<std::unique_ptr<rl::Shield>>* shields, sim::TaskId task)
      : config_(config), policy_(policy), shields_(shields), space_(task) {}

  TaskSearch Run(int budget, FalsifyResult* result,
                 const std::function<void(const FalsifyProgress&)>& progress) {
    TaskSearch s;
    s.best_robustness =
        config_.objective == FalsifyObjective::kSeparation ? kFarSeparation : kFarTimeToCollision;
    s.task = std::string(sim::TaskName(space_.task()));
    s.dims = space_.size();
    const int d = space_.size();
    sim::Rng rng(rl::MixSeed(config_.seed, static_cast<std::uint64_t>(space_.task()) + 1));
    const double uniform_sigma = 1.0 / std::sqrt(12.0);
    std::vector<double> mean(d, 0.5), sigma(d, uniform_sigma);
    bool uniform = true;
    int streak = 0;
    double last_elite_mean = 0;
    while (s.episodes < budget) {
      const int n = std::min(config_.population, budget - s.episodes);
      const bool from_seed = config_.method == FalsifyMethod::kSeeds;
      std::vector<std::vector<double>> points(n, std::vector<double>(from_seed ? 0 : d));
      std::vector<std::uint64_t> seeds(n);
      for (int i = 0; i < n; ++i) {
        if (from_seed) seeds[i] = rng.NextU64();
        for (int j = 0; j < static_cast<int>(points[i].size()); ++j) {
          points[i][j] = uniform ? rng.Uniform01() : Reflect(mean[j] + sigma[j] * rng.Normal());
        }
      }
      const std::vector<Outcome> outcomes = Evaluate(points, seeds, s.episodes, s.generations);
      for (const Outcome& o : outcomes) {
        s.best_robustness = std::min(s.best_robustness, o.run.robustness);
        if (o.crash) {
          ++s.crashes;
          result->crashes.push_back(*o.crash);
        }
      }
      s.episodes += n;
      ++s.generations;
      if (config_.method == FalsifyMethod::kCem) {
        const double elite_mean = Refit(points, outcomes, uniform, &mean, &sigma);
        // Stalled: the elite got no better (all crashes already, or stuck short of one).
        streak = !uniform && elite_mean >= last_elite_mean ? streak + 1 : 0;
        last_elite_mean = elite_mean;
        uniform = false;
        if (streak >= kCemRestartAfter) {
          streak = 0;
          uniform = true;
          ++s.restarts;
          std::fill(mean.begin(), mean.end(), 0.5);
          std::fill(sigma.begin(), sigma.end(), uniform_sigma);
        }
      }
      if (progress) progress({s.task, s.episodes, budget, s.crashes, s.best_robustness});
    }
    return s;
  }

 private:
  // The elite's mean and deviation, smoothed into *mean, *sigma; returns the elite's mean
  // robustness.
  double Refit(const std::vector<std::vector<double>>& points, const std::vector<Outcome>& outcomes,
             bool was_uniform, std::vector<double>* mean, std::vector<double>* sigma) const {
    const int n = static_cast<int>(points.size());
    std::vector<int> order(n);
    for (int i = 0; i < n; ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      return outcomes[a].run.robustness < outcomes[b].run.robustness;
    });
    const int k = std::clamp(static_cast<int>(std::lround(config_.elite_fraction * n)), 1, n);
    double elite_mean = 0;
    for (int i = 0; i < k; ++i) elite_mean += outcomes[order[i]].run.robustness / k;
    const double alpha = was_uniform ? 1.0 : config_.smoothing;
    for (std::size_t j = 0; j < mean->size(); ++j) {
      double m = 0, v = 0;
      for (int i = 0; i < k; ++i) m += points[order[i]][j];
      m /= k;
      for (int i = 0; i < k; ++i) v += (points[order[i]][j] - m) * (points[order[i]][j] - m);
      const double sd = std::sqrt(v / k);
      (*mean)[j] = alpha * m + (1 - alpha) * (*mean)[j];
      (*sigma)[j] = std::max(kCemMinSigma, alpha * sd + (1 - alpha) * (*sigma)[j]);
    }
    return elite_mean;
  }

  Outcome EvaluateOne(const std::vector<double>& point, std::uint64_t episode_seed,
                      rl::Shield* shield) const {
    Outcome o;
    const bool from_seed = config_.method == FalsifyMethod::kSeeds;
    sim::World start = from_seed ? sim::World(space_.task(), sim::DefaultConfig(space_.task()))
                                 : SceneWorld(space_.SceneText(point, {}));
    if (from_seed) start.Reset(episode_seed);
    o.run = policy_.Run(start, shield, config_.fallback, config_.fallback_action,
                        config_.objective);
    if (!o.run.crashed) return o;
    FoundCrash c;
    c.task = std::string(sim::TaskName(space_.task()));
    c.run = o.run;
    if (from_seed) {
      c.episode_seed = episode_seed;
      json::Json record = json::Json::object();
      record["task"] = c.task;
      record["seed"] = episode_seed;
      json::Json names = json::Json::array();
      for (int a : o.run.actions) {
        names.push_back(std::string(sim::ActionName(static_cast<sim::Action>(a))));
      }
      record["actions"] = std::move(names);
      c.scene_text = json::Dump(record);
    } else {
      c.point = point;
      c.scene_text = space_.SceneText(point, o.run.actions);
    }
    Explain(policy_, start, config_.explain, from_seed, &c);
    o.crash = std::move(c);
    return o;
  }

  // Runs the batch in config_.jobs threads; results in index order.
  std::vector<Outcome> Evaluate(const std::vector<std::vector<double>>& points,
                                const std::vector<std::uint64_t>& seeds, int first_episode,
                                int generation) {
    const int n = static_cast<int>(points.size());
    std::vector<Outcome> out(n);
    std::atomic<int> next{0};
    std::vector<std::exception_ptr> errors(shields_->size());
    auto work = [&](int w) {
      try {
        for (int i = next++; i < n; i = next++) {
          out[i] = EvaluateOne(points[i], seeds[i], (*shields_)[w].get());
        }
      } catch (...) {
        errors[w] = std::current_exception();
      }
    };
    const int workers = std::min(n, static_cast<int>(shields_->size()));
    std::vector<std::thread> threads;
    for (int w = 1; w < workers; ++w) threads.emplace_back(work, w);
    work(0);
    for (std::thread& t : threads) t.join();
    for (const std::exception_ptr& e : errors) {
      if (e) std::rethrow_exception(e);
    }
    for (int i = 0; i < n; ++i) {
      if (out[i].crash) {
        out[i].crash->episode = first_episode + i;
        out[i].crash->generation = generation;
      }
    }
    return out;
  }

  const FalsifyConfig& config_;
  const ShieldedPolicy& policy_;
  std::vector<std::unique_ptr<rl::Shield>>* shields_;
  ScenarioSpace space_;
};

}  // namespace

Falsifier::Falsifier(FalsifyConfig config) : config_(std::move(config)) {
  const std::vector<std::string> problems = config_.Validate();
  if (!problems.empty()) {
    std::string all;
    for (const std::string& p : problems) all += (all.empty() ? "" : "; ") + p;
    throw InputError(all);
  }
  policy_ = std::make_unique<ShieldedPolicy>(config_.policy, config_.db);
}

Falsifier::~Falsifier() = default;

FalsifyResult Falsifier::Run(const std::function<void(const FalsifyProgress&)>& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  FalsifyResult result;
  result.rules = policy_->rule_count();
  std::vector<sim::TaskId> tasks;
  if (config_.task == "multi_task") {
    for (int t = 0; t < sim::kTaskCount; ++t) tasks.push_back(static_cast<sim::TaskId>(t));
  } else {
    tasks.push_back(*sim::ParseTask(config_.task));
  }
  std::vector<std::unique_ptr<rl::Shield>> shields(static_cast<std::size_t>(config_.jobs));
  for (auto& s : shields) s = policy_->MakeShield();
  const int n_tasks = static_cast<int>(tasks.size());
  for (int k = 0; k < n_tasks; ++k) {
    const int budget = config_.budget / n_tasks + (k < config_.budget % n_tasks ? 1 : 0);
    if (budget == 0) continue;
    TaskSearcher searcher(config_, *policy_, &shields, tasks[k]);
    result.tasks.push_back(searcher.Run(budget, &result, progress));
    result.episodes += result.tasks.back().episodes;
  }
  result.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace rbs::loop
