// End-to-end tests of `rbs rule`, `rbs log` and `rbs shield`.
#include <catch2/catch.hpp>

#include <fstream>

#include "tests/cli_run.h"

using rbs::test::CountRules;
using rbs::test::FreshTempDir;
using rbs::test::RunRbs;
using rbs::test::WriteFile;

namespace {

const std::string kLibrary = std::string(RBS_SOURCE_DIR) + "/examples/rules/highway.rules";

// One observation: ego at 25 m/s heading +x, a vehicle 30 m ahead in its lane at 25 m/s.
const char* kObsCsv =
    "action,ego.present,ego.vx,ego.cos_h,vehicles.0.present,vehicles.0.x,vehicles.0.cos_h,"
    "lane_left_exists,lane_right_exists,task_highway\n"
    "faster,1,25,1,1,30,1,1,1,1\n"
    "idle,1,25,1,0,0,0,1,0,1\n";

}  // namespace

// The library has states where every action is forbidden, all resolved to braking by its
// severities (information); a check that runs out of its short bound is a review, so the test
// adds it with --force; every rule is committed, so it exits 0.
TEST_CASE("rbs rule add commits the library; list, show, retire, export work") {
  const std::string dir = FreshTempDir("cli_rule");
  // A short solver bound keeps the test fast; a check that runs out is unknown -> review.
  const std::string n = std::to_string(CountRules(kLibrary));
  const std::string less = std::to_string(CountRules(kLibrary) - 1);
  REQUIRE(CountRules(kLibrary) > 10);
  auto r = RunRbs("rule add " + kLibrary + " --force --timeout-ms 300", dir);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("committed " + n + " of " + n + " rules to ./rbs.db") != std::string::npos);
  CHECK(r.out.find("rule rear_end.faster (forbid faster): ") != std::string::npos);

  r = RunRbs("rule list --json", dir);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("\"name\": \"rear_end.faster\"") != std::string::npos);

  // Adding the same file again: every rule is a duplicate, exit 1, nothing committed.
  r = RunRbs("rule add " + kLibrary + " --json --timeout-ms 300", dir);
  CHECK(r.exit_code == 1);
  CHECK(r.out.find("\"verdict\": \"reject\"") != std::string::npos);
  CHECK(r.out.find("\"duplicate\": {\"result\": \"fail\"") != std::string::npos);

  // show prints canonical text that parses back to itself.
  r = RunRbs("rule show rear_end.faster", dir);
  CHECK(r.exit_code == 0);
  WriteFile(dir + "/shown.rules", r.out);
  const auto again = RunRbs("rule check shown.rules --db fresh.db", dir);
  CHECK(again.exit_code == 0);
  CHECK(again.out.find("rule rear_end.faster (forbid faster): accept") == 0);

  r = RunRbs("rule show rear_end.fastr", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "error: no rule named 'rear_end.fastr' in ./rbs.db (did you mean "
                 "'rear_end.faster'?)\n");

  r = RunRbs("rule retire rear_end.idle --why \"too strict\"", dir);
  CHECK(r.exit_code == 0);
  r = RunRbs("rule list", dir);
  CHECK(r.out.find("rear_end.idle") == std::string::npos);
  CHECK(r.out.find(less + " rules") != std::string::npos);
  r = RunRbs("rule list --all", dir);
  CHECK(r.out.find("rear_end.idle                1   retired") != std::string::npos);
  CHECK(r.out.find(": too strict\n") != std::string::npos);  // the line after it says why
  CHECK(r.out.find("     retired 20") != std::string::npos);

  // export -> add into a new database gives the same active set.
  r = RunRbs("rule export", dir);
  REQUIRE(r.exit_code == 0);
  WriteFile(dir + "/exported.rules", r.out);
  r = RunRbs("rule add exported.rules --db copy.db --force --timeout-ms 300", dir);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("committed " + less + " of " + less + " rules to copy.db") !=
        std::string::npos);
}

TEST_CASE("rbs rule check reports errors as FILE:LINE:COL and changes nothing") {
  const std::string dir = FreshTempDir("cli_rule_errors");
  WriteFile(dir + "/bad.rules", "rule a: forbid fastr when ego.cosh > 1\n");
  auto r = RunRbs("rule add bad.rules", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err ==
        "bad.rules:1:16: error: unknown action 'fastr' (did you mean 'faster'?) (actions: "
        "lane_left, idle, lane_right, faster, slower)\n"
        "bad.rules:1:31: error: unknown feature 'ego.cosh' (did you mean 'cos_h'?)\n");
  CHECK(r.out.empty());
  // Nothing was created.
  CHECK(RunRbs("rule list", dir).err ==
        "error: no rule database at './rbs.db' (create one with 'rbs rule add FILE', or pass "
        "--db PATH)\n");
  // A foreign file as --db.
  WriteFile(dir + "/notes.db", "not a database, just text long enough to be read as a header...\n");
  WriteFile(dir + "/ok.rules", "rule a: forbid idle when ego.vx > 1\n");
  r = RunRbs("rule add ok.rules --db notes.db", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "error: --db: 'notes.db' is not an rbs database (file is not a database)\n");
  r = RunRbs("rule retire a", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "error: --why is required\n");
}

TEST_CASE("rbs rule check|add: a file with no rules is an input error (exit 2)") {
  const std::string dir = FreshTempDir("cli_rule_empty");
  WriteFile(dir + "/empty.rules", "");
  WriteFile(dir + "/decls.rules", "# only declarations\nconst K = 3\ndef near(v) = v.x < K\n");
  auto r = RunRbs("rule check empty.rules", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.out.empty());
  CHECK(r.err == "error: empty.rules holds no rules (a rule starts with 'rule NAME:'); nothing "
                 "was checked\n");
  r = RunRbs("rule add decls.rules", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "error: decls.rules holds no rules (a rule starts with 'rule NAME:'); nothing "
                 "was added\n");
  CHECK_FALSE(std::ifstream(dir + "/rbs.db").good());  // nothing was created
}

// Issue 13: these used to overflow the stack (SIGSEGV) in the recursive parser.
TEST_CASE("rbs rule check: 40,000 parentheses or 100,000 'not' are one error line, exit 2") {
  const std::string dir = FreshTempDir("cli_rule_deep");
  const std::string head = "rule deep: forbid faster when ";
  WriteFile(dir + "/parens.rules",
        head + std::string(40000, '(') + "ego.vx > 1" + std::string(40000, ')') + "\n");
  std::string nots;
  for (int i = 0; i < 100000; ++i) nots += "not ";
  WriteFile(dir + "/nots.rules", head + nots + "ego.vx > 1\n");
  const std::string what =
      ": error: the expression nests more than 256 levels deep (parentheses, operators, 'not', "
      "quantifiers); simplify it or split the rule\n";
  auto r = RunRbs("rule check parens.rules", dir);
  CHECK(r.exit_code == 2);
  // The error is at the 257th '(' and the 257th 'not'.
  CHECK(r.err == "parens.rules:1:" + std::to_string(head.size() + 257) + what);
  r = RunRbs("rule check nots.rules", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "nots.rules:1:" + std::to_string(head.size() + 4 * 256 + 1) + what);
  CHECK(r.out.empty());
}

TEST_CASE("rbs shield eval prints forbidden actions and fired rules per row") {
  const std::string dir = FreshTempDir("cli_shield");
  REQUIRE(RunRbs("rule add " + kLibrary + " --force --timeout-ms 300", dir).exit_code == 0);
  WriteFile(dir + "/obs.csv", kObsCsv);
  auto r = RunRbs("shield eval obs.csv --json", dir);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out == "[{\"row\": 0, \"forbidden\": [\"idle\", \"faster\"], \"fired\": "
                 "[\"rear_end.faster\", \"rear_end.idle\"]}, {\"row\": 1, \"forbidden\": "
                 "[\"lane_right\"], \"fired\": [\"no_lane.right\"]}]\n");
  r = RunRbs("shield eval obs.csv", dir);
  CHECK(r.out == "row 0: forbidden idle faster; fired rear_end.faster rear_end.idle\n"
                 "row 1: forbidden lane_right; fired no_lane.right\n");
  // The same with the rule file directly, no database.
  r = RunRbs("shield eval obs.csv --rules " + kLibrary + " --db none.db", dir);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("row 0: forbidden idle faster") == 0);
  // A row that breaks a domain invariant (no task flag) is refused: every action forbidden.
  WriteFile(dir + "/broken.csv",
            "ego.present,ego.vx,ego.cos_h\n"
            "1,25,1\n");
  r = RunRbs("shield eval broken.csv --json", dir);
  CHECK(r.exit_code == 0);
  CHECK(r.out == "[{\"row\": 0, \"forbidden\": [\"lane_left\", \"idle\", \"lane_right\", "
                 "\"faster\", \"slower\"], \"fired\": [], \"refused\": \"domain invariant "
                 "broken: 0 of task_highway, task_merge, task_ego_merge, task_intersection, "
                 "task_two_way, task_u_turn are 1; exactly one must be\"}]\n");
}

TEST_CASE("rbs log import and stats; import errors change nothing") {
  const std::string dir = FreshTempDir("cli_log");
  WriteFile(dir + "/obs.csv", kObsCsv);
  auto r = RunRbs("log import obs.csv --run r7", dir);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("imported 2 transitions into ./rbs.db") != std::string::npos);
  r = RunRbs("log stats --json", dir);
  CHECK(r.exit_code == 0);
  CHECK(r.out == "{\"tasks\": [{\"task\": \"imported\", \"seen\": 2, \"stored\": 2, "
                 "\"per_action\": {\"lane_left\": 0, \"idle\": 1, \"lane_right\": 0, "
                 "\"faster\": 1, \"slower\": 0}}], \"chunks\": 1, \"bytes\": 704}\n");
  WriteFile(dir + "/bad.csv", "action,ego.vx\nfaster,10\nfaster,100\n");
  r = RunRbs("log import bad.csv", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "error: bad.csv:3: column 'ego.vx': 100 is outside the feature's range "
                 "[-40, 40]\n");
  r = RunRbs("log stats", dir);
  CHECK(r.out.find("2 transitions stored in 1 chunks") != std::string::npos);
}

TEST_CASE("rbs rule and shield work on another domain with --schema FILE") {
  const std::string dir = FreshTempDir("cli_schema");
  WriteFile(dir + "/toy.json",
        "{\"name\": \"toy\", \"actions\": [\"go\", \"stop\"], \"features\": ["
        "{\"name\": \"me.speed\", \"type\": \"real\", \"lo\": 0, \"hi\": 50},"
        "{\"name\": \"cars.0.present\", \"type\": \"bool\", \"lo\": 0, \"hi\": 1},"
        "{\"name\": \"cars.0.x\", \"type\": \"real\", \"lo\": -100, \"hi\": 100},"
        "{\"name\": \"cars.1.present\", \"type\": \"bool\", \"lo\": 0, \"hi\": 1},"
        "{\"name\": \"cars.1.x\", \"type\": \"real\", \"lo\": -100, \"hi\": 100}]}");
  WriteFile(dir + "/toy.rules",
        "rule close \"a car just ahead\": forbid go when exists c in cars: c.x > 0 and "
        "c.x < me.speed\n");
  auto r = RunRbs("rule add toy.rules --schema toy.json --db toy.db", dir);
  INFO(r.out << r.err);
  CHECK(r.exit_code == 0);
  WriteFile(dir + "/obs.csv", "me.speed,cars.0.present,cars.0.x\n10,1,5\n10,1,20\n");
  r = RunRbs("shield eval obs.csv --schema toy.json --db toy.db", dir);
  CHECK(r.out == "row 0: forbidden go; fired close\nrow 1: forbidden (none)\n");
  // The database remembers its schema: the highway schema is refused.
  r = RunRbs("rule list --db toy.db", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("error: --db: 'toy.db' was created for schema 'toy'") == 0);
  r = RunRbs("rule list --schema missing.json --db toy.db", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("error: --schema: missing.json: cannot read file") == 0);
}

// A file may use another file's consts and defs through --prelude (the library's ego-frame
// helpers); without it, a missing def says where defs come from. Errors keep the user's lines.
TEST_CASE("rbs rule check --prelude reads a library's consts and defs, not its rules") {
  const std::string dir = FreshTempDir("cli_rule_prelude");
  WriteFile(dir + "/mine.rules",
            "# uses left_lane, lon, CAR_LEN and MARGIN of the library\n"
            "rule mine.left_close: forbid lane_left\n"
            "  when exists v in vehicles: left_lane(v) and abs(lon(v)) < CAR_LEN + MARGIN\n");
  auto r = RunRbs("rule check mine.rules", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "mine.rules:3:30: error: unknown function 'left_lane': it is not a feature, a "
                 "built-in or a def of this file; define it before its use ('def left_lane(...) "
                 "= ...'), or read another file's consts and defs first with --prelude FILE "
                 "(rbs rule check|add; docs/rules.md)\n");

  r = RunRbs("rule check --prelude " + kLibrary + " mine.rules", dir);
  INFO(r.err);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("rule mine.left_close (forbid lane_left): accept") == 0);
  CHECK(r.out.find("1 of 1 rules accepted") != std::string::npos);  // none of the library's

  // 'library' finds the expert library from any directory (here a temporary one).
  const auto lib = RunRbs("rule check --prelude library mine.rules", dir);
  CHECK(lib.exit_code == 0);
  CHECK(lib.out.find("rule mine.left_close (forbid lane_left): accept") == 0);

  // add stores the rule standalone: its canonical text carries the defs it uses.
  r = RunRbs("rule add --prelude " + kLibrary + " mine.rules", dir);
  CHECK(r.exit_code == 0);
  r = RunRbs("rule show mine.left_close", dir);
  CHECK(r.out.find("def left_lane(v) = ") != std::string::npos);
  CHECK(r.out.find("rule rear_end") == std::string::npos);

  // An error in the file is at its own line; a clash with the prelude names the file's line.
  WriteFile(dir + "/bad.rules", "const LANE_W = 3\nrule b: forbid idle when lon(v) > 1\n");
  r = RunRbs("rule check --prelude " + kLibrary + " bad.rules", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("bad.rules:1:1: error: duplicate name 'LANE_W'") == 0);
  CHECK(r.err.find("bad.rules:2:") != std::string::npos);

  r = RunRbs("rule check --prelude nothing.rules mine.rules", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("error: --prelude: nothing.rules: cannot read file") == 0);
}

// A logged transition, found by run, episode and step (what a false-positive example names),
// shown in the ego's frame with the rules of the base that fire there.
TEST_CASE("rbs log show prints a logged transition in the ego's frame with the firing rules") {
  const std::string dir = FreshTempDir("cli_log_show");
  WriteFile(dir + "/t.csv",
            "action,task,episode,step,ego.present,ego.vx,ego.cos_h,vehicles.0.present,"
            "vehicles.0.x,vehicles.0.y,vehicles.0.vx,vehicles.0.cos_h,obstacles.0.present,"
            "obstacles.0.x,obstacles.0.y,lane_left_exists,task_highway\n"
            "faster,highway,3,15,1,25,1,1,12,0.5,-5,1,1,80,-4,1,1\n"
            "idle,highway,3,16,1,25,1,0,0,0,0,0,0,0,0,1,1\n");
  REQUIRE(RunRbs("log import t.csv --run mine", dir).exit_code == 0);
  REQUIRE(RunRbs("rule add " + kLibrary + " --force --timeout-ms 300", dir).exit_code == 0);
  auto r = RunRbs("log show mine 3 15", dir);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("run mine episode 3 step 15, task highway, action faster (logged as safe)\n"
                   "ego: speed 25.0 m/s along its heading, heading 0.0 deg") == 0);
  CHECK(r.out.find("  vehicles.0   same         12.0      0.5       -5.0        0.0       0.0\n")
        != std::string::npos);
  CHECK(r.out.find("  obstacles.0  left         80.0     -4.0") != std::string::npos);
  CHECK(r.out.find("lanes beside: left\n") != std::string::npos);
  CHECK(r.out.find("  faster <- crossing.faster, rear_end.faster   (the action taken)\n") !=
        std::string::npos);
  CHECK(r.out.find("  lane_right <- no_lane.right\n") != std::string::npos);

  r = RunRbs("log show mine 3 16 --json", dir);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("\"action\": \"idle\"") != std::string::npos);
  CHECK(r.out.find("\"ego.vx\": 25") != std::string::npos);

  r = RunRbs("log show mine 3 17", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "error: no logged transition of run 'mine' at episode 3 step 17 in ./rbs.db "
                 "(rbs log runs lists the runs; the log keeps a sample)\n");
  r = RunRbs("log show mine three 17", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "error: EPISODE must be a non-negative integer, got \"three\"\n");
}
