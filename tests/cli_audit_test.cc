// End-to-end: `rbs rule check|add` with the verification report, and `rbs audit`.
#include <catch2/catch.hpp>
#include <fstream>

#include "tests/cli_run.h"

namespace {

using rbs::test::FreshTempDir;
using rbs::test::RunRbs;

using rbs::test::WriteFile;

const char* kBase = R"(
rule origin: forbid faster when exists v in vehicles: v.x > 0 and v.x < 30 and abs(v.y) < 2
  class rear_end
)";

TEST_CASE("rbs rule check prints the verification report; exit codes follow rules.md 4") {
  const std::string dir = FreshTempDir("cli_audit_check");
  WriteFile(dir + "/base.rules", kBase);
  WriteFile(dir + "/tight.rules",
        "rule tight: forbid faster when exists v in vehicles: v.x > 5 and v.x < 20 and "
        "abs(v.y) < 1\n");
  WriteFile(dir + "/vac.rules", "rule vac: forbid slower when ego.vx > 5 and ego.vx < 3\n");
  REQUIRE(RunRbs("rule add base.rules --db t.db", dir).exit_code == 0);
  auto r = RunRbs("rule check tight.rules --db t.db", dir);
  CHECK(r.exit_code == 1);
  CHECK(r.out.find("rule tight (forbid faster): reject") != std::string::npos);
  CHECK(r.out.find("implied by origin") != std::string::npos);
  r = RunRbs("rule check tight.rules --db t.db --json", dir);
  CHECK(r.exit_code == 1);
  CHECK(r.out.find("\"implied_by\": [\"origin\"]") != std::string::npos);
  CHECK(r.out.find("\"z3_version\": \"4.") != std::string::npos);
  r = RunRbs("rule check vac.rules", dir);  // no database: nothing active
  CHECK(r.exit_code == 1);
  CHECK(r.out.find("vacuous          fail") != std::string::npos);
  // --force commits a rejected rule and records the override; everything asked for was
  // committed, so it exits 0 (the report still gives the reasons).
  r = RunRbs("rule add vac.rules --db t.db --force --author eve", dir);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("committed 1 of 1 rules") != std::string::npos);
  CHECK(r.out.find("vacuous          fail") != std::string::npos);
  CHECK(RunRbs("rule list --db t.db", dir).out.find("vac") != std::string::npos);
}

TEST_CASE("rbs audit reports redundancy and writes a self-contained HTML page") {
  const std::string dir = FreshTempDir("cli_audit_base");
  WriteFile(dir + "/base.rules", std::string(kBase) + R"(
rule twin: forbid faster when
  exists v in vehicles: v.x > 0 and v.x < 30 and abs(v.y) < 2 and ego.vx >= -40
)");
  REQUIRE(RunRbs("rule add base.rules --db t.db --force", dir).exit_code == 0);
  auto r = RunRbs("audit --db t.db --html audit.html", dir);
  CHECK(r.exit_code == 1);  // twin and origin imply each other
  CHECK(r.out.find("could be retired together: twin") != std::string::npos);
  std::ifstream html(dir + "/audit.html");
  const std::string page((std::istreambuf_iterator<char>(html)), {});
  CHECK(page.find("<h1>Rule-base audit</h1>") != std::string::npos);
  r = RunRbs("audit --db t.db --json", dir);
  CHECK(r.out.find("\"retirable\": [\"twin\"]") != std::string::npos);
  r = RunRbs("audit --db missing.db", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.rfind("error: ", 0) == 0);
}

// The head of a rule's entry in `rbs audit --json` (up to its first nested object).
std::string AuditEntry(const std::string& json, const std::string& name) {
  const std::size_t at = json.find("{\"name\": \"" + name + "\"");
  if (at == std::string::npos) return "";
  return json.substr(at, json.find('}', at) - at);
}

// Issue 13: --force exits 0 when everything asked for was committed, and the audit marks the
// rule versions that entered past a verdict (from the audit log's rule_forced entries).
TEST_CASE("rbs rule add --force exits 0 when all is committed; rbs audit --json shows forced") {
  const std::string dir = FreshTempDir("cli_audit_forced");
  WriteFile(dir + "/base.rules", kBase);
  WriteFile(dir + "/twin.rules", R"(
rule twin: forbid faster when
  exists v in vehicles: v.x > 0 and v.x < 30 and abs(v.y) < 2 and ego.vx >= -40
)");
  REQUIRE(RunRbs("rule add base.rules --db t.db", dir).exit_code == 0);
  auto r = RunRbs("rule add twin.rules --db t.db", dir);  // redundant: reject, not committed
  CHECK(r.exit_code == 1);
  CHECK(r.out.find("committed 0 of 1 rules") != std::string::npos);
  r = RunRbs("rule add twin.rules --db t.db --force --author eve", dir);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("rule twin (forbid faster): reject") != std::string::npos);
  CHECK(r.out.find("implied by origin") != std::string::npos);
  CHECK(r.out.find("committed 1 of 1 rules") != std::string::npos);
  r = RunRbs("audit --db t.db --json", dir);
  CHECK(AuditEntry(r.out, "origin").find("\"forced\": false") != std::string::npos);
  CHECK(AuditEntry(r.out, "twin").find("\"forced\": true") != std::string::npos);
  // Not everything committed: a name clash is never forced, so --force exits 1.
  WriteFile(dir + "/clash.rules", "rule twin: forbid slower when ego.vx > 39\n"
                              "rule slow: forbid slower when ego.vx > 38 and ego.vx < 37\n");
  r = RunRbs("rule add clash.rules --db t.db --force", dir);
  CHECK(r.exit_code == 1);
  CHECK(r.out.find("committed 1 of 2 rules") != std::string::npos);
  // The flag belongs to the version: twin retired and added again without a verdict to
  // override is not forced.
  REQUIRE(RunRbs("rule retire twin --db t.db --why again", dir).exit_code == 0);
  REQUIRE(RunRbs("rule retire origin --db t.db --why again", dir).exit_code == 0);
  REQUIRE(RunRbs("rule add twin.rules --db t.db", dir).exit_code == 0);
  r = RunRbs("audit --db t.db --json", dir);
  CHECK(AuditEntry(r.out, "twin").find("\"forced\": false") != std::string::npos);
  CHECK(AuditEntry(r.out, "slow").find("\"forced\": true") != std::string::npos);
}

}  // namespace
