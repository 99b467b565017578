// The rule-base audit: redundancy and retirement, deadlock witness, incidents by class, HTML.
#include <catch2/catch.hpp>

#include "audit/base_audit.h"
#include "rulebase/compiled.h"
#include "json/json.h"
#include "solver/verifier.h"
#include "tests/solver_fixtures.h"

namespace rbs::audit {
namespace {

using solver::Result;
using solver::testing::Parse;
using solver::testing::ToySchema;

AuditInput Input() {
  AuditInput in;
  in.active = Parse(R"(
rule origin: forbid faster when exists v in vehicles: v.x > 0 and v.x < 30 and abs(v.y) < 2
  class rear_end
rule tight: forbid faster when exists v in vehicles: v.x > 5 and v.x < 20 and abs(v.y) < 1
  class rear_end
rule twin: forbid faster when
  exists v in vehicles: v.x > 0 and v.x < 30 and abs(v.y) < 2 and ego.vx >= 0
rule d.left: forbid left when exists v in vehicles: v.y < 0 and v.y > -4 and abs(v.x) < 8
rule d.right: forbid right when exists v in vehicles: v.y > 0 and v.y < 4 and abs(v.x) < 8
rule d.idle: forbid idle when exists v in vehicles: v.x > 0 and v.x < 10 and abs(v.y) < 2
rule d.slower: forbid slower when exists v in vehicles: v.x < 0 and v.x > -10 and abs(v.y) < 2
)");
  in.meta = {{"origin", "ana", 1, "2026-01-01T10:00:00Z", 12, false},
             {"tight", "bo", 2, "2026-01-02T10:00:00Z", 0, false},
             {"twin", "bo", std::nullopt, "2026-01-03T10:00:00Z", 0, true}};
  const std::vector<double> zeros(ToySchema().size(), 0.0), ones(ToySchema().size(), 1.0);
  in.incidents = {{1, "highway", "rear_end", true, {"origin"}, 7, 6, {}},
                  {2, "merge", "rear_end", true, {"tight"}, 5, 4, {}},
                  {3, "merge", "", false, {}, 3, -1, zeros},
                  {4, "highway", "obstacle", true, {"d.idle"}, 9, 8, ones}};
  return in;
}

TEST_CASE("the audit finds redundant rules, a retirable set and the deadlock witness") {
  const auto& schema = ToySchema();
  solver::Verifier v(schema);
  const AuditInput in = Input();
  const BaseAudit a = AuditBase(schema, v, in);
  REQUIRE(a.rules.size() == 7);
  CHECK(a.rules[0].redundant.result == Result::kFail);  // origin and twin imply each other
  CHECK(a.rules[0].redundant.rules == std::vector<std::string>{"twin"});
  CHECK(a.rules[1].redundant.result == Result::kFail);
  CHECK(a.rules[3].redundant.result == Result::kPass);
  // Retiring greedily, newest first: twin, then tight; origin must stay.
  CHECK(a.retirable == std::vector<std::string>{"twin", "tight"});
  CHECK(a.rules[0].meta.firings == 12);
  REQUIRE(a.deadlock.check.result == Result::kFail);
  REQUIRE(a.deadlock.witness);
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(schema, in.active));
  CHECK(eval.Forbidden(a.deadlock.witness->observation) == 0x1fu);
  REQUIRE(a.classes.size() == 3);
  CHECK(a.classes[0].mistake_class == "rear_end");
  CHECK(a.classes[0].incidents == 2);
  CHECK(a.classes[0].rules == std::vector<std::string>{"origin", "tight"});
  CHECK(a.classes[1].mistake_class == "obstacle");
  CHECK(a.classes[2].mistake_class.empty());  // unexplained last
  REQUIRE(a.over_time.size() == 4);           // rules without a time sort first
  CHECK(a.over_time.back().second == 7);
  // The checker's base is the active set again: twin is still there.
  CHECK(v.RedundantInBase("twin").result == Result::kFail);
}

TEST_CASE("logged states give the audit a real deadlock witness and the same redundancy") {
  const auto& schema = ToySchema();
  // Boxed in: a vehicle 5 m ahead, one 5 m behind, one on each side (ego at x = 0, 20 m/s).
  std::vector<double> boxed(schema.size(), 0.0);
  boxed[1] = 20;
  const double at[4][2] = {{5, 0}, {-5, 0}, {0, -2}, {0, 2}};
  for (int k = 0; k < 4; ++k) {
    boxed[2 + 4 * k] = 1;
    boxed[3 + 4 * k] = at[k][0];
    boxed[4 + 4 * k] = at[k][1];
  }
  std::vector<double> free_road(schema.size(), 0.0);
  free_road[1] = 20;
  free_road[2] = 1;
  free_road[3] = 15;  // one vehicle ahead: only faster is forbidden, by several rules
  MemoryTransitionLog log(schema.size());
  log.Add(free_road, 1, {"run3", 0, 1, "highway"});
  log.Add(boxed, 1, {"run3", 0, 2, "highway"});
  AuditInput in = Input();
  solver::Verifier plain(schema);
  const BaseAudit without = AuditBase(schema, plain, in);
  in.log = &log;
  solver::Verifier v(schema);
  const BaseAudit with = AuditBase(schema, v, in);
  REQUIRE(with.deadlock.check.result == Result::kFail);
  CHECK(with.deadlock.check.reason.find("a logged state (run run3, episode 0, step 2") !=
        std::string::npos);
  REQUIRE(with.deadlock.witness);
  CHECK(with.deadlock.witness->observation == boxed);
  CHECK(with.deadlock.witness->exact);
  REQUIRE(with.rules.size() == without.rules.size());
  for (size_t i = 0; i < with.rules.size(); ++i) {
    INFO(with.rules[i].rule.name);
    CHECK(with.rules[i].redundant.result == without.rules[i].redundant.result);
  }
  CHECK(with.retirable == without.retirable);
  const auto needed = FindNeededInBase(schema, in.active, &log);
  CHECK(std::find(needed.begin(), needed.end(), "d.slower") != needed.end());
  CHECK(std::find(needed.begin(), needed.end(), "twin") == needed.end());
}

TEST_CASE("the audit renders as text, JSON and a self-contained HTML page") {
  const auto& schema = ToySchema();
  solver::Verifier v(schema);
  const BaseAudit a = AuditBase(schema, v, Input());
  const std::string text = AuditText(a, schema);
  CHECK(text.find("could be retired together: twin, tight") != std::string::npos);
  CHECK(text.find("(unexplained)") != std::string::npos);
  std::string error;
  const auto doc = json::Parse(AuditJson(a, schema), &error);
  INFO(error);
  REQUIRE(doc);
  CHECK(doc->at("rules").size() == 7);
  CHECK(doc->at("deadlock").at("witness").is_object());
  CHECK(doc->at("incidents_by_class").at(2).at("class").is_null());
  int rendered = 0;
  const std::string html = AuditHtml(a, schema, [&](std::span<const double> obs) {
    ++rendered;
    return "<svg id='witness' data-n='" + std::to_string(obs.size()) + "'></svg>";
  });
  CHECK(rendered == 3);  // the deadlock witness and the two incidents with an observation
  CHECK(html.find("<svg id='witness'") != std::string::npos);
  // Newest first, with the root cause, or marked unexplained.
  const auto four = html.find("incident 4, highway, crash at step 9, root cause at step 8 "
                              "(obstacle; d.idle)");
  const auto three = html.find("incident 3, merge, crash at step 3, unexplained");
  CHECK(four != std::string::npos);
  CHECK(three != std::string::npos);
  CHECK(four < three);
  CHECK(html.find("incident 1,") == std::string::npos);  // no observation loaded
  CHECK(html.find("active rules over time") != std::string::npos);
  CHECK(html.find("http") == html.find("http://www.w3.org/2000/svg"));  // no external resource
  CHECK(html.rfind("</html>") != std::string::npos);
}

}  // namespace
}  // namespace rbs::audit
