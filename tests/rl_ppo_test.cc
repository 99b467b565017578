// The PPO core: masks (MaskablePPO semantics), shield hooks, fallbacks, determinism.
#include <catch2/catch.hpp>
#include <cmath>
#include <memory>

#include "rl/cartpole.h"
#include "rl/categorical.h"
#include "rl/ppo.h"
#include "tests/rl_test_envs.h"

using namespace rbs::rl;
using rbs::rl::test::LineEnv;
using rbs::rl::test::TestShield;

namespace {

PpoConfig SmallConfig(std::uint64_t seed) {
  PpoConfig c;
  c.seed = seed;
  c.num_envs = 2;
  c.num_steps = 32;
  c.num_minibatches = 2;
  c.total_steps = 64 * 10;
  return c;
}

template <typename E>
std::vector<std::unique_ptr<E>> MakeEnvs(int n) {
  std::vector<std::unique_ptr<E>> v;
  for (int i = 0; i < n; ++i) v.push_back(std::make_unique<E>());
  return v;
}

template <typename E>
std::vector<Env*> Raw(const std::vector<std::unique_ptr<E>>& v) {
  std::vector<Env*> out;
  for (const auto& e : v) out.push_back(e.get());
  return out;
}

// Log-probabilities of the stored actions under the stored masks with the current policy.
std::vector<double> Recompute(const PpoTrainer& t) {
  const RolloutBuffer& b = t.buffer();
  Eigen::MatrixXd logits;
  t.policy().actor().Forward(b.observations, &logits);
  std::vector<double> out(b.Size());
  const int na = t.policy().spec().action_count;
  std::vector<double> lp(na);
  for (int i = 0; i < b.Size(); ++i) {
    MaskedLogSoftmax(std::span<const double>(logits.col(i).data(), na), b.masks[i], lp);
    out[i] = lp[b.actions[i]];
  }
  return out;
}

}  // namespace

TEST_CASE("Task-invalid and shield-forbidden actions are never sampled") {
  auto envs = MakeEnvs<LineEnv>(2);
  TestShield shield([](std::span<const double> o) { return o[1] < 0.5 ? 0b0001u : 0b0010u; });
  PpoTrainer trainer(SmallConfig(3), Raw(envs), &shield);
  trainer.Train();
  for (const auto& e : envs) CHECK(e->invalid_taken == 0);
  const RolloutBuffer& b = trainer.buffer();
  for (int i = 0; i < b.Size(); ++i) {
    CHECK((b.masks[i] >> b.actions[i] & 1u) == 1u);
    const double time = b.observations(1, i);
    CHECK((b.masks[i] & (time < 0.5 ? 0b0001u : 0b0010u)) == 0u);
  }
  CHECK(trainer.stats().shield_interventions > 0);
  CHECK(trainer.stats().forbidden_by_action[0] > 0);
  CHECK(trainer.stats().forbidden_by_action[1] > 0);
  CHECK(trainer.stats().forbidden_by_action[2] == 0);
}

TEST_CASE("Old log-probs are those of the stored masks when the shield changes mid-rollout") {
  auto envs = MakeEnvs<LineEnv>(2);
  TestShield shield([](std::span<const double>) { return 0b0001u; });
  shield.switch_at_refresh = 16;  // halfway through the 32-step rollout
  shield.next_rule = [](std::span<const double>) { return 0b0110u; };
  PpoTrainer trainer(SmallConfig(4), Raw(envs), &shield);
  trainer.Collect(nullptr);
  const RolloutBuffer& b = trainer.buffer();
  const std::vector<double> again = Recompute(trainer);
  bool early_mask = false, late_mask = false;
  for (int i = 0; i < b.Size(); ++i) {
    CHECK(again[i] == Approx(b.log_probs[i]).margin(1e-12));
    early_mask |= (b.masks[i] & 0b0001u) == 0 && (b.masks[i] & 0b0110u) == 0b0110u;
    late_mask |= (b.masks[i] & 0b0110u) == 0;
  }
  CHECK(early_mask);
  CHECK(late_mask);
  // The first minibatch of the update starts at ratio 1: with the stored masks the policy
  // loss is bounded by the (normalized) advantages and the KL stays tiny after one update.
  trainer.Update();
  CHECK(trainer.stats().approx_kl < 0.05);
}

TEST_CASE("A mistake is reported once with a replayable trajectory, then never repeated") {
  auto envs = MakeEnvs<LineEnv>(2);
  TestShield shield;
  shield.learn_from_incidents = true;
  PpoConfig c = SmallConfig(5);
  c.total_steps = 64 * 20;
  PpoTrainer trainer(c, Raw(envs), &shield);
  trainer.Train();
  // Both envs may crash in the same step before the rule is swapped in at Refresh.
  REQUIRE(shield.incidents.size() >= 1);
  CHECK(shield.incidents.size() <= 2);
  CHECK(trainer.stats().catastrophes == static_cast<std::int64_t>(shield.incidents.size()));
  CHECK(trainer.stats().rules_taken == static_cast<int>(shield.incidents.size()));
  CHECK(shield.ActiveRuleCount() == 1);
  CHECK(shield.trajectory_lengths_ok);
  CHECK(shield.catastrophic_episodes == static_cast<int>(shield.incidents.size()));
  CHECK(shield.episodes_ended == trainer.stats().episodes);
  const Incident& inc = shield.incidents[0];
  CHECK(inc.task == 3);
  REQUIRE(inc.actions.size() == inc.observations.size());
  CHECK(inc.actions.back() == 2);
  // Replay from the seed: same observations, and the last action crashes.
  LineEnv replay;
  std::vector<double> obs(2);
  replay.Reset(inc.episode_seed, obs);
  StepResult r;
  for (size_t k = 0; k < inc.actions.size(); ++k) {
    CHECK(obs == inc.observations[k]);
    r = replay.Step(inc.actions[k], obs);
  }
  CHECK(r.cost == 1.0);
}

TEST_CASE("Fallbacks when the shield forbids every valid action") {
  auto all = [](std::span<const double>) { return 0b1111u; };
  SECTION("uniform among valid: the actor is not trained on those steps") {
    auto envs = MakeEnvs<LineEnv>(2);
    TestShield shield(all);
    PpoTrainer trainer(SmallConfig(6), Raw(envs), &shield);
    trainer.Collect(nullptr);
    const RolloutBuffer& b = trainer.buffer();
    std::vector<int> seen(4, 0);
    for (int i = 0; i < b.Size(); ++i) {
      CHECK(b.policy_sampled[i] == 0);
      ++seen[b.actions[i]];
    }
    CHECK(seen[0] > 0);
    CHECK(seen[1] > 0);
    CHECK(trainer.stats().shield_fallbacks == b.Size());
    for (const auto& e : envs) CHECK(e->invalid_taken == 0);
  }
  SECTION("fixed action") {
    auto envs = MakeEnvs<LineEnv>(2);
    TestShield shield(all);
    PpoConfig c = SmallConfig(6);
    c.fallback = ShieldFallback::kFixedAction;
    c.fallback_action = 0;
    PpoTrainer trainer(c, Raw(envs), &shield);
    trainer.Collect(nullptr);
    for (int a : trainer.buffer().actions) CHECK(a == 0);
  }
  SECTION("policy over valid actions (the authors' code)") {
    auto envs = MakeEnvs<LineEnv>(2);
    TestShield shield(all);
    PpoConfig c = SmallConfig(6);
    c.fallback = ShieldFallback::kPolicyValid;
    PpoTrainer trainer(c, Raw(envs), &shield);
    trainer.Collect(nullptr);
    for (auto s : trainer.buffer().policy_sampled) CHECK(s == 1);
  }
}

TEST_CASE("Training is deterministic for a seed") {
  auto run = [](std::uint64_t seed) {
    auto envs = MakeEnvs<CartPole>(2);
    PpoConfig c = SmallConfig(seed);
    PpoTrainer trainer(c, Raw(envs), nullptr);
    std::vector<double> returns;
    struct Obs : TrainObserver {
      std::vector<double>* r;
      void OnEpisode(const EpisodeRecord& e) override { r->push_back(e.episode_return); }
    } obs;
    obs.r = &returns;
    trainer.Train(&obs);
    return std::make_pair(trainer.policy().actor().Parameters(), returns);
  };
  const auto a = run(11), b = run(11), c = run(12);
  CHECK(a.first == b.first);
  CHECK(a.second == b.second);
  CHECK(a.first != c.first);
}

TEST_CASE("The trainer rejects an invalid config and mismatched envs") {
  auto envs = MakeEnvs<CartPole>(2);
  PpoConfig c = SmallConfig(1);
  c.num_minibatches = 5;
  CHECK_THROWS_WITH(PpoTrainer(c, Raw(envs), nullptr),
                    Catch::Contains("num_minibatches: 5 does not divide the batch 64"));
  PpoConfig d = SmallConfig(1);
  d.num_envs = 3;
  CHECK_THROWS_WITH(PpoTrainer(d, Raw(envs), nullptr), Catch::Contains("got 2 envs"));
}
