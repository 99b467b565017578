// What the agent does when its shield forbids every valid action (rl/fallback.h): each
// ShieldFallback mode against a shield with declared deadlock semantics.
#include <catch2/catch.hpp>

#include "rl/fallback.h"
#include "rl/ppo_config.h"

using namespace rbs::rl;

namespace {

// Forbids everything; declares `choice` and names `least` as the least violated action.
class DeclaringShield : public Shield {
 public:
  DeclaringShield(std::uint32_t choice, int least) : choice_(choice), least_(least) {}
  std::uint32_t Forbidden(std::span<const double>) override { return ~0u; }
  std::uint32_t DeadlockChoice(std::span<const double>, std::uint32_t valid) override {
    return choice_ & valid;
  }
  int LeastViolated(std::span<const double>, std::uint32_t among, int prefer) override {
    asked_among = among;
    asked_prefer = prefer;
    return least_;
  }
  std::uint32_t asked_among = 0;
  int asked_prefer = -2;

 private:
  std::uint32_t choice_;
  int least_;
};

}  // namespace

TEST_CASE("the fallback modes on a shield that declares its deadlock semantics") {
  const std::vector<double> obs(4, 0.0);
  const std::uint32_t valid = 0b11111;
  DeclaringShield shield(0b10110, 2);  // declares idle (1), lane_right (2), slower (4)

  const FallbackChoice fixed = ResolveFallback(ShieldFallback::kFixedAction, 4, valid, &shield, obs);
  CHECK(fixed.action == 4);
  CHECK_FALSE(fixed.declared);

  const FallbackChoice declared = ResolveFallback(ShieldFallback::kDeclared, 4, valid, &shield, obs);
  CHECK(declared.declared);
  CHECK(declared.allowed == 0b10110);
  CHECK(declared.action == 4);  // the brake is among the declared actions

  const FallbackChoice least =
      ResolveFallback(ShieldFallback::kLeastViolated, 4, valid, &shield, obs);
  CHECK(least.declared);
  CHECK(least.action == 2);
  CHECK(shield.asked_among == 0b10110);  // asked among the declared actions only
  CHECK(shield.asked_prefer == 4);       // ties go to the brake

  // A least-violated answer outside the declared actions is ignored: declared's choice acts.
  DeclaringShield wrong(0b10110, 0);
  CHECK(ResolveFallback(ShieldFallback::kLeastViolated, 4, valid, &wrong, obs).action == 4);
  // A shield that cannot say (-1): declared's choice.
  DeclaringShield mute(0b00110, -1);
  const FallbackChoice m = ResolveFallback(ShieldFallback::kLeastViolated, 4, valid, &mute, obs);
  CHECK(m.allowed == 0b00110);
  CHECK(m.policy_sampled);  // brake not among them: the policy over idle and lane_right
  // No shield: the fixed action.
  CHECK(ResolveFallback(ShieldFallback::kLeastViolated, 4, valid, nullptr, obs).action == 4);
}

TEST_CASE("least_violated is a fallback name of the config") {
  CHECK(ParseFallback("least_violated") == ShieldFallback::kLeastViolated);
  CHECK(std::string(FallbackName(ShieldFallback::kLeastViolated)) == "least_violated");
  CHECK_FALSE(ParseFallback("least-violated").has_value());
}
