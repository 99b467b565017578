// Distributions, GAE, CartPole dynamics, configs.
#include <catch2/catch.hpp>
#include <cmath>
#include <set>

#include "rl/cartpole.h"
#include "rl/categorical.h"
#include "rl/ppo_config.h"
#include "rl/ppo_loss.h"
#include "rl/random.h"
#include "rl/rollout.h"

using namespace rbs::rl;

TEST_CASE("Own distributions are deterministic and in range") {
  Rng a(42), b(42);
  for (int i = 0; i < 1000; ++i) {
    const double u = Uniform01(a);
    CHECK(u == Uniform01(b));
    CHECK((u >= 0.0 && u < 1.0));
  }
  Rng r(3);
  std::vector<int> counts(5, 0);
  for (int i = 0; i < 50000; ++i) ++counts[UniformInt(r, 5)];
  for (int c : counts) CHECK(std::abs(c - 10000) < 500);
  double mean = 0, sq = 0;
  for (int i = 0; i < 20000; ++i) {
    const double z = StandardNormal(r);
    mean += z / 20000;
    sq += z * z / 20000;
  }
  CHECK(std::abs(mean) < 0.03);
  CHECK(std::abs(sq - 1.0) < 0.05);
  CHECK(MixSeed(1, 0) != MixSeed(1, 1));
  CHECK(MixSeed(1, 0) != MixSeed(2, 0));
}

TEST_CASE("Masked log-softmax renormalizes over the allowed actions (paper eq. 1)") {
  const std::vector<double> logits = {1.0, 2.0, 3.0};
  std::vector<double> lp(3);
  MaskedLogSoftmax(logits, 0b101, lp);
  const double z = std::exp(1.0) + std::exp(3.0);
  CHECK(lp[0] == Approx(1.0 - std::log(z)));
  CHECK(lp[2] == Approx(3.0 - std::log(z)));
  CHECK(std::exp(lp[1]) == 0.0);
  const double p0 = std::exp(lp[0]), p2 = std::exp(lp[2]);
  CHECK(MaskedEntropy(lp, 0b101) == Approx(-p0 * std::log(p0) - p2 * std::log(p2)));
  CHECK_THROWS(MaskedLogSoftmax(logits, 0, lp));
  // A masked action is never drawn.
  Rng rng(1);
  std::vector<double> probs(3);
  for (int a = 0; a < 3; ++a) probs[a] = std::exp(lp[a]);
  for (int i = 0; i < 20000; ++i) CHECK(SampleIndex(probs, rng) != 1);
}

TEST_CASE("GAE matches a hand-computed case with an episode end in the middle") {
  // One env, three steps; the episode ends after step 1; V after the rollout = 4.
  RolloutBuffer b(1, 3, 1);
  b.rewards = {1.0, 2.0, 3.0};
  b.values = {0.5, 1.0, 1.5};
  b.dones = {0, 1, 0};
  const double g = 0.9, l = 0.8;
  ComputeGae({4.0}, g, l, &b);
  const double d2 = 3.0 + g * 4.0 - 1.5;  // 5.1
  const double d1 = 2.0 - 1.0;            // terminal: no bootstrap
  const double d0 = 1.0 + g * 1.0 - 0.5;  // 1.4
  const double a2 = d2, a1 = d1, a0 = d0 + g * l * a1;
  CHECK(b.advantages[2] == Approx(a2));
  CHECK(b.advantages[1] == Approx(a1));
  CHECK(b.advantages[0] == Approx(a0));
  CHECK(b.returns[0] == Approx(a0 + 0.5));
  CHECK(b.returns[2] == Approx(5.1 + 1.5));
}

TEST_CASE("GAE keeps vectorized environments apart") {
  RolloutBuffer b(1, 2, 2);  // index = t * 2 + e
  b.rewards = {1.0, 10.0, 1.0, 10.0};
  b.values = {0.0, 0.0, 0.0, 0.0};
  b.dones = {0, 0, 0, 1};
  ComputeGae({0.0, 100.0}, 1.0, 1.0, &b);
  CHECK(b.advantages[b.Index(0, 0)] == Approx(2.0));
  CHECK(b.advantages[b.Index(0, 1)] == Approx(20.0));  // env 1 ended: 100 is not used
}

TEST_CASE("CartPole-v1 follows gymnasium's Euler step and limits") {
  CartPole env;
  std::vector<double> obs(4);
  env.Reset(7, obs);
  for (double v : obs) CHECK(std::abs(v) <= 0.05);
  std::vector<double> again(4);
  CartPole other;
  other.Reset(7, again);
  CHECK(obs == again);
  // From the initial state, one push right: hand-computed with the reference formulas.
  const auto s = env.state();
  const double ct = std::cos(s[2]), st = std::sin(s[2]);
  const double temp = (10.0 + 0.05 * s[3] * s[3] * st) / 1.1;
  const double th_acc = (9.8 * st - ct * temp) / (0.5 * (4.0 / 3.0 - 0.1 * ct * ct / 1.1));
  const double x_acc = temp - 0.05 * th_acc * ct / 1.1;
  const StepResult r = env.Step(1, obs);
  CHECK(obs[0] == Approx(s[0] + 0.02 * s[1]));
  CHECK(obs[1] == Approx(s[1] + 0.02 * x_acc));
  CHECK(obs[2] == Approx(s[2] + 0.02 * s[3]));
  CHECK(obs[3] == Approx(s[3] + 0.02 * th_acc));
  CHECK(r.reward == 1.0);
  CHECK_FALSE(r.terminated);
  // Pushing one way only falls over well before the time limit.
  int steps = 1;
  StepResult last = r;
  while (!last.terminated && !last.truncated) {
    last = env.Step(1, obs);
    ++steps;
  }
  CHECK(last.terminated);
  CHECK(steps < 100);
  CHECK_THROWS(env.Step(1, obs));
}

TEST_CASE("PpoConfig::Validate lists every problem") {
  PpoConfig c;
  CHECK(c.Validate().empty());
  c.num_envs = 0;
  c.gamma = 1.5;
  c.learning_rate = -1;
  const auto bad = c.Validate();
  CHECK(bad.size() == 3);
  PpoConfig d;
  d.num_minibatches = 3;  // 512 % 3 != 0
  REQUIRE(d.Validate().size() == 1);
  CHECK(d.Validate()[0] ==
        "num_minibatches: 3 does not divide the batch 512 (num_envs * num_steps)");
}

TEST_CASE("Config text round-trips and bad lines name the key and value") {
  PpoConfig c;
  c.gamma = 0.9;
  c.hidden = {32, 16};
  c.fallback = ShieldFallback::kFixedAction;
  PpoConfig d;
  CHECK(ApplyConfigText(ConfigToText(c), &d).empty());
  CHECK(ConfigToText(d) == ConfigToText(c));
  PpoConfig e;
  const auto bad = ApplyConfigText("gamma = 0.5\nnum_envs = many\nfoo = 1\n", &e);
  REQUIRE(bad.size() == 2);
  CHECK(bad[0] == "line 2: num_envs: cannot parse \"many\"");
  CHECK(bad[1] == "line 3: unknown key \"foo\"");
  CHECK(e.gamma == 0.99);  // unchanged on error
}

TEST_CASE("PPO loss gradients match central finite differences (masks, clipping, entropy)") {
  // A minibatch of 6 steps over 4 actions with mixed masks, one default-policy step, ratios
  // inside and outside the clip range, and clipped and unclipped value terms.
  const int na = 4, n = 6;
  RolloutBuffer b(1, n, 1);
  Rng rng(17);
  Eigen::MatrixXd logits(na, n), values(1, n);
  const std::uint32_t masks[n] = {0b1111, 0b0111, 0b1010, 0b1111, 0b0011, 0b1101};
  const int actions[n] = {0, 2, 3, 1, 1, 2};
  for (int k = 0; k < n; ++k) {
    for (int a = 0; a < na; ++a) logits(a, k) = StandardNormal(rng);
    values(0, k) = StandardNormal(rng);
    b.masks[k] = masks[k];
    b.actions[k] = actions[k];
    b.policy_sampled[k] = k == 4 ? 0 : 1;
    std::vector<double> lp(na);
    MaskedLogSoftmax(std::span<const double>(logits.col(k).data(), na), masks[k], lp);
    // Old log-probs away from the current ones so that some ratios leave [0.8, 1.2].
    b.log_probs[k] = lp[actions[k]] + (k % 2 ? 0.5 : -0.05);
    b.values[k] = values(0, k) + (k % 3 ? 0.6 : 0.05);
    b.advantages[k] = StandardNormal(rng);
    b.returns[k] = StandardNormal(rng);
  }
  PpoConfig c;
  c.ent_coef = 0.05;
  const std::vector<int> idx = {0, 1, 2, 3, 4, 5};
  Eigen::MatrixXd d_logits(na, n), d_values(1, n);
  PpoMinibatchGradients(c, b, idx, logits, values, &d_logits, &d_values);
  auto total = [&](const Eigen::MatrixXd& l, const Eigen::MatrixXd& v) {
    Eigen::MatrixXd dl(na, n), dv(1, n);
    return PpoMinibatchGradients(c, b, idx, l, v, &dl, &dv).Total(c);
  };
  const double h = 1e-6;
  for (int k = 0; k < n; ++k) {
    for (int a = 0; a < na; ++a) {
      Eigen::MatrixXd up = logits, down = logits;
      up(a, k) += h;
      down(a, k) -= h;
      const double numeric = (total(up, values) - total(down, values)) / (2 * h);
      INFO("logit " << a << " of step " << k);
      CHECK(d_logits(a, k) == Approx(numeric).margin(1e-7));
      if (!(masks[k] >> a & 1u) || k == 4) CHECK(d_logits(a, k) == 0.0);
    }
    Eigen::MatrixXd up = values, down = values;
    up(0, k) += h;
    down(0, k) -= h;
    const double numeric = (total(logits, up) - total(logits, down)) / (2 * h);
    INFO("value of step " << k);
    CHECK(d_values(0, k) == Approx(numeric).margin(1e-7));
  }
}
