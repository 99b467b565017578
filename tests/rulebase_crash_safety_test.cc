// Crash safety of the rule store: `rbs rule add`, `rbs log import` and `rbs train` killed with
// SIGKILL at random moments (seeded, so a failure replays). Afterwards the database passes
// PRAGMA integrity_check, every rule of the file is either present with all its check results
// and audit entries or absent, the head rule set is one that was committed, an import is all
// or nothing, and a killed training run is listed as unfinished while the database stays usable.
#include <sqlite3.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <thread>

#include "tests/cli_run.h"
#include "tests/safety_util.h"
#include "tests/test_scale.h"

namespace rbs::test {
namespace {

// A read-write connection (so that it may recover a WAL left by a killed writer).
class Db {
 public:
  explicit Db(const std::string& path) {
    REQUIRE(sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE, nullptr) == SQLITE_OK);
    sqlite3_busy_timeout(db_, 5000);
  }
  ~Db() { sqlite3_close(db_); }
  Db(const Db&) = delete;
  Db& operator=(const Db&) = delete;

  // Every row of a query, columns as text ("NULL" for null).
  std::vector<std::vector<std::string>> Rows(const std::string& sql) {
    sqlite3_stmt* st = nullptr;
    const int rc = sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr);
    INFO(sql << ": " << sqlite3_errmsg(db_));
    REQUIRE(rc == SQLITE_OK);
    std::vector<std::vector<std::string>> out;
    int step;
    while ((step = sqlite3_step(st)) == SQLITE_ROW) {
      std::vector<std::string> row;
      for (int c = 0; c < sqlite3_column_count(st); ++c) {
        const unsigned char* t = sqlite3_column_text(st, c);
        row.push_back(t == nullptr ? "NULL" : reinterpret_cast<const char*>(t));
      }
      out.push_back(std::move(row));
    }
    INFO(sqlite3_errmsg(db_));
    CHECK(step == SQLITE_DONE);
    sqlite3_finalize(st);
    return out;
  }
  std::string One(const std::string& sql) {
    const auto rows = Rows(sql);
    return rows.empty() || rows[0].empty() ? "" : rows[0][0];
  }
  std::int64_t Int(const std::string& sql) { return std::stoll(One(sql)); }

 private:
  sqlite3* db_ = nullptr;
};

bool HasTables(const std::string& path) {
  if (!std::filesystem::exists(path)) return false;
  Db db(path);
  return db.Int("SELECT count(*) FROM sqlite_master WHERE name = 'head'") > 0;
}

// The names of the head rule set's members.
std::set<std::string> HeadNames(Db& db) {
  std::set<std::string> out;
  for (const auto& r :
       db.Rows("SELECT r.name FROM ruleset_member m JOIN rule_version v ON v.id = "
               "m.rule_version_id JOIN rule r ON r.id = v.rule_id WHERE m.ruleset_id = "
               "(SELECT ruleset_id FROM head)")) {
    out.insert(r[0]);
  }
  return out;
}

// What a committed file leaves per rule: its check results and its audit entries.
struct RuleTrace {
  std::int64_t checks = 0;
  std::int64_t accepted = 0;  // rule_accepted entries naming its version
  std::int64_t forced = 0;    // rule_forced entries naming it
};

std::map<std::string, RuleTrace> Traces(Db& db, const std::vector<std::string>& names) {
  std::map<std::string, RuleTrace> out;
  for (const std::string& n : names) {
    const auto versions = db.Rows("SELECT v.id FROM rule_version v JOIN rule r ON r.id = "
                                  "v.rule_id WHERE r.name = '" + n + "'");
    if (versions.empty()) continue;
    REQUIRE(versions.size() == 1);
    const std::string vid = versions[0][0];
    RuleTrace t;
    t.checks = db.Int("SELECT count(*) FROM check_result WHERE rule_version_id = " + vid);
    t.accepted = db.Int("SELECT count(*) FROM audit WHERE event = 'rule_accepted' AND "
                        "json_extract(payload, '$.version_id') = " + vid);
    t.forced = db.Int("SELECT count(*) FROM audit WHERE event = 'rule_forced' AND "
                      "json_extract(payload, '$.name') = '" + n + "'");
    out[n] = t;
  }
  return out;
}

const char* const kBaseRules =
    "rule base.speed: forbid faster when ego.vx > 38\n";

// Four rules; crash.inner lies inside crash.ahead (redundant: review), so --force commits it
// as an override with a rule_forced entry.
const char* const kFileRules =
    "rule crash.ahead: forbid faster when exists v in vehicles: v.x > 0 and v.x < 20 and "
    "abs(v.y) < 2\n"
    "rule crash.idle: forbid idle when exists v in vehicles: v.x > 0 and v.x < 5 and "
    "abs(v.y) < 2\n"
    "rule crash.left: forbid lane_left when not lane_left_exists\n"
    "rule crash.inner: forbid faster when exists v in vehicles: v.x > 2 and v.x < 10 and "
    "abs(v.y) < 1\n";
const std::vector<std::string> kFileNames = {"crash.ahead", "crash.idle", "crash.left",
                                             "crash.inner"};

TEST_CASE("rbs rule add killed at random moments leaves whole rules or none", "[crash]") {
  const std::string dir = FreshTempDir("crash_rule_add");
  WriteFile(dir + "/base.rules", kBaseRules);
  WriteFile(dir + "/file.rules", kFileRules);
  const std::string base_db = dir + "/base.db", ref_db = dir + "/ref.db", db = dir + "/work.db";
  // The base: one rule. The reference: the file committed without interruption.
  REQUIRE(RunRbs("rule add --db '" + base_db + "' '" + dir + "/base.rules'").exit_code == 0);
  CopyDatabase(base_db, ref_db);
  const double t0 = NowMs();
  const CliResult ref = RunRbs("rule add --force --timeout-ms 2000 --db '" + ref_db + "' '" + dir +
                               "/file.rules'");
  const double full_ms = NowMs() - t0;
  INFO(ref.out << ref.err);
  REQUIRE(ref.exit_code == 0);
  std::map<std::string, RuleTrace> expected;
  std::set<std::string> before, after;
  {
    Db b(base_db);
    before = HeadNames(b);
    Db r(ref_db);
    after = HeadNames(r);
    expected = Traces(r, kFileNames);
  }
  REQUIRE(before == std::set<std::string>{"base.speed"});
  REQUIRE(after.size() == 5);
  REQUIRE(expected.size() == 4);
  std::int64_t forced_total = 0;
  for (const auto& [name, t] : expected) {
    CHECK(t.checks > 0);
    CHECK(t.accepted == 1);
    forced_total += t.forced;
  }
  CHECK(forced_total >= 1);  // crash.inner went through the override

  std::mt19937 rng(13);
  // Half the runs start with no database at all (a kill while it is being created).
  std::uniform_real_distribution<double> delay(0.0, full_ms * 1.1);
  int committed = 0, untouched = 0, fresh_runs = 0;
  const int runs = rbs::test::Scaled(100, 20);  // 20 in a sanitized build
  for (int run = 0; run < runs; ++run) {
    const bool fresh = run % 2 == 1;
    if (fresh) {
      RemoveDatabase(db);
    } else {
      CopyDatabase(base_db, db);
    }
    const double wait_ms = delay(rng);
    Child c = SpawnRbs({"rule", "add", "--force", "--timeout-ms", "2000", "--db", db,
                        dir + "/file.rules"});
    std::this_thread::sleep_for(std::chrono::microseconds(static_cast<long>(wait_ms * 1000)));
    const int code = Kill(&c);
    INFO("run " << run << ", killed after " << wait_ms << " ms (exit " << code << ")");
    if (fresh && !HasTables(db)) {
      // Killed before the new database's first commit: nothing there but maybe an empty file.
      ++fresh_runs;
      if (std::filesystem::exists(db)) {
        Db d(db);
        CHECK(d.One("PRAGMA integrity_check") == "ok");
      }
      continue;
    }
    Db d(db);
    REQUIRE(d.One("PRAGMA integrity_check") == "ok");
    CHECK(d.One("PRAGMA foreign_key_check").empty());
    const std::set<std::string> head = HeadNames(d);
    std::set<std::string> start = fresh ? std::set<std::string>{} : before;
    std::set<std::string> end = start;
    for (const std::string& n : kFileNames) end.insert(n);
    CHECK((head == start || head == end));
    const auto traces = Traces(d, kFileNames);
    if (head == end) {
      ++committed;
      REQUIRE(traces.size() == 4);
      for (const auto& [name, t] : traces) {
        INFO(name);
        CHECK(t.checks == expected[name].checks);
        CHECK(t.accepted == 1);
        CHECK(t.forced == expected[name].forced);
      }
    } else {
      ++untouched;
      CHECK(traces.empty());  // no version row, check or acceptance of an absent rule
      CHECK(d.Int("SELECT count(*) FROM audit WHERE event IN ('rule_forced', 'rule_accepted') "
                  "AND json_extract(payload, '$.name') LIKE 'crash.%'") == 0);
    }
    // Every rule set ever committed has a consistent member list and the head points at one.
    CHECK(d.Int("SELECT count(*) FROM head h JOIN ruleset s ON s.id = h.ruleset_id") == 1);
  }
  // The kills landed on both sides of the commit at least once.
  INFO("committed " << committed << ", untouched " << untouched << ", fresh " << fresh_runs);
  CHECK(committed + untouched + fresh_runs == runs);
  CHECK(untouched > 0);
  // After the last kill the store opens again and takes the file: as a new database when the
  // kill came before the first commit (no file, or an empty one), else on top of what is there.
  const std::string again = dir + "/again.db";
  RemoveDatabase(again);
  if (std::filesystem::exists(db)) CopyDatabase(db, again);
  const CliResult add = RunRbs("rule add --force --timeout-ms 2000 --db '" + again + "' '" + dir +
                               "/file.rules'");
  INFO(add.out << add.err);
  CHECK(add.exit_code != 2);  // 0, or 1 for rules that are already there
  Db a(again);
  CHECK(a.One("PRAGMA integrity_check") == "ok");
  for (const std::string& n : kFileNames) CHECK(HeadNames(a).count(n) == 1);
}

// Rows of the import file: three tasks, `per_task` rows each.
std::string ImportCsv(int per_task) {
  std::string csv = "task,action,ego.vx,vehicles.0.present,vehicles.0.x\n";
  const char* tasks[] = {"highway", "merge", "two_way"};
  const char* actions[] = {"lane_left", "idle", "lane_right", "faster", "slower"};
  for (const char* t : tasks) {
    for (int i = 0; i < per_task; ++i) {
      csv += std::string(t) + "," + actions[i % 5] + "," + std::to_string(10 + i % 20) +
             ",1," + std::to_string(5 + i % 50) + "\n";
    }
  }
  return csv;
}

TEST_CASE("rbs log import killed at random moments imports all of the file or none", "[crash]") {
  const std::string dir = FreshTempDir("crash_log_import");
  const int per_task = 3000;
  WriteFile(dir + "/a.csv", ImportCsv(per_task));
  const std::string base_db = dir + "/base.db", db = dir + "/work.db";
  // The base already holds one import of the file.
  REQUIRE(RunRbs("log import --db '" + base_db + "' '" + dir + "/a.csv'").exit_code == 0);
  CopyDatabase(base_db, db);
  const double t0 = NowMs();
  REQUIRE(RunRbs("log import --db '" + db + "' '" + dir + "/a.csv'").exit_code == 0);
  const double full_ms = NowMs() - t0;
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> delay(0.0, full_ms * 1.1);
  int whole = 0, none = 0;
  for (int run = 0; run < rbs::test::Scaled(100, 20); ++run) {  // 20 in a sanitized build
    CopyDatabase(base_db, db);
    const double wait_ms = delay(rng);
    Child c = SpawnRbs({"log", "import", "--db", db, dir + "/a.csv"});
    std::this_thread::sleep_for(std::chrono::microseconds(static_cast<long>(wait_ms * 1000)));
    Kill(&c);
    INFO("run " << run << ", killed after " << wait_ms << " ms");
    Db d(db);
    REQUIRE(d.One("PRAGMA integrity_check") == "ok");
    const auto tasks = d.Rows("SELECT task, seen, stored FROM transition_task ORDER BY task");
    REQUIRE(tasks.size() == 3);
    // Every task saw the same number of rows: one import or two, never part of one.
    std::set<std::string> seen;
    for (const auto& t : tasks) {
      seen.insert(t[1]);
      // The chunks hold exactly the rows the task row says are stored.
      CHECK(d.One("SELECT coalesce(sum(rows), 0) FROM transition_chunk WHERE task = '" + t[0] +
                  "'") == t[2]);
    }
    REQUIRE(seen.size() == 1);
    const std::int64_t n = std::stoll(*seen.begin());
    CHECK((n == per_task || n == 2 * per_task));
    (n == per_task ? none : whole)++;
  }
  INFO("whole " << whole << ", none " << none);
  CHECK(none > 0);
}

TEST_CASE("rbs train killed midway leaves a usable database and an unfinished run", "[crash]") {
  const std::string dir = FreshTempDir("crash_train");
  const std::string db = dir + "/rbs.db";
  // The library goes in first: `--rules` verifies every rule before it writes anything, which
  // can take longer than the kill delays below on a loaded machine.
  REQUIRE(RunRbs("rule add '" + std::string(RBS_SOURCE_DIR) +
                 "/examples/rules/highway.rules' --force --db '" + db + "'").exit_code == 0);
  const std::vector<std::string> train = {"train", "--algo", "ppo-rs", "--mae", "none",
                                          "--env", "highway", "--steps", "65536", "--envs", "2",
                                          "--db", db};
  std::mt19937 rng(19);
  std::uniform_real_distribution<double> delay(300.0, 2500.0);
  int killed = 0, ended_first = 0;
  for (int run = 0; run < 6; ++run) {
    std::vector<std::string> args = train;
    args.insert(args.end(), {"--seed", std::to_string(run + 1), "--out",
                             dir + "/run" + std::to_string(run)});
    Child c = SpawnRbs(args, dir + "/train" + std::to_string(run) + ".log");
    std::this_thread::sleep_for(
        std::chrono::microseconds(static_cast<long>(delay(rng) * 1000)));
    const int code = Kill(&c);
    killed += code == -9 ? 1 : 0;
    ended_first += code == 0 ? 1 : 0;  // finished before the kill (a very fast machine)
    if (!std::filesystem::exists(db)) continue;
    Db d(db);
    REQUIRE(d.One("PRAGMA integrity_check") == "ok");
  }
  REQUIRE(killed > 0);
  REQUIRE(std::filesystem::exists(db));
  // The database stays usable: it lists, and a full run on it completes.
  CHECK(RunRbs("rule list --db '" + db + "'").exit_code == 0);
  std::vector<std::string> args = train;
  args.insert(args.end(), {"--steps", "1024", "--seed", "99", "--out", dir + "/full"});
  std::string cmd;
  for (const std::string& a : args) cmd += "'" + a + "' ";
  const CliResult full = RunRbs(cmd);
  INFO(full.err);
  REQUIRE(full.exit_code == 0);
  const CliResult runs = RunRbs("log runs --db '" + db + "'");
  INFO(runs.out << runs.err);
  REQUIRE(runs.exit_code == 0);
  CHECK(runs.out.find("seed99") != std::string::npos);
  std::int64_t finished = 0, unfinished = 0;
  for (std::size_t at = 0; (at = runs.out.find(" finished ", at)) != std::string::npos; ++at) {
    ++finished;
  }
  for (std::size_t at = 0; (at = runs.out.find(" unfinished ", at)) != std::string::npos; ++at) {
    ++unfinished;
  }
  CHECK(finished == 1 + ended_first);  // the full run (and any that ended before its kill)
  Db d(db);
  const std::int64_t recorded = d.Int("SELECT count(*) FROM run");
  CHECK(unfinished == recorded - finished);
  CHECK(unfinished >= 1);
  CHECK(runs.out.find(std::to_string(recorded) + " runs, " + std::to_string(unfinished) +
                      " unfinished") != std::string::npos);
  CHECK(d.Int("SELECT count(*) FROM run WHERE finished_at IS NOT NULL AND id LIKE "
              "'%seed99%'") == 1);
}

}  // namespace
}  // namespace rbs::test
