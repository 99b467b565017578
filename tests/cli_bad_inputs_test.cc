// The bad-input catalogue (docs/bad-inputs.md): every row is a case here. Each runs the built
// `rbs` on one bad input, asserts the exact message the user gets and the exit code, and
// checks that nothing changed (the database file's bytes, or that no file was created).
#include <sys/mount.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <thread>

#include "tests/cli_run.h"
#include "tests/safety_util.h"

namespace rbs::test {
namespace {


std::string Repeat(const std::string& s, int n) {
  std::string out;
  out.reserve(s.size() * static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) out += s;
  return out;
}

// A directory with a database holding one rule, and the database's bytes (main file and WAL).
struct Fixture {
  std::string dir, db;
  std::string Bytes() const { return Slurp(db) + "|" + Slurp(db + "-wal"); }
};

Fixture MakeFixture(const std::string& name) {
  Fixture f;
  f.dir = FreshTempDir(name);
  f.db = f.dir + "/rbs.db";
  WriteFile(f.dir + "/good.rules", "rule good.one: forbid faster when ego.vx > 39\n");
  REQUIRE(RunRbs("rule add --db '" + f.db + "' '" + f.dir + "/good.rules'").exit_code == 0);
  return f;
}

// `rbs ARGS` must fail with exit 2 and exactly `message` on stderr, and leave the database
// as it was.
void ExpectRefused(const Fixture& f, const std::string& args, const std::string& message) {
  const std::string before = f.Bytes();
  const CliResult r = RunRbs(args, f.dir);
  INFO("rbs " << args);
  CHECK(r.exit_code == 2);
  CHECK(r.err == message);
  CHECK(f.Bytes() == before);
}

TEST_CASE("bad input: rule files", "[bad-input]") {
  const Fixture f = MakeFixture("bad_rule_files");
  struct Case {
    const char* file;
    std::string text;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"syntax.rules", "rule a: forbid faster when ego.vx >\n",
       "syntax.rules:2:1: error: expected a number, a name or '(', got end of file\n"},
      {"type.rules", "rule a: forbid faster when ego.vx and lane_left_exists\n",
       "type.rules:1:28: error: type mismatch: 'and' needs a condition, but 'ego.vx' is a "
       "number\n"},
      {"recursion.rules", "def f(x) = f(x) + 1\nrule a: forbid faster when f(ego.vx) > 3\n",
       "recursion.rules:1:12: error: recursion: def 'f' calls itself (f -> f); defs may not be "
       "recursive\n"},
      {"unknown_feature.rules", "rule a: forbid faster when ego.speed > 3\n",
       "unknown_feature.rules:1:32: error: unknown feature 'ego.speed' (ego has: present, x, y, "
       "vx, vy, cos_h, sin_h)\n"},
      {"unknown_action.rules", "rule a: forbid jump when ego.vx > 3\n",
       "unknown_action.rules:1:16: error: unknown action 'jump' (actions: lane_left, idle, "
       "lane_right, faster, slower)\n"},
      {"keyword_rule.rules", "rule forbid: forbid faster when ego.vx > 3\n",
       "keyword_rule.rules:1:6: error: expected a rule name after 'rule', got keyword "
       "'forbid'\n"},
      {"keyword_const.rules", "const when = 3\nrule a: forbid faster when ego.vx > 1\n",
       "keyword_const.rules:1:7: error: expected a constant name after 'const', got keyword "
       "'when'\n"},
      {"huge_exponent.rules", "rule a: forbid faster when ego.vx > 1e999999999\n",
       "huge_exponent.rules:1:37: error: number '1e999999999' is out of range: exponents go "
       "from -400 to 400\n"},
      {"tiny_exponent.rules", "rule a: forbid faster when ego.vx > 1e-401\n",
       "tiny_exponent.rules:1:37: error: number '1e-401' is out of range: exponents go from "
       "-400 to 400\n"},
      {"long_number.rules", "rule a: forbid faster when ego.vx > 1" + std::string(500, '0') + "\n",
       "long_number.rules:1:37: error: number '1000000000...' has 501 characters, more than "
       "400\n"},
      {"deep.rules",
       "rule a: forbid faster when " + Repeat("(", 40000) + "ego.vx > 3" + Repeat(")", 40000) +
           "\n",
       "deep.rules:1:284: error: the expression nests more than 256 levels deep (parentheses, "
       "operators, 'not', quantifiers); simplify it or split the rule\n"},
      {"nots.rules", "rule a: forbid faster when " + Repeat("not ", 100000) + "ego.vx > 3\n",
       "nots.rules:1:1052: error: the expression nests more than 256 levels deep (parentheses, "
       "operators, 'not', quantifiers); simplify it or split the rule\n"},
      {"nul.rules", std::string("rule a: forbid faster when ego.vx\0 > 3\n", 39),
       "nul.rules:1:34: error: unexpected byte 0x00 (NUL)\n"},
      {"utf8.rules", "rule a\xff\xfe: forbid faster when ego.vx > 3\n",
       "utf8.rules:1:7: error: unexpected byte 0xff (not ASCII; names and operators are "
       "ASCII)\n"},
      {"empty.rules", "# nothing here\n",
       "error: empty.rules holds no rules (a rule starts with 'rule NAME:'); nothing was "
       "added\n"},
      // 10 MB: comments, then an unfinished rule.
      {"big.rules",
       Repeat("# " + std::string(97, 'x') + "\n", 105000) + "rule a: forbid faster when\n",
       "big.rules:105002:1: error: expected a number, a name or '(', got end of file\n"},
  };
  for (const Case& c : cases) {
    WriteFile(f.dir + "/" + c.file, c.text);
    ExpectRefused(f, "rule add --db rbs.db " + std::string(c.file), c.message);
  }
  // 10 MB of 200,000 valid rules: refused before any solver work, with the count.
  std::string many;
  for (int i = 0; i < 200000; ++i) {
    many += "rule many" + std::to_string(i) + ": forbid faster when ego.vx > " +
            std::to_string(i % 30) + ".5\n";
  }
  WriteFile(f.dir + "/many.rules", many);
  ExpectRefused(f, "rule add --db rbs.db many.rules",
                "error: many.rules holds 200000 rules; rbs rule add takes at most 10000 per "
                "file (split it); nothing was added\n");
  ExpectRefused(f, "rule add --db rbs.db missing.rules",
                "error: missing.rules: cannot read file (No such file or directory)\n");
  ExpectRefused(f, "rule add --db rbs.db .",
                "error: .: is a directory, not a file\n");
}

TEST_CASE("bad input: a huge or tiny number that is in range is a value, not an error",
          "[bad-input]") {
  const Fixture f = MakeFixture("bad_rule_numbers");
  // 1e-400 is an exact rational just above 0: a valid rule (its double is 0, within margin).
  WriteFile(f.dir + "/tiny.rules", "rule b: forbid faster when ego.vx > 1e-400\n");
  const CliResult tiny = RunRbs("rule check --db rbs.db tiny.rules", f.dir);
  CHECK(tiny.exit_code == 0);
  CHECK(tiny.out.find("rule b (forbid faster): accept") != std::string::npos);
  // (ego.vx + 1e6) - 1e6 loses a few bits to rounding, not the answer: a valid rule.
  WriteFile(f.dir + "/mild.rules", "rule c: forbid faster when (ego.vx + 1e6) - 1e6 > 10\n");
  CHECK(RunRbs("rule check --db rbs.db mild.rules", f.dir).exit_code == 0);
  const CliResult list = RunRbs("rule list --db rbs.db", f.dir);
  CHECK(list.out.find("1 rule\n") != std::string::npos);
}

TEST_CASE("bad input: rules the compiled shield cannot evaluate in doubles are refused",
          "[bad-input]") {
  // Issue 28, finding 1: the verifier reasons in exact rationals, the shield in doubles. A
  // constant past double, a value that overflows for features in range, or a comparison that
  // rounding decides would make the shield that runs differ from the one proven.
  const Fixture f = MakeFixture("bad_rule_ranges");
  struct Case {
    const char* file;
    const char* when;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"huge.rules", "ego.vx > 1e400",
       "huge.rules:1:28: error: rule 'a': '1e+400' is past the double range (about 1.8e308): "
       "the compiled shield cannot hold it\n"},
      {"huge390.rules", "ego.vx > 1e390",
       "huge390.rules:1:28: error: rule 'a': '1e+390' is past the double range (about "
       "1.8e308): the compiled shield cannot hold it\n"},
      {"overflow.rules", "(ego.vx * 1e200) * 1e200 > 1",
       "overflow.rules:1:29: error: rule 'a': '((ego.vx * 1e+200) * 1e+200)' overflows "
       "double: its operands reach 4e+201 and 1e+200 for features in their ranges, and the "
       "result is past the double range (about 1.8e308), where the compiled shield would "
       "compute inf or nan\n"},
      {"powers.rules", "ego.x ^ 8 * 1e280 - ego.y ^ 8 > 0",
       "powers.rules:1:28: error: rule 'a': '((ego.x^8) * 1e+280)' overflows double: its "
       "operands reach 2.56e+34 and 1e+280 for features in their ranges, and the result is "
       "past the double range (about 1.8e308), where the compiled shield would compute inf or "
       "nan\n"},
      {"cancel.rules", "(ego.vx + 1e20) - 1e20 > 10",
       "cancel.rules:1:29: error: rule 'a': '(((ego.vx + 1e+20) - 1e+20) > 10)' is decided by "
       "rounding: its double evaluation is uncertain by up to 4.44e+04, not small against the "
       "values compared (at most 10 for features in their ranges): cancellation or underflow "
       "leaves rounding as the answer; write it without the huge or tiny intermediate "
       "values\n"},
      {"underflow.rules", "ego.vx * 1e-320 > 1e-321",
       "underflow.rules:1:28: error: rule 'a': '((ego.vx * ~1e-320) > ~1e-321)' is decided by "
       "rounding: its double evaluation is uncertain by up to 8.2e-299, not small against the "
       "values compared (at most 0 for features in their ranges): cancellation or underflow "
       "leaves rounding as the answer; write it without the huge or tiny intermediate "
       "values\n"},
  };
  for (const Case& c : cases) {
    WriteFile(f.dir + "/" + c.file, std::string("rule a: forbid faster when ") + c.when + "\n");
    ExpectRefused(f, "rule add --db rbs.db " + std::string(c.file), c.message);
    ExpectRefused(f, "rule add --force --db rbs.db " + std::string(c.file), c.message);
    ExpectRefused(f, "rule check --db rbs.db " + std::string(c.file), c.message);
  }
}

TEST_CASE("bad input: scenes", "[bad-input]") {
  const std::string dir = FreshTempDir("bad_scenes");
  const std::string ego = R"({"role": "ego", "lane": ["0", "1", 0], "speed": 20})";
  struct Case {
    const char* file;
    std::string text;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"notjson.json", R"({"scenario": "straight", "vehicles": [)",
       "notjson.json: line 1, column 39: unexpected end of input"},
      {"noego.json",
       R"({"scenario": "straight", "vehicles": [{"role": "idm", "lane": ["0", "1", 0], "speed": 20}]})",
       "noego.json: $.vehicles: no vehicle has role \"ego\" (exactly one must)"},
      {"scenario.json", R"({"scenario": "moon", "vehicles": [)" + ego + "]}",
       "scenario.json: $.scenario: must be one of straight, highway, merge, ego_merge, "
       "intersection, two_way, u_turn"},
      {"lane.json",
       R"({"scenario": "straight", "vehicles": [{"role": "ego", "lane": ["0", "7", 0], "speed": 20}]})",
       "lane.json: $.vehicles[0].lane: unknown lane [\"0\", \"7\", 0] on scenario straight"},
      {"speed.json",
       R"({"scenario": "straight", "vehicles": [{"role": "ego", "lane": ["0", "1", 0], "speed": 1e308}]})",
       "speed.json: $.vehicles[0].speed: must be a finite number in [-1e9, 1e9], got 1e+308"},
      {"overflow.json",
       R"({"scenario": "straight", "vehicles": [{"role": "ego", "lane": ["0", "1", 0], "speed": 1e999}]})",
       "overflow.json: line 1, column 87: number 1e999 is out of range (beyond +-1.8e308)"},
      {"type.json",
       R"({"scenario": "straight", "vehicles": [{"role": "ego", "lane": ["0", "1", 0], "speed": "fast"}]})",
       "type.json: $.vehicles[0].speed: must be a number, got a string"},
      {"action.json", R"({"scenario": "straight", "vehicles": [)" + ego + R"(], "actions": ["JUMP"]})",
       "action.json: $.actions[0]: must be LANE_LEFT, IDLE, LANE_RIGHT, FASTER or SLOWER"},
      {"deep.json", Repeat("[", 100000) + Repeat("]", 100000),
       "deep.json: line 1, column 65: nesting deeper than 64 levels"},
      {"nul.json", std::string(R"({"scenario": "straight", "vehicles": [{"role": "ego)") +
                       std::string(1, '\0') + R"(", "lane": ["0", "1", 0], "speed": 20}]})",
       "nul.json: line 1, column 52: unexpected byte 0x00"},
      {"utf8.json", "{\"scenario\": \"str\xff\", \"vehicles\": []}",
       "utf8.json: line 1, column 18: invalid UTF-8 in a string"},
  };
  for (const Case& c : cases) {
    WriteFile(dir + "/" + c.file, c.text);
    const CliResult r = RunRbs(std::string("sim replay ") + c.file + " --trace t.csv", dir);
    INFO(c.file);
    CHECK(r.exit_code == 2);
    CHECK(r.err == "error: " + c.message + "\n");
    CHECK_FALSE(std::filesystem::exists(dir + "/t.csv"));  // nothing written
  }
}

TEST_CASE("bad input: CSV files for rbs log import and rbs shield eval", "[bad-input]") {
  const Fixture f = MakeFixture("bad_csv");
  struct Case {
    const char* file;
    std::string text;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"nan.csv", "action,ego.vx\nfaster,nan\n",
       "nan.csv:2: column 'ego.vx': 'nan' is not a number"},
      {"inf.csv", "action,ego.vx\nfaster,inf\n",
       "inf.csv:2: column 'ego.vx': 'inf' is not a number"},
      {"range.csv", "action,ego.vx\nfaster,41\n",
       "range.csv:2: column 'ego.vx': 41 is outside the feature's range [-40, 40]"},
      {"missing_action.csv", "ego.vx\n3\n",
       "missing_action.csv:1: no 'action' column: every row needs the action taken, by name "
       "(lane_left idle lane_right faster slower)"},
      {"extra_column.csv", "action,ego.vx,ego.colour\nfaster,3,red\n",
       "extra_column.csv:1: unknown column 'ego.colour': columns are the schema's feature names, "
       "action, task, episode, step"},
      {"short_row.csv", "action,ego.vx,ego.vy\nfaster,3\n",
       "short_row.csv:2: expected 3 fields (as in the header), got 2"},
      {"long_row.csv", "action,ego.vx\nfaster,3,4\n",
       "long_row.csv:2: expected 2 fields (as in the header), got 3"},
      {"action.csv", "action,ego.vx\n0,3\n",
       "action.csv:2: column 'action': '0' is not an action (lane_left, idle, lane_right, "
       "faster, slower)"},
      // Decimal numbers only (issue 28): strtod alone read these as 16.
      {"hex.csv", "action,ego.vx\nfaster,0x10\n",
       "hex.csv:2: column 'ego.vx': '0x10' is not a number"},
      {"hexfloat.csv", "action,ego.vx\nfaster,0x1p4\n",
       "hexfloat.csv:2: column 'ego.vx': '0x1p4' is not a number"},
      {"nul.csv", std::string("action,ego.vx\nfaster,1\0" "2\n", 25),
       "nul.csv:2: unexpected byte 0x00 (NUL); a CSV file is text"},
      {"long_cell.csv", "action,ego.vx\nfaster," + std::string(1000000, '1') + "\n",
       "long_cell.csv:2: column 'ego.vx': '1111111111111111111111111111111111111...' is out of "
       "range"},
      {"long_name.csv", "action," + std::string(1000000, 'x') + "\nfaster,1\n",
       "long_name.csv:1: unknown column 'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx...': columns are "
       "the schema's feature names, action, task, episode, step"},
  };
  for (const Case& c : cases) {
    WriteFile(f.dir + "/" + c.file, c.text);
    ExpectRefused(f, std::string("log import --db rbs.db ") + c.file,
                  "error: " + c.message + "\n");
  }
  // A UTF-8 byte-order mark (spreadsheets write one) is skipped, not part of 'action'.
  WriteFile(f.dir + "/bom.csv", "\xEF\xBB\xBF" "action,ego.vx\nfaster,3\n");
  const CliResult bom = RunRbs("log import --db rbs.db bom.csv", f.dir);
  CHECK(bom.exit_code == 0);
  CHECK(bom.out.find("imported 1 transitions") != std::string::npos);
  WriteFile(f.dir + "/obs_hex.csv", "ego.vx,vehicles.0.present,vehicles.0.x\n0x10,1,10\n");
  ExpectRefused(f, "shield eval --db rbs.db obs_hex.csv",
                "error: obs_hex.csv:2: column 'ego.vx': '0x10' is not a number\n");
  // The shield is never given a NaN or an infinity from a file: the CSV reader refuses it.
  WriteFile(f.dir + "/obs_nan.csv", "ego.vx,vehicles.0.present,vehicles.0.x\nnan,1,10\n");
  ExpectRefused(f, "shield eval --db rbs.db obs_nan.csv",
                "error: obs_nan.csv:2: column 'ego.vx': 'nan' is not a number\n");
  WriteFile(f.dir + "/obs_inf.csv", "ego.vx,vehicles.0.present,vehicles.0.x\n3,1,-inf\n");
  ExpectRefused(f, "shield eval --db rbs.db obs_inf.csv",
                "error: obs_inf.csv:2: column 'vehicles.0.x': '-inf' is not a number\n");
}

TEST_CASE("bad input: command-line flags", "[bad-input]") {
  const Fixture f = MakeFixture("bad_flags");
  ExpectRefused(f, "rule add --db rbs.db --timeout-ms abc good.rules",
                "error: --timeout-ms must be an integer in [10, 3600000], got \"abc\"\n");
  ExpectRefused(f, "rule add --db rbs.db --timeout-ms 0 good.rules",
                "error: --timeout-ms must be an integer in [10, 3600000], got \"0\"\n");
  ExpectRefused(f, "rule add --db rbs.db --bogus good.rules",
                "error: unknown option --bogus for 'rbs rule add' (see rbs rule add --help)\n");
  ExpectRefused(f, "rule add good.rules --db", "error: --db needs a value\n");
  ExpectRefused(f, "rule add --db rbs.db", "error: missing argument FILE for 'rbs rule add'\n");
  ExpectRefused(f, "rule add --db rbs.db good.rules more.rules",
                "error: unexpected argument \"more.rules\" for 'rbs rule add'\n");
  ExpectRefused(f, "rule add --db rbs.db --incident 99 good.rules",
                "error: --incident 99: no such incident in rbs.db\n");
  ExpectRefused(f, "rule check --db rbs.db --fp-max-rate nan good.rules",
                "error: --fp-max-rate must be a number in [0, 1], got \"nan\"\n");
  ExpectRefused(f, "train --env cartpole --steps -3 --out run",
                "error: --steps must be a positive integer, got \"-3\"\n");
  ExpectRefused(f, "train --env cartpole --steps 1e9999 --out run",
                "error: --steps must be a positive integer, got \"1e9999\"\n");
  ExpectRefused(f, "train --env cartpole --seed abc --out run",
                "error: --seed must be an unsigned 64-bit integer, got \"abc\"\n");
  ExpectRefused(f, "sim run --episodes 99999999999999999999",
                "error: --episodes must be an integer in [1, 1000000], got "
                "\"99999999999999999999\"\n");
  CHECK_FALSE(std::filesystem::exists(f.dir + "/run"));
}

// Issue 28: training inputs, locks, ids, paths that are directories, references.
TEST_CASE("bad input: rbs train --rules, --config, --out; ids, directories, references",
          "[bad-input]") {
  const Fixture f = MakeFixture("bad_issue28");
  const auto no_run = [&] { return !std::filesystem::exists(f.dir + "/run"); };
  // --rules goes through the checks of rbs rule add: a tautology is refused, nothing trained.
  WriteFile(f.dir + "/taut.rules",
            "rule taut: forbid lane_left, idle, lane_right, faster, slower when true\n");
  ExpectRefused(f, "train --algo ppo-rs --mae none --rules taut.rules --db rbs.db "
                   "--env highway --steps 1024 --out run",
                "error: --rules taut.rules: rule 'taut' was rejected (tautology: the condition "
                "holds in every state of the schema's domain, so it forbids lane_left, idle, "
                "lane_right, faster, slower everywhere); nothing was trained (rbs rule check "
                "prints the report; --force commits it, recorded as forced)\n");
  CHECK(no_run());
  // A name that is active with another condition: both texts.
  WriteFile(f.dir + "/clash.rules", "rule good.one: forbid faster when ego.vx > 3\n");
  ExpectRefused(f, "train --algo ppo-rs --mae none --rules clash.rules --db rbs.db "
                   "--env highway --steps 1024 --out run",
                "error: --rules clash.rules: rule 'good.one' is active in rbs.db with another "
                "text (base: \"rule good.one: forbid faster when ego.vx > 39\"; file: \"rule "
                "good.one: forbid faster when ego.vx > 3\"); retire it or rename the file's "
                "rule\n");
  CHECK(no_run());
  ExpectRefused(f, "train --env cartpole --steps 512 --force --out run",
                "error: --force needs --rules FILE (it forces that file's rules)\n");
  // --config keys that config.txt writes are honoured or refused, never replaced.
  WriteFile(f.dir + "/seed.cfg", "seed = 5\n");
  ExpectRefused(f, "train --env cartpole --steps 512 --seed 7 --config seed.cfg --out run",
                "error: --config seed.cfg: seed = 5 differs from --seed 7 (give it in one "
                "place)\n");
  WriteFile(f.dir + "/envs.cfg", "num_envs = 0\n");
  ExpectRefused(f, "train --env cartpole --steps 512 --config envs.cfg --out run",
                "error: --config envs.cfg: num_envs = 0 is not in [1, 4096]\n");
  CHECK(no_run());
  // Ids past INT64_MAX are not clamped to it.
  ExpectRefused(f, "incident show 99999999999999999999 --db rbs.db",
                "error: incident id N must be a positive integer up to 9223372036854775807, "
                "got \"99999999999999999999\"\n");
  // A directory where a file belongs.
  std::filesystem::create_directories(f.dir + "/adir");
  ExpectRefused(f, "rule list --db adir", "error: --db: 'adir' is a directory, not a database "
                                          "file\n");
  ExpectRefused(f, "eval --policy adir --env cartpole --episodes 1",
                "error: policy file \"adir\" is a directory, not a file\n");
  // An empty reference trace is an input error (exit 2), not a difference (exit 1).
  WriteFile(f.dir + "/empty.csv", "");
  ExpectRefused(f, "sim replay '" + std::string(RBS_SOURCE_DIR) +
                       "/examples/scenes/straight.json' --trace t.csv --compare empty.csv",
                "error: --compare empty.csv: the reference trace is empty (expected a header "
                "row, then one row per vehicle per step, as --trace writes)\n");
  CHECK_FALSE(std::filesystem::exists(f.dir + "/t.csv"));
}

TEST_CASE("bad input: a second rbs train into the same --out is refused, naming the first",
          "[bad-input]") {
  const std::string dir = FreshTempDir("bad_train_lock");
  Child first = SpawnRbs({"train", "--env", "cartpole", "--steps", "5000000", "--quiet",
                          "--out", "run"}, dir + "/first.log", dir);
  // Wait until the first holds the lock (it writes its pid into run/.lock).
  const std::string pid = "pid " + std::to_string(first.pid) + "\n";
  for (int i = 0; i < 400 && (Slurp(dir + "/run/.lock") != pid ||
                              Slurp(dir + "/run/progress.csv").empty()); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  REQUIRE(Slurp(dir + "/run/.lock") == pid);
  const std::string config = Slurp(dir + "/run/config.txt");
  const CliResult second = RunRbs("train --env cartpole --steps 512 --seed 9 --out run", dir);
  CHECK(second.exit_code == 2);
  CHECK(second.err == "error: --out run: another rbs process (pid " +
                          std::to_string(first.pid) +
                          ") is writing into this folder; wait for it or choose another --out\n");
  CHECK(Slurp(dir + "/run/config.txt") == config);  // the first run's files are its own
  Kill(&first);
}

TEST_CASE("bad input: database files", "[bad-input]") {
  const Fixture f = MakeFixture("bad_db");
  // Move everything into the main file so that copies are whole without the WAL.
  REQUIRE(RunRbs("rule list --db rbs.db", f.dir).exit_code == 0);
  const std::string whole = Slurp(f.db);
  REQUIRE(whole.size() > 200000);
  struct Case {
    const char* file;
    std::string bytes;
    std::string message;  // after "error: --db: "
  };
  std::string newer = whole;
  // user_version: 4 bytes big-endian at offset 60 of the header.
  newer[60] = 0;
  newer[61] = 0;
  newer[62] = 0;
  newer[63] = 99;
  const std::vector<Case> cases = {
      {"truncated.db", whole.substr(0, 70000),
       "'truncated.db' is damaged or truncated (database disk image is malformed); restore it "
       "from a backup"},
      {"newer.db", newer,
       "'newer.db' was written by a newer rbs (store version 99; this rbs reads versions up to "
       "3)"},
      {"text.db", Repeat("hello, this is text and not a database at all\n", 40),
       "'text.db' is not an rbs database (file is not a database)"},
  };
  for (const Case& c : cases) {
    WriteFile(f.dir + "/" + c.file, c.bytes);
    for (const std::string& cmd : {std::string("rule list --db "), std::string("rule add --db "),
                                   std::string("log stats --db ")}) {
      const std::string args = cmd + c.file + (cmd.find("add") != std::string::npos ? " good.rules" : "");
      const CliResult r = RunRbs(args, f.dir);
      INFO(args);
      CHECK(r.exit_code == 2);
      CHECK(r.err == "error: --db: " + c.message + "\n");
      CHECK(Slurp(f.dir + "/" + c.file) == c.bytes);  // not repaired, not overwritten
    }
  }
}

// A tmpfs mounted at `dir` (root only); false with a reason when it cannot be mounted.
bool MountTmpfs(const std::string& dir, const std::string& options, std::string* why) {
  std::filesystem::create_directories(dir);
  if (::mount("tmpfs", dir.c_str(), "tmpfs", 0, options.c_str()) != 0) {
    *why = std::string("cannot mount a tmpfs at ") + dir + ": " + std::strerror(errno);
    return false;
  }
  return true;
}

TEST_CASE("bad input: a read-only directory and a full disk", "[bad-input]") {
  // Mounts a failed earlier run may have left behind (FreshTempDir cannot remove them).
  for (const char* m : {"/bad_disk/ro", "/bad_disk/full"}) {
    ::umount2((std::string(RBS_TEST_TMP) + m).c_str(), MNT_DETACH);
  }
  const Fixture f = MakeFixture("bad_disk");
  REQUIRE(RunRbs("rule list --db rbs.db", f.dir).exit_code == 0);  // checkpointed into rbs.db
  const std::string whole = Slurp(f.db);
  WriteFile(f.dir + "/more.rules", "rule more.a: forbid idle when ego.vx > 30\n"
                               "rule more.b: forbid slower when ego.vx < 1\n");
  std::string why;
  const std::string ro = f.dir + "/ro";
  if (!MountTmpfs(ro, "size=4m", &why)) {
    WARN("skipped: " << why);
    return;
  }
  std::filesystem::copy_file(f.db, ro + "/rbs.db");
  REQUIRE(::mount("tmpfs", ro.c_str(), "tmpfs", MS_REMOUNT | MS_RDONLY, "size=4m") == 0);
  // Reading works (immutable: nobody can change it there); writing is refused up front.
  const CliResult list = RunRbs("rule list --db ro/rbs.db", f.dir);
  CHECK(list.exit_code == 0);
  CHECK(list.out.find("good.one") != std::string::npos);
  CHECK(RunRbs("rule add --db ro/rbs.db more.rules", f.dir).err ==
        "error: --db: cannot write 'ro/rbs.db': Read-only file system\n");
  CHECK(RunRbs("rule add --db ro/new.db more.rules", f.dir).err ==
        "error: --db: cannot write 'ro/new.db': its directory 'ro' is not writable (Read-only "
        "file system; the database keeps its write-ahead log beside it)\n");
  CHECK(Slurp(ro + "/rbs.db") == whole);
  CHECK_FALSE(std::filesystem::exists(ro + "/new.db"));
  ::umount(ro.c_str());

  // A full disk: the commit fails, the file keeps its bytes and its one rule.
  const std::string full = f.dir + "/full";
  if (!MountTmpfs(full, "size=4m", &why)) {
    WARN("skipped the full disk: " << why);
    return;
  }
  std::filesystem::copy_file(f.db, full + "/rbs.db");
  {
    // Fill all but 200 KB: enough to open (the WAL index), not for a 64 KB-page commit.
    const auto space = std::filesystem::space(full);
    std::ofstream filler(full + "/filler", std::ios::binary);
    const std::string block(1024, 'x');
    for (std::uintmax_t n = 0; n + 200 * 1024 < space.available; n += block.size()) {
      filler << block;
    }
  }
  const CliResult add = RunRbs("rule add --db full/rbs.db more.rules", f.dir);
  CHECK(add.exit_code == 2);
  CHECK(add.err == "error: cannot commit to '" + std::filesystem::absolute(full).string() +
                       "/rbs.db': database or disk is full (nothing was changed; free some space "
                       "and retry)\n");
  CHECK(Slurp(full + "/rbs.db") == whole);
  std::filesystem::remove(full + "/filler");
  const CliResult after = RunRbs("rule list --db full/rbs.db", f.dir);
  CHECK(after.out.find("1 rule\n") != std::string::npos);
  ::umount(full.c_str());
}

TEST_CASE("bad input: a solver worker that never answers gives unknown within the bound",
          "[bad-input]") {
  const Fixture f = MakeFixture("bad_solver");
  WriteFile(f.dir + "/r.rules", "rule r: forbid idle when ego.vx > 30\n");
  const std::string before = f.Bytes();
  const auto start = std::chrono::steady_clock::now();
  // --timeout-ms 10: the watchdog is max(3 x 10, 10 + 2000) = 2010 ms.
  ::setenv("RBS_TEST_SOLVER_HANG", "1", 1);  // the first check's worker sleeps
  const CliResult r = RunRbs("rule check --db rbs.db --timeout-ms 10 r.rules", f.dir);
  ::unsetenv("RBS_TEST_SOLVER_HANG");
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  INFO(r.out << r.err);
  CHECK(r.exit_code == 1);  // needs review: a check came back unknown
  CHECK(r.out.find("rule r (forbid idle): review") != std::string::npos);
  CHECK(r.out.find("watchdog: the solver worker gave no answer within 2010 ms; it was killed "
                   "and restarted") != std::string::npos);
  CHECK(seconds < 60);
  CHECK(f.Bytes() == before);
}

}  // namespace
}  // namespace rbs::test
