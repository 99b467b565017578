// Several processes share one rule database: 4 writers each commit 50 distinct rules (10
// batches of 5) while 4 readers poll and compile the head rule set. All 200 rules end up
// present, no process fails (a busy database is waited for, never reported), and no reader
// ever sees a batch in part. Then the same through `rbs rule add` and `rbs rule list`.
#include <sqlite3.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <thread>

#include "tests/cli_run.h"
#include "tests/safety_util.h"

namespace rbs::test {
namespace {

std::int64_t Count(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  REQUIRE(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  REQUIRE(sqlite3_prepare_v2(db, sql.c_str(), -1, &st, nullptr) == SQLITE_OK);
  REQUIRE(sqlite3_step(st) == SQLITE_ROW);
  const std::int64_t n = sqlite3_column_int64(st, 0);
  sqlite3_finalize(st);
  sqlite3_close(db);
  return n;
}

TEST_CASE("4 writers and 4 readers share a database without busy errors or torn rule sets",
          "[concurrency]") {
  const std::string dir = FreshTempDir("concurrency_api");
  const std::string db = dir + "/shared.db";
  Child init = Spawn(STORE_STRESS, {"init", db});
  REQUIRE(Wait(&init) == 0);
  std::vector<Child> readers, writers;
  for (int r = 0; r < 4; ++r) {
    readers.push_back(Spawn(STORE_STRESS, {"read", db, "120"},
                            dir + "/reader" + std::to_string(r) + ".log"));
  }
  for (int w = 0; w < 4; ++w) {
    writers.push_back(Spawn(STORE_STRESS, {"write", db, std::to_string(w), "10", "5"},
                            dir + "/writer" + std::to_string(w) + ".log"));
  }
  for (int w = 0; w < 4; ++w) {
    const int code = Wait(&writers[static_cast<std::size_t>(w)]);
    INFO("writer " << w << ": " << Slurp(dir + "/writer" + std::to_string(w) + ".log"));
    CHECK(code == 0);
  }
  std::ofstream(db + ".stop") << "stop\n";
  for (int r = 0; r < 4; ++r) {
    const int code = Wait(&readers[static_cast<std::size_t>(r)]);
    const std::string log = Slurp(dir + "/reader" + std::to_string(r) + ".log");
    INFO("reader " << r << ": " << log);
    CHECK(code == 0);
    CHECK(log.find("the last with 40 batches") != std::string::npos);
  }
  CHECK(Count(db, "SELECT count(*) FROM ruleset_member WHERE ruleset_id = "
                  "(SELECT ruleset_id FROM head)") == 200);
  CHECK(Count(db, "SELECT count(*) FROM rule") == 200);
  // One rule set per batch after the empty one: 1 + 40.
  CHECK(Count(db, "SELECT count(*) FROM ruleset") == 41);
  CHECK(Count(db, "SELECT count(*) FROM audit WHERE event = 'rule_accepted'") == 200);
}

TEST_CASE("concurrent rbs rule add processes all commit; rbs rule list never fails",
          "[concurrency]") {
  const std::string dir = FreshTempDir("concurrency_cli");
  const std::string db = dir + "/shared.db";
  // Each writer adds its rules one file at a time; the database does not exist yet, so the
  // first commits also race to create it.
  const int kWriters = 4, kFiles = 3;
  for (int w = 0; w < kWriters; ++w) {
    for (int f = 0; f < kFiles; ++f) {
      std::ofstream(dir + "/w" + std::to_string(w) + "f" + std::to_string(f) + ".rules")
          << "rule cli.w" << w << ".f" << f << ": forbid faster when ego.vx > " << 10 + w
          << "." << f << "1\n";
    }
  }
  std::vector<Child> writers;
  for (int w = 0; w < kWriters; ++w) {
    std::string script;
    for (int f = 0; f < kFiles; ++f) {
      script += "'" + std::string(RBS_BINARY) + "' rule add --force --db '" + db + "' '" + dir +
                "/w" + std::to_string(w) + "f" + std::to_string(f) + ".rules' || exit 1; ";
    }
    writers.push_back(Spawn("/bin/sh", {"-c", script}, dir + "/w" + std::to_string(w) + ".log"));
  }
  // Two readers list the rules in a loop while the writers run.
  std::vector<Child> readers;
  for (int r = 0; r < 2; ++r) {
    const std::string script =
        "while [ ! -e '" + db + ".stop' ]; do if [ -e '" + db + "' ]; then '" +
        std::string(RBS_BINARY) + "' rule list --json --db '" + db +
        "' > /dev/null 2>> '" + dir + "/r" + std::to_string(r) + ".err' || "
        "echo FAILED >> '" + dir + "/r" + std::to_string(r) + ".err'; fi; done";
    readers.push_back(Spawn("/bin/sh", {"-c", script}));
  }
  for (int w = 0; w < kWriters; ++w) {
    const int code = Wait(&writers[static_cast<std::size_t>(w)]);
    INFO(Slurp(dir + "/w" + std::to_string(w) + ".log"));
    CHECK(code == 0);
  }
  std::ofstream(db + ".stop") << "stop\n";
  for (Child& r : readers) CHECK(Wait(&r) == 0);
  for (int r = 0; r < 2; ++r) {
    const std::string err = Slurp(dir + "/r" + std::to_string(r) + ".err");
    // A reader that starts while the first writer is still creating the file may be told that
    // it is empty; any other message is a failure.
    std::string other;
    std::size_t at = 0;
    while (at < err.size()) {
      const std::size_t end = err.find('\n', at);
      const std::string line = err.substr(at, end - at);
      if (line.find("is empty: create it first") == std::string::npos && line != "FAILED") {
        other += line + "\n";
      }
      at = end == std::string::npos ? err.size() : end + 1;
    }
    INFO(err);
    CHECK(other.empty());
    CHECK(err.find("busy") == std::string::npos);
    CHECK(err.find("locked") == std::string::npos);
  }
  const CliResult list = RunRbs("rule list --db '" + db + "'");
  CHECK(list.out.find(std::to_string(kWriters * kFiles) + " rules") != std::string::npos);
}

}  // namespace
}  // namespace rbs::test
