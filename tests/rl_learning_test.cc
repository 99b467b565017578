// Short learning smoke tests (a few thousand steps, fixed seeds) and checkpoints.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <memory>

#include "rl/cartpole.h"
#include "rl/evaluate.h"
#include "rl/ppo.h"
#include "tests/rl_test_envs.h"
#include "tests/test_scale.h"

using namespace rbs::rl;

namespace {

struct Returns : TrainObserver {
  std::vector<EpisodeRecord> episodes;
  void OnEpisode(const EpisodeRecord& e) override { episodes.push_back(e); }
  double Mean(size_t from, size_t to) const {
    double s = 0;
    for (size_t i = from; i < to; ++i) s += episodes[i].episode_return;
    return s / static_cast<double>(to - from);
  }
};

// RL-Zoo-style fast CartPole settings (safe-rl.md section 2.4), small budget.
PpoConfig FastCartPole(std::uint64_t seed, std::int64_t steps) {
  PpoConfig c;
  c.seed = seed;
  c.total_steps = steps;
  c.num_envs = 8;
  c.num_steps = 32;
  c.num_minibatches = 1;
  c.update_epochs = 20;
  c.learning_rate = 1e-3;
  c.gamma = 0.98;
  c.gae_lambda = 0.8;
  c.ent_coef = 0.0;
  return c;
}

std::string TempPath(const std::string& name) {
  std::filesystem::create_directories(RBS_TEST_TMP);
  return std::string(RBS_TEST_TMP) + "/" + name;
}

}  // namespace

TEST_CASE("PPO learns CartPole in a few thousand steps", "[learning]") {
  std::vector<std::unique_ptr<CartPole>> owned;
  std::vector<Env*> envs;
  for (int i = 0; i < 8; ++i) {
    owned.push_back(std::make_unique<CartPole>());
    envs.push_back(owned.back().get());
  }
  PpoTrainer trainer(FastCartPole(1, 8 * 32 * rbs::test::Scaled(40, 8)), envs, nullptr);
  Returns log;
  trainer.Train(&log);
  REQUIRE(log.episodes.size() > 40);
  const double first = log.Mean(0, 20);
  const double last = log.Mean(log.episodes.size() - 20, log.episodes.size());
  INFO("first 20 episodes " << first << ", last 20 " << last);
  CHECK(first < 40);
  CHECK_LEARNED(last > 3 * first);
  CHECK_LEARNED(last > 100);
  // Greedy evaluation of the learned policy.
  CartPole eval_env;
  const EvalResult r = Evaluate(trainer.policy(), eval_env, nullptr, {.episodes = 5});
  CHECK_LEARNED(r.mean_return > 150);
}

TEST_CASE("A shielded agent never takes a forbidden action while it learns", "[learning]") {
  // CartPole with a shield that forbids pushing left when the pole leans right by > 0.05 rad.
  auto rule = [](std::span<const double> o) { return o[2] > 0.05 ? 0b01u : 0u; };
  rbs::rl::test::TestShield shield(rule);
  std::vector<std::unique_ptr<CartPole>> inner;
  std::vector<std::unique_ptr<rbs::rl::test::CheckedEnv>> checked;
  std::vector<Env*> envs;
  for (int i = 0; i < 8; ++i) {
    inner.push_back(std::make_unique<CartPole>());
    checked.push_back(std::make_unique<rbs::rl::test::CheckedEnv>(inner.back().get(), &shield));
    envs.push_back(checked.back().get());
  }
  PpoTrainer trainer(FastCartPole(2, 8 * 32 * rbs::test::Scaled(20, 4)), envs, &shield);
  Returns log;
  trainer.Train(&log);
  for (const auto& e : checked) CHECK(e->forbidden_taken == 0);
  CHECK(trainer.stats().shield_interventions > rbs::test::Scaled(100));
  CHECK(trainer.stats().forbidden_by_action[0] == trainer.stats().shield_interventions);
  CHECK_LEARNED(log.Mean(log.episodes.size() - 10, log.episodes.size()) > log.Mean(0, 10));
}

TEST_CASE("Checkpoints round-trip exactly and bad files are rejected with a reason") {
  std::vector<std::unique_ptr<CartPole>> owned;
  std::vector<Env*> envs;
  for (int i = 0; i < 2; ++i) {
    owned.push_back(std::make_unique<CartPole>());
    envs.push_back(owned.back().get());
  }
  PpoConfig c;
  c.num_envs = 2;
  c.num_steps = 64;
  c.total_steps = 256;
  c.normalize_observations = true;
  PpoTrainer trainer(c, envs, nullptr);
  trainer.Train();
  const std::string path = TempPath("policy.bin");
  REQUIRE(SavePolicy(trainer.policy(), path, "ppo cartpole seed 1") == "");
  std::unique_ptr<ActorCritic> loaded;
  std::string note;
  REQUIRE(LoadPolicy(path, &loaded, &note) == "");
  CHECK(note == "ppo cartpole seed 1");
  CHECK(loaded->actor().Parameters() == trainer.policy().actor().Parameters());
  CHECK(loaded->critic().Parameters() == trainer.policy().critic().Parameters());
  CHECK(loaded->normalizer().mean() == trainer.policy().normalizer().mean());
  CartPole a, b;
  const EvalResult ra = Evaluate(trainer.policy(), a, nullptr, {.episodes = 3});
  const EvalResult rb = Evaluate(*loaded, b, nullptr, {.episodes = 3});
  CHECK(ra.mean_return == rb.mean_return);

  std::string bytes;
  {
    std::ifstream f(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  auto write = [&](const std::string& name, const std::string& content) {
    const std::string p = TempPath(name);
    std::ofstream(p, std::ios::binary) << content;
    return p;
  };
  std::unique_ptr<ActorCritic> none;
  std::string flipped = bytes;
  flipped[flipped.size() - 3] ^= 0x10;
  CHECK_THAT(LoadPolicy(write("flipped.bin", flipped), &none), Catch::Contains("checksum"));
  CHECK_THAT(LoadPolicy(write("short.bin", bytes.substr(0, bytes.size() - 8)), &none),
             Catch::Contains("truncated"));
  CHECK_THAT(LoadPolicy(write("junk.bin", "hello\n"), &none),
             Catch::Contains("not an rbs policy checkpoint"));
  std::string wrong = bytes;
  wrong.replace(wrong.find("action_count 2"), 14, "action_count 0");
  CHECK_THAT(LoadPolicy(write("wrong.bin", wrong), &none),
             Catch::Contains("action_count 0 is not in [1, 32]"));
  CHECK_THAT(LoadPolicy(TempPath("missing.bin"), &none), Catch::Contains("cannot open"));
  CHECK(none == nullptr);
}
