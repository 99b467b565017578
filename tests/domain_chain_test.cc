// The compiled shield against the exact stratified evaluation on simulated observations, with
// chained rules: the expert library plus examples/rules/highway_chained.rules (whose rules
// test forbidden(lane_left) and forbidden(lane_right), decided by the library's rules). 100,000
// observations over the six tasks (random valid actions): the compiled shield never forbids
// less than the exact semantics, and the chained rules do fire.
#include <catch2/catch.hpp>

#include <random>
#include <string>
#include <vector>

#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"
#include "sim/observation.h"
#include "sim/world.h"
#include "tests/test_scale.h"

namespace {

using namespace rbs;

std::vector<rulebase::Rule> Load(const rulebase::Schema& schema, const std::string& rel) {
  std::string error;
  const auto text = rulebase::ReadTextFile(std::string(RBS_SOURCE_DIR) + "/" + rel, &error);
  if (!text) FAIL(error);
  rulebase::RuleParseResult r = rulebase::ParseRules(*text, rel, schema);
  if (!r.ok()) FAIL(r.ErrorText());
  return r.rules;
}

}  // namespace

TEST_CASE("chained library rules: compiled vs exact on 100,000 simulated observations") {
  std::string error;
  const auto schema =
      rulebase::LoadSchemaFile(RBS_SOURCE_DIR "/examples/schemas/highway.json", &error);
  REQUIRE(schema);
  std::vector<rulebase::Rule> rules = Load(*schema, "examples/rules/highway.rules");
  const std::size_t library = rules.size();
  for (rulebase::Rule& r : Load(*schema, "examples/rules/highway_chained.rules")) {
    REQUIRE(r.tests != 0);
    rules.push_back(std::move(r));
  }
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(*schema, rules));
  const int per_task = rbs::test::Scaled(100'000) / 6;
  long chained_fired = 0, extra = 0, exact_forbids = 0;
  for (const char* task : {"highway", "merge", "ego_merge", "intersection", "two_way", "u_turn"}) {
    INFO("task " << task);
    auto world = sim::World::Create(task, std::nullopt);
    REQUIRE(world);
    std::mt19937_64 rng(23);
    std::vector<double> obs(static_cast<std::size_t>(sim::kObservationSize));
    std::uint64_t seed = 100;
    world->Reset(seed);
    std::vector<int> fired;
    for (int step = 0; step < per_task; ++step) {
      world->Observation(obs);
      fired.clear();
      const std::uint32_t exact = rulebase::ExactForbidden(rules, *schema, obs, &fired);
      const rulebase::ShieldResult fast = eval.Evaluate(obs, true);
      REQUIRE(fast.bad_input.valid());
      if ((fast.forbidden & exact) != exact) {
        FAIL("step " << step << ": exact forbids " << exact << ", compiled " << fast.forbidden);
      }
      extra += __builtin_popcount(fast.forbidden & ~exact);
      exact_forbids += __builtin_popcount(exact);
      for (int i : fired) chained_fired += static_cast<std::size_t>(i) >= library;
      const std::uint32_t valid = world->ValidActions();
      int a = 0;
      do {
        a = static_cast<int>(rng() % sim::kActionCount);
      } while (!(valid & (1u << a)));
      const auto r = world->Step(static_cast<sim::Action>(a));
      if (r.terminated || r.truncated) world->Reset(++seed);
    }
  }
  CHECK(chained_fired > 0);
  CHECK(extra * 100 <= exact_forbids);
  WARN(exact_forbids << " exact forbids, " << extra << " extra within margins, "
                     << chained_fired << " chained-rule firings");
}
