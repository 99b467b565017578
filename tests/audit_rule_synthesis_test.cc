// Rule synthesis (audit/rule_synthesis.h) on small synthetic data sets with a known boundary.
#include <catch2/catch.hpp>

#include "audit/rule_synthesis.h"
#include "rulebase/deadlock.h"
#include "rulebase/eval_exact.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"

namespace rbs::audit {
namespace {

const rulebase::Schema& Highway() {
  static const rulebase::Schema schema = [] {
    std::string error;
    auto s = rulebase::LoadSchemaFile(std::string(RBS_SOURCE_DIR) +
                                          "/examples/schemas/highway.json",
                                      &error);
    REQUIRE(s);
    return *s;
  }();
  return schema;
}

// The ego at 20 m/s heading +x on a highway with lanes on both sides, one vehicle in its lane
// `gap` m ahead (bumper to bumper) with speed `dv` relative to the ego.
std::vector<double> Ahead(double gap, double dv = -10, double lat = 0) {
  const rulebase::Schema& s = Highway();
  std::vector<double> obs(s.size(), 0.0);
  auto set = [&](const char* name, double v) { obs[s.FlatIndex(name)] = v; };
  set("ego.present", 1);
  set("ego.vx", 20);
  set("ego.cos_h", 1);
  set("vehicles.0.present", 1);
  set("vehicles.0.x", gap + 5);
  set("vehicles.0.y", lat);
  set("vehicles.0.vx", dv);
  set("vehicles.0.cos_h", 1);
  set("lane_left_exists", 1);
  set("lane_right_exists", 1);
  set("task_highway", 1);
  return obs;
}

constexpr int kLaneLeft = 0, kIdle = 1, kSlower = 4;

MemoryTransitionLog SafeLog(const std::vector<std::pair<std::vector<double>, int>>& rows) {
  MemoryTransitionLog log(Highway().size());
  for (const auto& [obs, action] : rows) log.Add(obs, action, {});
  return log;
}

TEST_CASE("synthesis puts the threshold at the boundary of the safe data", "[synth]") {
  const std::vector<double> safe_gaps = {12, 15, 20, 30, 45};
  std::vector<std::pair<std::vector<double>, int>> rows;
  for (double g : safe_gaps) rows.push_back({Ahead(g), kIdle});
  rows.push_back({Ahead(3), kSlower});  // another action: not evidence against forbidding idle
  const MemoryTransitionLog log = SafeLog(rows);
  const std::vector<double> mistake = Ahead(8);
  const SynthesizedRule r =
      SynthesizeRule(Highway(), {.observation = mistake, .action = kIdle}, log,
                     {.incident_id = 3, .terms = {"gap"}});
  REQUIRE(r.found);
  CHECK(r.term == "gap");
  CHECK(r.op == "<");
  CHECK(r.threshold == 12);  // exactly the closest safe gap: `gap(v) < 12` still allows it
  CHECK(r.value == Approx(8));
  CHECK(r.safe_checked == 5);
  CHECK(r.rule.canonical.find("gap(v) < 12\n") != std::string::npos);
  CHECK(r.rule.name == "synth.rear_end.idle.i3");
  CHECK(r.rule.mistake_class == "rear_end");
  CHECK(rulebase::EvaluateExact(r.rule, Highway(), mistake));  // covers the incident
  for (double g : safe_gaps) {
    CHECK_FALSE(rulebase::EvaluateExact(r.rule, Highway(), Ahead(g)));  // no false positive
  }
  // As general as the data allow: just below the boundary is forbidden too.
  CHECK(rulebase::EvaluateExact(r.rule, Highway(), Ahead(11.99)));
  // The vehicle in the next lane is another context: not forbidden.
  CHECK_FALSE(rulebase::EvaluateExact(r.rule, Highway(), Ahead(8, -10, 4)));
}

TEST_CASE("synthesis finds no rule when a safe transition is as close as the mistake",
          "[synth]") {
  const MemoryTransitionLog log = SafeLog({{Ahead(6), kIdle}, {Ahead(20), kIdle}});
  const SynthesizedRule r = SynthesizeRule(Highway(), {.observation = Ahead(8), .action = kIdle},
                                           log, {.terms = {"gap"}, .task_context = false});
  CHECK_FALSE(r.found);
  CHECK(r.why_not.find("would forbid a logged safe idle step") != std::string::npos);
}

TEST_CASE("synthesis over the whole vocabulary separates closing from keeping up", "[synth]") {
  // Safe: close behind a vehicle at the ego's speed, or far from a slower one.
  std::vector<std::pair<std::vector<double>, int>> rows;
  for (double g : {6.0, 8.0, 10.0}) rows.push_back({Ahead(g, 0), kIdle});
  for (double g : {60.0, 80.0}) rows.push_back({Ahead(g, -10), kIdle});
  const MemoryTransitionLog log = SafeLog(rows);
  const std::vector<double> mistake = Ahead(8, -10);  // closing at 10 m/s, 0.8 s to collision
  const SynthesizedRule r =
      SynthesizeRule(Highway(), {.observation = mistake, .action = kIdle}, log, {});
  REQUIRE(r.found);
  CHECK(r.term != "gap");  // a gap threshold cannot separate these
  CHECK(rulebase::EvaluateExact(r.rule, Highway(), mistake));
  for (const auto& [obs, action] : rows) {
    CHECK_FALSE(rulebase::EvaluateExact(r.rule, Highway(), obs));
  }
}

TEST_CASE("synthesis with two thresholds when no single one separates the data", "[synth]") {
  // Safe: close behind a vehicle at the ego's speed, and far from a slower one. Neither the gap
  // nor the closing speed alone separates the mistake (8 m, closing at 10 m/s) from them.
  std::vector<std::pair<std::vector<double>, int>> rows = {{Ahead(6, 0), kIdle},
                                                           {Ahead(60, -10), kIdle}};
  const MemoryTransitionLog log = SafeLog(rows);
  const std::vector<double> mistake = Ahead(8, -10);
  SynthesisOptions one{.incident_id = 4, .terms = {"gap", "closing"}, .task_context = false,
                       .two_thresholds = false};
  CHECK_FALSE(SynthesizeRule(Highway(), {.observation = mistake, .action = kIdle}, log, one)
                  .found);
  SynthesisOptions two = one;
  two.two_thresholds = true;
  const SynthesizedRule r =
      SynthesizeRule(Highway(), {.observation = mistake, .action = kIdle}, log, two);
  REQUIRE(r.found);
  CHECK(r.term == "gap");
  CHECK(r.op == "<");
  CHECK(r.threshold == 50);  // the cap: no safe step closes as fast as the mistake within it
  CHECK(r.term2 == "closing");
  CHECK(r.op2 == ">");
  CHECK(r.threshold2 == 0);  // the safe follower's 0 m/s, and the cap: `> 0` still allows it
  CHECK(r.value2 == Approx(10));
  CHECK(r.rule.canonical.find("gap(v) < 50") != std::string::npos);
  CHECK(r.rule.canonical.find("closing_ahead(v) > 0\n") != std::string::npos);
  CHECK(r.rule.doc.find("gap < 50 and closing > 0, together the boundary") !=
        std::string::npos);
  CHECK(rulebase::EvaluateExact(r.rule, Highway(), mistake));
  for (const auto& [obs, action] : rows) {
    CHECK_FALSE(rulebase::EvaluateExact(r.rule, Highway(), obs));
  }
  CHECK(rulebase::EvaluateExact(r.rule, Highway(), Ahead(40, -3)));  // as general as the data
  CHECK_FALSE(rulebase::EvaluateExact(r.rule, Highway(), Ahead(55, -10)));
  // When even the pair meets a safe step (one as close and as fast as the mistake): none.
  rows.push_back({Ahead(8, -10), kIdle});
  CHECK_FALSE(SynthesizeRule(Highway(), {.observation = mistake, .action = kIdle},
                             SafeLog(rows), two)
                  .found);
}

// The ego alone on the ego-merge road at (x, y), 20 m/s along +x.
std::vector<double> EgoAt(double x, double y) {
  const rulebase::Schema& s = Highway();
  std::vector<double> obs(s.size(), 0.0);
  auto set = [&](const char* name, double v) { obs[s.FlatIndex(name)] = v; };
  set("ego.present", 1);
  set("ego.x", x);
  set("ego.y", y);
  set("ego.vx", 20);
  set("ego.cos_h", 1);
  set("lane_left_exists", 1);
  set("task_ego_merge", 1);
  return obs;
}

TEST_CASE("synthesis for a deadlock entry with nothing near: the ego's place on the road",
          "[synth]") {
  // Braking was safe on the main road (y = 0) and early on the ramp (y = 8, x = 50); braking on
  // the ramp at x = 150 entered the all-forbidden state before its end.
  const MemoryTransitionLog log = SafeLog({{EgoAt(100, 0), kSlower}, {EgoAt(300, 0), kSlower},
                                           {EgoAt(50, 8), kSlower}, {EgoAt(200, 8), kIdle}});
  const SynthesisTarget target{.observation = EgoAt(150, 8), .action = kSlower};
  const SynthesizedRule none = SynthesizeRule(Highway(), target, log, {.incident_id = 9});
  CHECK_FALSE(none.found);
  CHECK(none.why_not == "no vehicle or obstacle near o_t to build a rule on");
  const SynthesizedRule r =
      SynthesizeRule(Highway(), target, log, {.incident_id = 9, .position_context = true});
  REQUIRE(r.found);
  CHECK(r.rule.name == "synth.deadlock_entry.slower.i9");
  CHECK(r.rule.mistake_class == "deadlock_entry");
  CHECK(r.term == "ego.x");
  CHECK(r.op == ">");
  CHECK(r.threshold == Approx(50.01));  // off the safe step at x = 50 by a round-off margin
  CHECK(r.term2 == "ego.y");
  CHECK(r.threshold2 == Approx(0.01));
  CHECK(r.rule.canonical.find("task_ego_merge and ego.x > 50.01 and ego.y > 0.01") !=
        std::string::npos);
  CHECK(rulebase::EvaluateExact(r.rule, Highway(), target.observation));
  for (const auto& obs : {EgoAt(100, 0), EgoAt(300, 0), EgoAt(50, 8)}) {
    CHECK_FALSE(rulebase::EvaluateExact(r.rule, Highway(), obs));
  }
  // Another task's road: not forbidden.
  std::vector<double> other = target.observation;
  other[Highway().FlatIndex("task_ego_merge")] = 0;
  other[Highway().FlatIndex("task_merge")] = 1;
  CHECK_FALSE(rulebase::EvaluateExact(r.rule, Highway(), other));
  // No evidence of the task with the action: no rule.
  CHECK_FALSE(SynthesizeRule(Highway(), target, SafeLog({{EgoAt(200, 8), kIdle}}),
                             {.position_context = true})
                  .found);
}

TEST_CASE("synthesis prefers the rule that covers the same-class states", "[synth]") {
  const MemoryTransitionLog log = SafeLog({{Ahead(30, 0), kIdle}, {Ahead(40, -10), kIdle}});
  SynthesisTarget target{.observation = Ahead(8, -10), .action = kIdle};
  target.same_class = {Ahead(14, -10), Ahead(11, -10)};
  const SynthesizedRule r = SynthesizeRule(Highway(), target, log, {});
  REQUIRE(r.found);
  CHECK(r.same_class_covered == 2);
  for (const auto& o : target.same_class) {
    CHECK(rulebase::EvaluateExact(r.rule, Highway(), o));
  }
}

TEST_CASE("synthesis: steering into a missing lane", "[synth]") {
  std::vector<double> mistake = Ahead(40);
  mistake[Highway().FlatIndex("lane_left_exists")] = 0;
  const MemoryTransitionLog log = SafeLog({{Ahead(40), kLaneLeft}, {Ahead(10), kLaneLeft}});
  const SynthesizedRule r =
      SynthesizeRule(Highway(), {.observation = mistake, .action = kLaneLeft}, log, {});
  REQUIRE(r.found);
  CHECK(r.term == "no_lane");
  CHECK(r.rule.mistake_class == "no_lane");
  CHECK(r.rule.canonical.find("when not lane_left_exists") != std::string::npos);
}

TEST_CASE("a synthesized rule's text parses back to the same rule", "[synth]") {
  const MemoryTransitionLog log =
      SafeLog({{Ahead(12), kIdle}, {Ahead(30, 0), kIdle}, {Ahead(50, -5), kIdle}});
  SynthesizedRule r = SynthesizeRule(Highway(), {.observation = Ahead(8), .action = kIdle}, log,
                                     {.incident_id = 41, .incident_text = "highway, step 9"});
  REQUIRE(r.found);
  for (const std::string& text : {r.text, r.rule.canonical}) {
    const rulebase::RuleParseResult back = rulebase::ParseRules(text, "back", Highway());
    REQUIRE(back.ok());
    REQUIRE(back.rules.size() == 1);
    CHECK(back.rules[0].name == r.rule.name);
    CHECK(back.rules[0].doc == r.rule.doc);
    CHECK(back.rules[0].actions == r.rule.actions);
    CHECK(back.rules[0].mistake_class == r.rule.mistake_class);
    CHECK(back.rules[0].canonical == r.rule.canonical);
    CHECK(rulebase::RuleKey(back.rules[0], Highway()) == rulebase::RuleKey(r.rule, Highway()));
  }
  CHECK(r.rule.doc.find("incident 41 (highway, step 9)") != std::string::npos);
  // Renamed for the store's incident id: the same condition under the new name.
  const std::string key = rulebase::RuleKey(r.rule, Highway());
  SetIncident(&r, 97, Highway());
  CHECK(r.rule.name == "synth.rear_end.idle.i97");
  CHECK(rulebase::RuleKey(r.rule, Highway()) == key);
  // A severity (the library's, for the class and action) is written and parsed back.
  r.severity = 2;
  SetIncident(&r, 98, Highway());
  CHECK(r.rule.severity == 2);
  CHECK(r.text.find("\n  severity 2\n") != std::string::npos);
}

TEST_CASE("a synthesized rule takes the severity the library gives its class and action") {
  const std::vector<rulebase::Rule> library = rulebase::ParseRules(R"(
rule a: forbid idle when ego.vx > 30 class rear_end severity 2
rule b: forbid slower when ego.vx > 35 class rear_end
rule c: forbid faster when ego.vx > 25 class obstacle severity 3
rule d: forbid lane_left when not lane_left_exists class no_lane severity 5
)", "lib.rules", Highway()).rules;
  REQUIRE(library.size() == 4);
  CHECK(LibrarySeverity(library, Highway(), "rear_end", "idle") == 2);    // class and action
  CHECK(LibrarySeverity(library, Highway(), "rear_end", "slower") == 1);  // b: the default
  CHECK(LibrarySeverity(library, Highway(), "rear_end", "faster") == 2);  // the class's largest
  CHECK(LibrarySeverity(library, Highway(), "deadlock_entry", "faster") == 3);  // the action's
  // Leaving the road's severity is not taken for an action by another class.
  CHECK(LibrarySeverity(library, Highway(), "deadlock_entry", "lane_left") ==
        rulebase::kDefaultSeverity);
  CHECK(LibrarySeverity(library, Highway(), "no_lane", "lane_left") == 5);
  CHECK(LibrarySeverity({}, Highway(), "rear_end", "idle") == rulebase::kDefaultSeverity);
}

}  // namespace
}  // namespace rbs::audit
