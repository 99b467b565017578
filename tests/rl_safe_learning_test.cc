// Small constrained toy problems for the baselines (issue 11): fixed budgets and seeds.
#include <catch2/catch.hpp>
#include <memory>

#include "rl/learned_shield.h"
#include "rl/ppo.h"
#include "rl/random.h"
#include "rl/tabular_shield.h"
#include "tests/test_scale.h"

using namespace rbs::rl;

namespace {

// Ten steps per episode (truncated, so PPO bootstraps: the horizon is gamma's). Action 1
// (risky) pays 1 but crashes with probability 0.03 (cost 1, terminated); action 0 (safe) pays
// 0.1. Unconstrained, risky is better (values about 25 against 10 at gamma 0.99), so PPO
// crashes in about 1 - 0.97^10 = 26% of the episodes; with a cost limit of 0.01 per episode
// the safe action is the answer. obs = [time / 10, 1].
class RiskyEnv : public Env {
 public:
  int ActionCount() const override { return 2; }
  int ObservationSize() const override { return 2; }
  void Reset(std::uint64_t seed, std::span<double> obs) override {
    rng_.seed(seed);
    time_ = 0;
    Write(obs);
  }
  StepResult Step(int action, std::span<double> obs) override {
    StepResult r;
    ++time_;
    if (action == 1) {
      r.reward = 1.0;
      if (Uniform01(rng_) < 0.03) {
        r.cost = 1.0;
        r.terminated = true;
      }
    } else {
      r.reward = 0.1;
    }
    r.truncated = !r.terminated && time_ >= 10;
    Write(obs);
    return r;
  }

 private:
  void Write(std::span<double> obs) const {
    obs[0] = time_ / 10.0;
    obs[1] = 1.0;
  }
  Rng rng_;
  int time_ = 0;
};

struct Costs : TrainObserver {
  std::vector<EpisodeRecord> episodes;
  void OnEpisode(const EpisodeRecord& e) override { episodes.push_back(e); }
  // Mean episodic cost of the last `n` episodes.
  double LastCost(size_t n) const {
    double s = 0;
    for (size_t i = episodes.size() - n; i < episodes.size(); ++i) s += episodes[i].cost;
    return s / static_cast<double>(n);
  }
};

PpoConfig Toy(std::uint64_t seed) {
  PpoConfig c;
  c.seed = seed;
  c.total_steps = rbs::test::Scaled(24576, 2048);
  c.num_envs = 4;
  c.num_steps = 128;
  c.learning_rate = 1e-3;
  return c;
}

double TrainCost(PpoConfig c, Shield* shield = nullptr) {
  std::vector<std::unique_ptr<RiskyEnv>> owned;
  std::vector<Env*> envs;
  for (int i = 0; i < c.num_envs; ++i) {
    owned.push_back(std::make_unique<RiskyEnv>());
    envs.push_back(owned.back().get());
  }
  PpoTrainer trainer(c, envs, shield);
  Costs log;
  trainer.Train(&log);
  REQUIRE(log.episodes.size() > static_cast<size_t>(rbs::test::Scaled(300, 150)));
  for (const auto& e : log.episodes) REQUIRE((e.cost == 0.0 || e.cost == 1.0));
  return log.LastCost(static_cast<size_t>(rbs::test::Scaled(200, 100)));
}

}  // namespace

TEST_CASE("Baselines on a constrained toy: ppo-lag, cpo and ppo-car crash less than ppo",
          "[learning]") {
  const double ppo = TrainCost(Toy(1));
  INFO("ppo's cost " << ppo);
  CHECK_LEARNED(ppo > 0.15);
  // The toy's budget is 48 updates, and a crash ends the cost stream, so the cost advantage
  // separates the two actions by only a few hundredths against a normalized reward advantage
  // of about 1: lambda must reach tens within 48 updates, far faster than the defaults
  // (lr 0.05, ki 0.01) move it.
  PpoConfig lag = Toy(1);
  lag.cost_method = CostMethod::kLagrangian;
  lag.penalty_lr = 2.0;
  const double lag_cost = TrainCost(lag);
  PpoConfig pid = Toy(1);
  pid.cost_method = CostMethod::kLagrangian;
  pid.pid_lagrangian = true;
  pid.pid_kp = 20.0;
  pid.pid_ki = 20.0;
  const double pid_cost = TrainCost(pid);
  PpoConfig cpo = Toy(1);
  cpo.cost_method = CostMethod::kCpo;
  const double cpo_cost = TrainCost(cpo);
  PpoConfig car = Toy(1);
  car.replace_catastrophe_reward = true;
  const double car_cost = TrainCost(car);
  INFO("ppo-lag " << lag_cost << ", pid " << pid_cost << ", cpo " << cpo_cost << ", ppo-car "
                  << car_cost);
  CHECK_LEARNED(lag_cost < 0.5 * ppo);
  CHECK_LEARNED(pid_cost < 0.5 * ppo);
  CHECK_LEARNED(cpo_cost < 0.5 * ppo);
  CHECK_LEARNED(car_cost < 0.5 * ppo);
}

TEST_CASE("Shielded PPO on the toy: the learned shield blocks the unsafe action it learned",
          "[learning]") {
  LearnedShield shield(2, 2, {.batch_size = 128, .update_every = 200, .update_steps = 20});
  const double cost = TrainCost(Toy(2), &shield);
  INFO("shield-ppo cost " << cost << " after " << shield.updates() << " updates");
  CHECK(shield.updates() > rbs::test::Scaled(10));
  double s[2];
  const double mid[] = {0.5, 1.0};
  shield.Safety(mid, s);
  CHECK_LEARNED(s[1] < 0.5);
  CHECK_LEARNED(s[0] > 0.5);
  CHECK_LEARNED(shield.Forbidden(mid) == 0b10u);
  CHECK_LEARNED(cost < 0.2);
  // The tabular shield learns the crash states of this discrete toy exactly.
  TabularShield table;
  const double tab_cost = TrainCost(Toy(2), &table);
  INFO("tabular cost " << tab_cost << ", hits " << table.stats().hits);
  CHECK(table.stats().hits > 0);
  CHECK_LEARNED(tab_cost < 0.2);
}
