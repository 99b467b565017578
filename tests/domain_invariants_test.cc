// The domain invariants of the highway schema hold on real observations: 100,000 simulated
// observations of every task (random valid actions, episodes reset on termination) pass
// rulebase::CheckObservation, and the schema file declares exactly the simulator's invariants.
// An invariant the simulator does not guarantee would make the verifier reason about too few
// states; this test is what keeps them true.
#include <catch2/catch.hpp>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "rulebase/invariants.h"
#include "rulebase/schema_json.h"
#include "sim/observation.h"
#include "sim/world.h"
#include "tests/test_scale.h"

namespace {

const rbs::rulebase::Schema& Highway() {
  static const rbs::rulebase::Schema schema = [] {
    std::string error;
    auto s = rbs::rulebase::LoadSchemaFile(RBS_SOURCE_DIR "/examples/schemas/highway.json", &error);
    if (!s) FAIL(error);
    return *s;
  }();
  return schema;
}

}  // namespace

TEST_CASE("the schema file declares the simulator's invariants") {
  const auto& sim = rbs::sim::ObservationInvariants();
  const auto& file = Highway().invariants();
  REQUIRE(sim.size() == file.size());
  for (std::size_t i = 0; i < sim.size(); ++i) {
    INFO("invariant " << i);
    CHECK(sim[i].kind == rbs::rulebase::InvariantKindName(file[i].kind));
    CHECK(sim[i].row == file[i].row);
    CHECK(sim[i].fields == file[i].fields);
    CHECK(sim[i].features == file[i].features);
    CHECK(sim[i].tolerance == file[i].tolerance);
    CHECK(sim[i].radius == file[i].radius);
  }
}

TEST_CASE("100,000 simulated observations of every task satisfy the domain invariants") {
  const int kSteps = rbs::test::Scaled(100'000);  // 10,000 in a sanitized build
  for (const char* task : {"highway", "merge", "ego_merge", "intersection", "two_way", "u_turn"}) {
    INFO("task " << task);
    auto world = rbs::sim::World::Create(task, std::nullopt);
    REQUIRE(world);
    std::mt19937_64 rng(11);
    std::vector<double> obs(static_cast<std::size_t>(rbs::sim::kObservationSize));
    std::uint64_t seed = 1;
    world->Reset(seed);
    int violations = 0;
    std::string first;
    for (int step = 0; step < kSteps; ++step) {
      world->Observation(obs);
      if (auto why = rbs::rulebase::CheckObservation(Highway(), obs)) {
        if (violations++ == 0) first = "step " + std::to_string(step) + ": " + *why;
      }
      // A random valid action (the ValidActions mask always holds at least one).
      const std::uint32_t valid = world->ValidActions();
      int a = 0;
      do {
        a = static_cast<int>(rng() % rbs::sim::kActionCount);
      } while (!(valid & (1u << a)));
      const auto r = world->Step(static_cast<rbs::sim::Action>(a));
      if (r.terminated || r.truncated) world->Reset(++seed);
    }
    INFO(first);
    CHECK(violations == 0);
  }
}
