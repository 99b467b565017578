// The compiled shield: differential test against the exact reference evaluation, margins,
// fired rules, batches, and the atomic swap of rule sets while agents keep stepping.
#include <catch2/catch.hpp>

#include <atomic>
#include <random>
#include <thread>

#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "rulebase/rule_gen.h"
#include "tests/rulebase_test_util.h"
#include "tests/test_scale.h"

using namespace rbs::rulebase;
using rbs::test::HighwaySchema;
using rbs::test::MustParse;
using rbs::test::Scaled;
using rbs::test::ToySchema;

namespace {

struct DiffStats {
  long observations = 0, exact_fired = 0, extra = 0;
};

// Over `n` random observations: the compiled shield fires every rule the exact semantics
// fires (never forbids less), its masks agree with its fired lists, and Forbidden() and the
// batch agree with Evaluate().
DiffStats Differential(const Schema& schema, const std::vector<Rule>& rules, int n,
                       std::uint64_t seed) {
  DiffStats st;
  ShieldEvaluator eval(CompiledShield::Compile(schema, rules));
  std::mt19937_64 rng(seed);
  std::vector<int> exact;
  std::vector<double> batch;
  std::vector<std::uint32_t> batch_masks;
  const int batch_size = 16;
  for (int i = 0; i < n; ++i) {
    const std::vector<double> obs = RandomObservation(schema, rng);
    exact.clear();
    const std::uint32_t exact_mask = ExactForbidden(rules, schema, obs, &exact);
    const ShieldResult all = eval.Evaluate(obs, true);
    const std::uint32_t fast = eval.Forbidden(obs);
    // Superset: each exactly-firing rule fires compiled.
    std::size_t j = 0;
    for (int r : exact) {
      while (j < all.fired.size() && all.fired[j] < r) ++j;
      if (j == all.fired.size() || all.fired[j] != r) {
        FAIL("rule " << rules[static_cast<std::size_t>(r)].name << " fires exactly but not "
             "compiled on observation " << i);
      }
    }
    REQUIRE((all.forbidden & exact_mask) == exact_mask);
    REQUIRE(fast == all.forbidden);
    st.extra += static_cast<long>(all.fired.size() - exact.size());
    st.exact_fired += static_cast<long>(exact.size());
    ++st.observations;
    batch.insert(batch.end(), obs.begin(), obs.end());
    batch_masks.push_back(fast);
    if (static_cast<int>(batch_masks.size()) == batch_size) {
      std::vector<std::uint32_t> out(batch_size);
      eval.ForbiddenBatch(batch, batch_size, out);
      REQUIRE(out == batch_masks);
      batch.clear();
      batch_masks.clear();
    }
  }
  return st;
}

std::vector<Rule> LibraryRules() {
  return MustParse(rbs::test::ReadSource("examples/rules/highway.rules"), HighwaySchema());
}

}  // namespace

TEST_CASE("differential: expert library, 100000 random observations") {
  // 10,000 observations in a sanitized build (tests/test_scale.h), and the counts with them.
  const DiffStats st = Differential(HighwaySchema(), LibraryRules(), Scaled(100000), 11);
  // The library fires on a good share of random scenes, and extra forbids (within a margin of
  // a boundary: 30% of the values are multiples of 1/4, so exact ties are common) are rare.
  CHECK(st.exact_fired > Scaled(20000));
  CHECK(st.extra * 100 < st.exact_fired);
  WARN("library: " << st.exact_fired << " exact firings, " << st.extra << " extra");
}

TEST_CASE("differential: 40 generated rules, 100000 random observations, pairs included") {
  RuleGenOptions opt;
  opt.rules = 40;
  opt.seed = 5;
  opt.pair_fraction = 0.1;
  const auto rules = MustParse(GenerateRuleText(HighwaySchema(), opt), HighwaySchema());
  REQUIRE(CompiledShield::Compile(HighwaySchema(), rules)->slow_rule_count() > 0);
  const DiffStats st = Differential(HighwaySchema(), rules, Scaled(100000), 12);
  CHECK(st.exact_fired > Scaled(10000));
  CHECK(st.extra * 100 < st.exact_fired);
  WARN("generated: " << st.exact_fired << " exact firings, " << st.extra << " extra");
}

TEST_CASE("differential: 1000 generated rules, toy schema and highway") {
  RuleGenOptions opt;
  opt.rules = 1000;
  opt.seed = 7;
  opt.pair_fraction = 0.02;
  for (const Schema* s : {&ToySchema(), &HighwaySchema()}) {
    const auto rules = MustParse(GenerateRuleText(*s, opt), *s);
    const DiffStats st = Differential(*s, rules, Scaled(s == &ToySchema() ? 5000 : 1000, 50), 13);
    CHECK(st.exact_fired > 0);
  }
}

TEST_CASE("margins: boundary observations are forbidden, the exact side decides ties") {
  // 0.1 is not a double: ego.x * 3 == 0.3 exactly only for x = 0.1 exactly, which no double
  // is. The compiled shield must forbid at the double nearest to the boundary whenever the
  // exact semantics does.
  const auto rules = MustParse(
      "rule a: forbid idle when ego.x * 3 <= 0.3\n"
      "rule b: forbid faster when not (ego.x * 3 > 0.3)\n"
      "rule c: forbid slower when ego.x == 1 and ego.y != 2\n",
      HighwaySchema());
  auto shield = CompiledShield::Compile(HighwaySchema(), rules);
  CHECK(shield->max_margin() > 0);
  CHECK(shield->max_margin() < 1e-9);
  ShieldEvaluator eval(shield);
  std::vector<double> obs(static_cast<std::size_t>(HighwaySchema().size()), 0.0);
  const int x = HighwaySchema().FlatIndex("ego.x"), y = HighwaySchema().FlatIndex("ego.y");
  double v = 0.1;
  for (int k = 0; k < 8; ++k) v = std::nextafter(v, 0.0);
  for (int k = 0; k < 16; ++k, v = std::nextafter(v, 1.0)) {
    obs[static_cast<std::size_t>(x)] = v;
    const std::uint32_t exact = ExactForbidden(rules, HighwaySchema(), obs);
    const std::uint32_t fast = eval.Forbidden(obs);
    INFO(k);
    CHECK((fast & exact) == exact);
  }
  // Exact comparisons (no rounding anywhere) get no margin: ties are decided exactly.
  obs[static_cast<std::size_t>(x)] = 1;
  obs[static_cast<std::size_t>(y)] = 2;
  CHECK((eval.Forbidden(obs) & (1u << 4)) == 0);
  obs[static_cast<std::size_t>(y)] = std::nextafter(2.0, 3.0);
  CHECK((eval.Forbidden(obs) & (1u << 4)) != 0);
}

TEST_CASE("fired rules: first per action for firing counts, or all of them") {
  const auto rules = MustParse(
      "rule cheap: forbid idle when ego.x > 0\n"
      "rule also: forbid idle, faster when ego.x > 1\n"
      "rule never: forbid slower when ego.x > 1000\n",
      HighwaySchema());
  ShieldEvaluator eval(CompiledShield::Compile(HighwaySchema(), rules));
  std::vector<double> obs(static_cast<std::size_t>(HighwaySchema().size()), 0.0);
  obs[static_cast<std::size_t>(HighwaySchema().FlatIndex("ego.x"))] = 5;
  const ShieldResult all = eval.Evaluate(obs, true);
  CHECK(all.fired == std::vector<int>{0, 1});
  CHECK(all.forbidden == ((1u << 1) | (1u << 3)));
  const ShieldResult first = eval.Evaluate(obs, false);
  CHECK(first.forbidden == all.forbidden);
  CHECK(first.fired.size() == 2);  // one rule for idle, "also" for faster
  CHECK_THROWS_WITH(eval.Forbidden(std::vector<double>(3, 0.0)),
                    "ShieldEvaluator: observation has 3 values, the schema has 88");
}

TEST_CASE("shared sub-expressions are one node") {
  const auto one = MustParse("rule a: forbid idle when exists v in vehicles: abs(v.y) < 2 and "
                             "v.x > 0", HighwaySchema());
  const auto two = MustParse("def lane(v) = abs(v.y) < 2\n"
                             "rule a: forbid idle when exists v in vehicles: lane(v) and v.x > 0\n"
                             "rule b: forbid faster when exists w in vehicles: lane(w) and "
                             "v2 > 0\nconst v2 = 1",
                             HighwaySchema());
  const int n1 = CompiledShield::Compile(HighwaySchema(), one)->node_count();
  const int n2 = CompiledShield::Compile(HighwaySchema(), two)->node_count();
  CHECK(n2 <= n1 + 4);  // b adds only its second conjunct, its `and` and its `exists`
}

TEST_CASE("atomic swap: agents keep stepping while rule sets are published") {
  const auto a = MustParse("rule a: forbid idle when ego.x > 0", HighwaySchema());
  const auto b = MustParse("rule b: forbid faster when ego.x > 0", HighwaySchema());
  ShieldHolder holder(CompiledShield::Compile(HighwaySchema(), a));
  std::atomic<bool> stop{false};
  std::atomic<long> steps{0}, switches{0}, bad{0};
  std::vector<std::thread> agents;
  for (int t = 0; t < 3; ++t) {
    agents.emplace_back([&] {
      ShieldEvaluator eval(holder.Current());
      std::uint64_t seen = holder.generation();
      std::vector<double> obs(static_cast<std::size_t>(HighwaySchema().size()), 0.0);
      obs[static_cast<std::size_t>(HighwaySchema().FlatIndex("ego.x"))] = 1;
      while (!stop.load()) {
        const std::uint32_t m = eval.Forbidden(obs);
        // Always exactly one of the two complete sets, never a mixture.
        if (m != (1u << 1) && m != (1u << 3)) ++bad;
        ++steps;
        if (holder.Refresh(&eval, &seen)) ++switches;
      }
    });
  }
  for (int k = 0; k < 200; ++k) {
    holder.Publish(CompiledShield::Compile(HighwaySchema(), k % 2 == 0 ? b : a));
    std::this_thread::yield();
  }
  stop = true;
  for (std::thread& t : agents) t.join();
  CHECK(bad == 0);
  CHECK(steps > 0);
  CHECK(switches > 0);
  CHECK(holder.generation() == 200);
}
