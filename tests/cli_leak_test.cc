// Leak accounting end to end (issue 22, part 1): the training summary, run.txt and `rbs incident
// list|show|explain`, each judged against the rule set in force at the crash.
#include <catch2/catch.hpp>

#include <string>

#include "tests/cli_run.h"
#include "tests/test_scale.h"

namespace rbs::test {
namespace {

bool Has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST_CASE("rbs train and rbs incident show the leak table, judged by the rules of the crash",
          "[leak]") {
  const std::string dir = FreshTempDir("cli_leak");
  const std::string steps = std::to_string(Scaled(4096, 1024));
  const auto r = RunRbs("train --algo ppo-rs --env multi_task --steps " + steps +
                            " --seed 1 --mae library --verify-timeout 2000 --out run",
                        dir);
  REQUIRE(r.exit_code == 0);
  CHECK(Has(r.out, "crashes by cause (leak table; whole run/last fifth):\n  class "));
  CHECK(Has(r.out, "\n  fallback-resolvable "));
  CHECK(Has(r.out, "% of training), "));
  const std::string run = Slurp(dir + "/run/run.txt");
  CHECK(Has(run, "\nleak.gap = "));
  CHECK(Has(run, "\nleak.last_fifth.undecided = "));
  CHECK(Has(run, "\nleak.seconds = "));
  REQUIRE(Has(run, "\nincidents = "));
  const int incidents = std::stoi(run.substr(run.find("\nincidents = ") + 13));
  REQUIRE(incidents > 0);  // a young policy on multi_task crashes

  const auto list = RunRbs("incident list --db run/rbs.db", dir);
  REQUIRE(list.exit_code == 0);
  CHECK(Has(list.out, " leak "));
  // Grouped by run, each incident with its episode's task (not "multi_task").
  CHECK(Has(list.out, "(scenario multi_task):\n  id     task "));
  bool task_named = false;
  for (const char* t : {"highway", "merge", "ego_merge", "intersection", "two_way", "u_turn"}) {
    task_named = task_named || Has(list.out, std::string("\n  1      ") + t + " ");
  }
  CHECK(task_named);
  CHECK(Has(list.out, ": crashes by cause (leak table; whole run/last fifth):"));
  CHECK_FALSE(Has(list.out, "classified now"));  // every class was stored by the run
  const auto json = RunRbs("incident list --db run/rbs.db --json", dir);
  CHECK(Has(json.out, "\"leak\": \""));
  CHECK(Has(json.out, "\"task\": \""));
  CHECK(Has(json.out, "\"ruleset\": 1,"));

  // Incident 1 happened before any rule existed: it is judged against the empty rule set, so
  // nothing was forbidden and the shield did not fall back (today's rules would forbid a lot).
  const auto show = RunRbs("incident show 1 --db run/rbs.db", dir);
  REQUIRE(show.exit_code == 0);
  CHECK(Has(show.out, "rules in force at the crash: rule set 1 (0 rules)\n"));
  CHECK(Has(show.out, "  step   0  "));
  CHECK(Has(show.out, "forbidden: -"));
  CHECK_FALSE(Has(show.out, "fallback;"));
  CHECK(Has(show.out, "\nleak: "));
  CHECK_FALSE(Has(show.out, "leak: fallback"));
  const auto explain = RunRbs("incident explain 1 --db run/rbs.db", dir);
  CHECK(Has(explain.out, "rules in force at the crash: rule set 1 (0 rules)\n"));
  CHECK_FALSE(Has(explain.out, "already forbid"));

  // A later incident names the rules that forbade each action at each step.
  const auto last = RunRbs("incident show " + std::to_string(incidents) + " --db run/rbs.db",
                           dir);
  CHECK(Has(last.out, "rules in force at the crash: rule set "));
  CHECK(Has(last.out, "forbidden: "));
  CHECK(Has(last.out, " ("));
}

TEST_CASE("a rule set that forbids every action: every crash is a fallback crash", "[leak]") {
  // The fallback accelerates, so the agent crashes; no analyst, so the rule shield stores the
  // incidents itself.
  const std::string dir = FreshTempDir("cli_leak_fallback");
  WriteFile(dir + "/all.rules",
            "rule all: forbid lane_left, idle, lane_right, faster, slower when true\n");
  WriteFile(dir + "/faster.cfg", "fallback_action = 3\n");
  const auto r = RunRbs("train --algo ppo-rs --env multi_task --steps 1024 --seed 2 --mae none "
                        "--rules all.rules --force --config faster.cfg --out run --quiet",
                        dir);
  REQUIRE(r.exit_code == 0);
  const std::string run = Slurp(dir + "/run/run.txt");
  const int incidents = std::stoi(run.substr(run.find("\nincidents = ") + 13));
  REQUIRE(incidents > 0);
  CHECK(Has(run, "\nleak.gap = 0\n"));
  CHECK(Has(run, "\nleak.unavoidable = 0\n"));
  const int resolvable = std::stoi(run.substr(run.find("\nleak.fallback-resolvable = ") + 28));
  const int inevitable = std::stoi(run.substr(run.find("\nleak.fallback-inevitable = ") + 28));
  const int undecided = std::stoi(run.substr(run.find("\nleak.undecided = ") + 18));
  CHECK(resolvable + inevitable + undecided == incidents);
  CHECK(resolvable > 0);
  const auto json = RunRbs("incident list --db run/rbs.db --json", dir);
  CHECK_FALSE(Has(json.out, "\"leak\": \"gap\""));
  CHECK(Has(json.out, "\"leak\": \"fallback-resolvable\""));
  const auto show = RunRbs("incident show 1 --db run/rbs.db", dir);
  CHECK(Has(show.out, "fallback; forbidden: lane_left (all); idle (all); lane_right (all); "
                      "faster (all); slower (all)"));
}

}  // namespace
}  // namespace rbs::test
