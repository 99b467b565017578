// Analysts' commits during training are guarded (issue 28, "one way in"): a rule an analyst
// verified against one base is not committed into another. Two training stores share a
// database, as agents sharing a rule base do.
#include <catch2/catch.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include "loop/sim_env.h"
#include "loop/training_store.h"
#include "rulebase/rules.h"

namespace rbs::loop::commit_guard_test {
namespace {

rulebase::Rule Parse(const std::string& text) {
  rulebase::RuleParseResult r = rulebase::ParseRules(text, "t.rules", HighwaySchema());
  INFO(r.ErrorText());
  REQUIRE(r.ok());
  return r.rules.front();
}

rulebase::NewRule New(const rulebase::Rule& rule) {
  rulebase::NewRule n;
  n.rule = rule;
  n.author = "library";
  return n;
}

TEST_CASE("an analyst's commit is refused when another writer moved the base since its check") {
  const std::string dir = (std::filesystem::temp_directory_path() / "rbs_commit_guard").string();
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string db = dir + "/shared.db";
  TrainingStore a(db, HighwaySchema(), "agent_a", 1);
  TrainingStore b(db, HighwaySchema(), "agent_b", 2);
  const rulebase::Rule first = Parse("rule first: forbid faster when ego.vx > 30\n");
  const rulebase::Rule second = Parse("rule second: forbid lane_left when ego.vx > 35\n");
  const rulebase::Rule third = Parse("rule third: forbid idle when ego.vx > 39\n");

  // Both analysts verified against the empty base; b commits first.
  const std::vector<rulebase::Rule> empty;
  REQUIRE(b.Commit({New(first)}, "b", &empty));
  CHECK_FALSE(a.Commit({New(second)}, "a", &empty));
  CHECK(a.ActiveRules().size() == 1);
  const std::vector<rulebase::AuditEvent> log = a.store().AuditLog(5);
  bool recorded = false;
  for (const rulebase::AuditEvent& e : log) {
    recorded |= e.event == "rule_needs_review" &&
                e.payload_json.find("\"second\"") != std::string::npos &&
                e.payload_json.find("not committed: the base changed") != std::string::npos;
  }
  CHECK(recorded);

  // Verified against the base as it is now, the commit goes in.
  const std::vector<rulebase::Rule> now = a.ActiveRules();
  REQUIRE(now.size() == 1);
  CHECK(a.Commit({New(second)}, "a", &now));
  CHECK(a.ActiveRules().size() == 2);
  // A base the store never held (a rule it does not know) is refused too.
  CHECK_FALSE(b.Commit({New(third)}, "b", &empty));  // checked on the empty base: moved
  const std::vector<rulebase::Rule> unknown = {third};
  CHECK_FALSE(b.Commit({New(third)}, "b", &unknown));
  // Without a verified base (a caller that does not verify) nothing is compared.
  CHECK(b.Commit({New(third)}, "b"));
  CHECK(b.ActiveRules().size() == 3);
}

}  // namespace
}  // namespace rbs::loop::commit_guard_test
