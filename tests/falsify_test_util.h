#pragma once
// Helpers of the falsification tests: a hand-built policy with a known behaviour.
#include <catch2/catch.hpp>

#include <filesystem>
#include <string>

#include "rl/policy.h"
#include "sim/action.h"
#include "sim/world.h"

namespace rbs::test {

inline std::string TempPath(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(RBS_TEST_TMP) / "falsify";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

// A highway policy that prefers `action` in every observation, then `second` (when >= 0), then
// the rest in index order (the last layer's weights zero, its biases 5, 3, 0), saved to a temp
// file.
inline std::string FixedPolicy(int action, const std::string& name, int second = -1) {
  rl::PolicySpec spec;
  spec.observation_size = sim::kObservationSize;
  spec.action_count = sim::kActionCount;
  rl::ActorCritic policy(spec);
  rl::Rng rng(7);
  policy.Init(rng);
  Eigen::VectorXd& p = policy.actor().Parameters();
  const Eigen::Index n = p.size(), last_hidden = spec.hidden.back();
  p.segment(n - spec.action_count - spec.action_count * last_hidden,
            spec.action_count * last_hidden)
      .setZero();
  for (int a = 0; a < spec.action_count; ++a) {
    p[n - spec.action_count + a] = a == action ? 5 : a == second ? 3 : 0;
  }
  const std::string path = TempPath(name);
  REQUIRE(rl::SavePolicy(policy, path, "test policy") == "");
  return path;
}

}  // namespace rbs::test
