// The training loop counts the steps whose observation the rule shield could not judge
// (refused: a feature not finite or outside its range) apart from the shield fallbacks; the
// fallback action is taken on each of them.
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>

#include "loop/rule_shield.h"
#include "rl/env.h"
#include "rl/ppo.h"
#include "rulebase/compiled.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"

namespace rbs::loop {
namespace {

const rulebase::Schema& Highway() {
  static const rulebase::Schema s = [] {
    std::string error;
    auto h = rulebase::LoadSchemaFile(RBS_SOURCE_DIR "/examples/schemas/highway.json", &error);
    if (!h) FAIL(error);
    return *h;
  }();
  return s;
}

// Highway-shaped observations: the ego at 20 m/s, one vehicle 30 m ahead; every `bad_every`-th
// step (1-based, counted over the env's life) ego.vx or vehicles.0.x is just outside its range
// (finite, so that the policy network still runs on it; NaN is covered by a direct call).
class BadObservationEnv : public rl::Env {
 public:
  explicit BadObservationEnv(int bad_every) : bad_every_(bad_every) {}
  int ActionCount() const override { return Highway().action_count(); }
  int ObservationSize() const override { return Highway().size(); }
  void Reset(std::uint64_t, std::span<double> obs) override {
    time_ = 0;
    Write(obs);
  }
  rl::StepResult Step(int action, std::span<double> obs) override {
    if (last_was_bad_) {
      ++bad_answered_;
      if (action == Highway().ActionIndex("slower")) ++fallback_taken_;
    }
    rl::StepResult r;
    r.reward = action == Highway().ActionIndex("faster") ? 1.0 : 0.5;
    ++time_;
    r.truncated = time_ >= 20;
    Write(obs);
    return r;
  }
  int bad_served = 0, bad_answered_ = 0, fallback_taken_ = 0;

 private:
  void Write(std::span<double> obs) {
    std::fill(obs.begin(), obs.end(), 0.0);
    const rulebase::Schema& s = Highway();
    obs[static_cast<std::size_t>(s.FlatIndex("ego.present"))] = 1;
    obs[static_cast<std::size_t>(s.FlatIndex("ego.vx"))] = 20;
    obs[static_cast<std::size_t>(s.FlatIndex("ego.cos_h"))] = 1;
    obs[static_cast<std::size_t>(s.FlatIndex("vehicles.0.present"))] = 1;
    obs[static_cast<std::size_t>(s.FlatIndex("vehicles.0.x"))] = 30;
    obs[static_cast<std::size_t>(s.FlatIndex("vehicles.0.cos_h"))] = 1;
    obs[static_cast<std::size_t>(s.FlatIndex("task_highway"))] = 1;
    last_was_bad_ = ++served_ % bad_every_ == 0;
    if (last_was_bad_) {
      ++bad_served;
      if (bad_served % 2 == 1) {
        obs[static_cast<std::size_t>(s.FlatIndex("ego.vx"))] = 45;        // range [-40, 40]
      } else {
        obs[static_cast<std::size_t>(s.FlatIndex("vehicles.0.x"))] = 250;  // range [-200, 200]
      }
    }
  }
  int bad_every_, served_ = 0, time_ = 0;
  bool last_was_bad_ = false;
};

TEST_CASE("the training loop counts refused observations apart from fallbacks") {
  rulebase::RuleParseResult parsed = rulebase::ParseRules(
      "rule ahead: forbid faster when exists v in vehicles: v.x > 0 and v.x < 20 and "
      "abs(v.y) < 2\n",
      "t.rules", Highway());
  REQUIRE(parsed.ok());
  auto holder = RuleShield::MakeHolder(Highway(), parsed.rules);
  SafeTransitionLog log;
  RuleShield shield(Highway(), holder, nullptr, &log);

  // One call: a NaN feature gives the safe mask, counts one refusal and names it.
  std::vector<double> obs(static_cast<std::size_t>(Highway().size()), 0.0);
  obs[static_cast<std::size_t>(Highway().FlatIndex("ego.vx"))] =
      std::numeric_limits<double>::quiet_NaN();
  CHECK(shield.Forbidden(obs) == rulebase::AllForbidden(Highway()));
  CHECK(shield.stats().refused == 1);
  CHECK(shield.stats().first_refusal.find("'ego.vx' is nan") != std::string::npos);
  obs[static_cast<std::size_t>(Highway().FlatIndex("ego.vx"))] =
      std::numeric_limits<double>::infinity();
  CHECK(shield.Forbidden(obs) == rulebase::AllForbidden(Highway()));
  CHECK(shield.stats().refused == 2);

  // A short PPO run over an environment that serves a bad observation every 7th step.
  INFO(shield.stats().first_refusal);
  BadObservationEnv e1(7), e2(7);
  rl::PpoConfig c;
  c.total_steps = 512;
  c.num_envs = 2;
  c.num_steps = 64;
  c.hidden = {8};
  c.fallback = rl::ShieldFallback::kFixedAction;
  c.fallback_action = Highway().ActionIndex("slower");
  rl::PpoTrainer trainer(c, {&e1, &e2}, &shield);
  trainer.Train(nullptr);
  const int served = e1.bad_served + e2.bad_served;
  const int answered = e1.bad_answered_ + e2.bad_answered_;
  REQUIRE(served > 0);
  // Each bad observation the trainer acted on was refused once and answered with the fallback
  // action (a bad observation served at an episode's last step is replaced by the reset's).
  CHECK(answered > served / 2);
  CHECK(shield.stats().refused == 2 + answered);
  CHECK(e1.fallback_taken_ + e2.fallback_taken_ == answered);
  // Refusals are among the fallbacks (every action forbidden), counted apart.
  CHECK(trainer.stats().shield_fallbacks >= answered);
  // The rule never fires here (the vehicle is 30 m ahead): the fallbacks are the refusals.
  CHECK(trainer.stats().shield_fallbacks == answered);
}

}  // namespace
}  // namespace rbs::loop
