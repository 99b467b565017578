// The SQLite rule store: round trips, refusals that change nothing, append-only tables, WAL
// sharing through data_version, chunked transitions with cap and reservoir sampling.
#include <catch2/catch.hpp>
#include <sqlite3.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <thread>
#include <vector>

#include "rulebase/store.h"
#include "tests/rulebase_test_util.h"

using namespace rbs::rulebase;
using rbs::test::HighwaySchema;
using rbs::test::MustParse;
using rbs::test::ToySchema;

namespace {

std::string FreshDb(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(RBS_TEST_TMP) / "rulebase_store";
  std::filesystem::create_directories(dir);
  const std::filesystem::path p = dir / (name + ".db");
  for (const char* suffix : {"", "-wal", "-shm"}) {
    std::filesystem::remove(p.string() + suffix);
  }
  return p.string();
}

NewRule New(const std::string& text, const std::string& author = "alice") {
  NewRule n;
  n.rule = MustParse(text, HighwaySchema()).at(0);
  n.author = author;
  return n;
}

// Raw SQL on the file (to check what the store refuses to let happen).
int RawExec(const std::string& path, const std::string& sql, std::string* err = nullptr) {
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  char* msg = nullptr;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &msg);
  if (err != nullptr) *err = msg != nullptr ? msg : "";
  sqlite3_free(msg);
  sqlite3_close(db);
  return rc;
}

std::int64_t AuditCount(Store& s) { return static_cast<std::int64_t>(s.AuditLog(1000000).size()); }

const char* kRuleA = "rule a.one \"first\": forbid idle when ego.vx > 30 class rear_end";
const char* kRuleB = "const K = 5\nrule b: forbid faster, slower when exists v in vehicles: "
                     "v.x > K";

}  // namespace

TEST_CASE("store: rules round trip with provenance, snapshots and head") {
  const std::string path = FreshDb("roundtrip");
  {
    auto store = Store::Open(path, HighwaySchema());
    CHECK(store->ActiveRules().empty());
    CHECK(store->HeadRuleSet().id == 1);
    NewRule a = New(kRuleA);
    a.checks.push_back({0, 0, "vacuous", "pass", "{}", "z3 4.8.12", "{\"rlimit\": 100}", 0.4,
                        std::nullopt, ""});
    const auto ids = store->AddRules({a, New(kRuleB, "bob")}, "two rules");
    REQUIRE(ids.size() == 2);
    CHECK(store->HeadRuleSet().members == ids);
    CHECK(store->Checks(ids[0]).size() == 1);
    CHECK(store->Checks(ids[0])[0].limits_json == "{\"rlimit\": 100}");
  }
  auto store = Store::Open(path, HighwaySchema());
  const auto active = store->ActiveRules();
  REQUIRE(active.size() == 2);
  CHECK(active[0].name == "a.one");
  CHECK(active[0].doc == "first");
  CHECK(active[0].mistake_class == "rear_end");
  CHECK(active[0].author == "alice");
  CHECK(active[1].actions == std::vector<std::string>{"faster", "slower"});
  CHECK(active[1].author == "bob");
  CHECK(active[1].active);
  // The stored text parses standalone to the same rule.
  const auto again = MustParse(active[1].canonical, HighwaySchema());
  CHECK(RuleKey(again[0], HighwaySchema()) == active[1].key);
  CHECK(active[1].canonical.find("const K = 5") == 0);
  const RuleSetRecord head = store->HeadRuleSet();
  CHECK(head.parent_id == 1);
  CHECK(head.note == "two rules");
  const auto log = store->AuditLog(100);
  CHECK(log.back().event == "head_moved");
}

TEST_CASE("store: bad input leaves the database unchanged") {
  const std::string path = FreshDb("unchanged");
  auto store = Store::Open(path, HighwaySchema());
  store->AddRules({New(kRuleA)}, "");
  const std::int64_t head = store->HeadRuleSet().id, audit = AuditCount(*store);
  // Same name as an active rule.
  CHECK_THROWS_WITH(store->AddRules({New(kRuleB), New("rule a.one: forbid idle when true")}, ""),
                    "rule 'a.one' is already active (version 1); retire it first to replace it");
  // Same condition and actions under another name.
  CHECK_THROWS_WITH(store->AddRules({New("rule c: forbid idle when ego.vx > 30.0")}, ""),
                    "rule 'c' duplicates the active rule 'a.one' (same actions and condition)");
  CHECK_THROWS_WITH(store->AddRules({New(kRuleB), New(kRuleB)}, ""),
                    "rule 'b' appears twice in one submission");
  // A check with a result outside the allowed set.
  NewRule bad = New(kRuleB);
  bad.checks.push_back({0, 0, "vacuous", "maybe", "{}", "", "{}", 0, std::nullopt, ""});
  CHECK_THROWS_WITH(store->AddRules({bad}, ""),
                    Catch::Contains("result must be pass, fail, unknown or skipped (got 'maybe')"));
  CHECK_THROWS_WITH(store->RetireRule("a.onee", "typo"),
                    "no active rule named 'a.onee' (did you mean 'a.one'?)");
  CHECK_THROWS_WITH(store->RetireRule("a.one", ""), "a retirement needs a reason (--why TEXT)");
  CHECK(store->HeadRuleSet().id == head);
  CHECK(AuditCount(*store) == audit);
  CHECK(store->ListRules(true).size() == 1);
}

TEST_CASE("store: retire, list --all, and a new version of a retired rule") {
  const std::string path = FreshDb("retire");
  auto store = Store::Open(path, HighwaySchema());
  const auto first = store->AddRules({New(kRuleA), New(kRuleB)}, "");
  store->RetireRule("a.one", "too strict on ramps");
  CHECK(store->ActiveRules().size() == 1);
  auto all = store->ListRules(true);
  REQUIRE(all.size() == 2);
  CHECK_FALSE(all[0].active);
  CHECK(all[0].retired_why == "too strict on ramps");
  const auto second = store->AddRules({New("rule a.one: forbid idle when ego.vx > 35")}, "");
  const auto found = store->FindRule("a.one");
  REQUIRE(found);
  CHECK(found->version == 2);
  CHECK(found->parent_version_id == first[0]);
  CHECK(found->version_id == second[0]);
  CHECK(found->active);
  CHECK_FALSE(store->FindRule("nope"));
}

TEST_CASE("store: audit, rule versions and check results are append-only") {
  const std::string path = FreshDb("append_only");
  {
    auto store = Store::Open(path, HighwaySchema());
    NewRule a = New(kRuleA);
    a.checks.push_back({0, 0, "vacuous", "pass", "{}", "", "{}", 0, std::nullopt, ""});
    store->AddRules({a}, "");
  }
  std::string err;
  CHECK(RawExec(path, "UPDATE audit SET actor = 'mallory'", &err) != SQLITE_OK);
  CHECK(err == "audit is append-only");
  CHECK(RawExec(path, "DELETE FROM audit", &err) != SQLITE_OK);
  CHECK(RawExec(path, "UPDATE rule_version SET source = ''", &err) != SQLITE_OK);
  CHECK(err == "rule versions are immutable");
  CHECK(RawExec(path, "DELETE FROM check_result", &err) != SQLITE_OK);
  CHECK(err == "check results are immutable");
  CHECK(RawExec(path, "DELETE FROM ruleset_member", &err) != SQLITE_OK);
}

TEST_CASE("store: WAL, and a reader notices another connection's commit via data_version") {
  const std::string path = FreshDb("sharing");
  auto writer = Store::Open(path, HighwaySchema());
  StoreOptions ro;
  ro.read_only = true;
  auto reader = Store::Open(path, HighwaySchema(), ro);
  {
    sqlite3* db = nullptr;
    sqlite3_open(path.c_str(), &db);
    sqlite3_stmt* st = nullptr;
    sqlite3_prepare_v2(db, "PRAGMA journal_mode", -1, &st, nullptr);
    REQUIRE(sqlite3_step(st) == SQLITE_ROW);
    CHECK(std::string(reinterpret_cast<const char*>(sqlite3_column_text(st, 0))) == "wal");
    sqlite3_finalize(st);
    sqlite3_close(db);
  }
  CHECK_FALSE(reader->Changed());
  CHECK(reader->ActiveRules().empty());
  writer->AddRules({New(kRuleA)}, "");
  CHECK(reader->Changed());
  CHECK_FALSE(reader->Changed());
  CHECK(reader->ActiveRules().size() == 1);
  CHECK_FALSE(writer->Changed());  // its own commits do not count
  writer->RetireRule("a.one", "test");
  CHECK(reader->Changed());
  CHECK(reader->ActiveRules().empty());
  CHECK_THROWS_WITH(reader->AddRules({New(kRuleB)}, ""), Catch::Contains("open read-only"));
}

TEST_CASE("store: connections that create the same new file at once all open it") {
  // What agents in separate processes do on a fresh --db: each connection finds the file
  // empty, and only one may lay out the tables.
  for (int round = 0; round < 8; ++round) {
    const std::string path = FreshDb("race" + std::to_string(round));
    std::vector<std::string> errors(4);
    std::vector<std::thread> threads;
    for (size_t k = 0; k < errors.size(); ++k) {
      threads.emplace_back([&, k] {
        try {
          auto s = Store::Open(path, HighwaySchema());
          s->AddRules({New("rule t" + std::to_string(k) + ": forbid idle when ego.vx > " +
                           std::to_string(10 + k))},
                      "");
        } catch (const std::exception& e) {
          errors[k] = e.what();
        }
      });
    }
    for (auto& t : threads) t.join();
    for (const std::string& e : errors) CHECK(e == "");
    auto s = Store::Open(path, HighwaySchema());
    CHECK(s->ActiveRules().size() == 4);
  }
}

TEST_CASE("store: foreign, newer, other-schema and missing databases are refused") {
  const std::string foreign = FreshDb("foreign");
  REQUIRE(RawExec(foreign, "CREATE TABLE photos(id INTEGER)") == SQLITE_OK);
  CHECK_THROWS_WITH(Store::Open(foreign, HighwaySchema()),
                    "'" + foreign + "' is not an rbs database: it was written by another program "
                    "(application_id 0, 1 schema objects)");
  const std::string text = FreshDb("text");
  std::ofstream(text) << "hello, this is not SQLite at all, just some text to fill a page\n";
  CHECK_THROWS_WITH(Store::Open(text, HighwaySchema()),
                    "'" + text + "' is not an rbs database (file is not a database)");
  const std::string newer = FreshDb("newer");
  Store::Open(newer, HighwaySchema());
  REQUIRE(RawExec(newer, "PRAGMA user_version = 7") == SQLITE_OK);
  CHECK_THROWS_WITH(Store::Open(newer, HighwaySchema()),
                    "'" + newer + "' was written by a newer rbs (store version 7; this rbs reads "
                    "versions up to 3)");
  const std::string other = FreshDb("other_schema");
  Store::Open(other, HighwaySchema());
  CHECK_THROWS_WITH(Store::Open(other, ToySchema()),
                    Catch::StartsWith("'" + other + "' was created for schema 'highway'"));
  StoreOptions ro;
  ro.read_only = true;
  CHECK_THROWS_WITH(Store::Open(FreshDb("missing"), HighwaySchema(), ro),
                    Catch::StartsWith("cannot open database"));
}

TEST_CASE("store: transitions are chunked float32, capped and reservoir-sampled per task") {
  const std::string path = FreshDb("transitions");
  StoreOptions opt;
  opt.transition_cap = 2500;
  auto store = Store::Open(path, ToySchema(), opt);
  const std::size_t dim = static_cast<std::size_t>(ToySchema().size());
  auto rows = [&](int n, int start, int action) {
    TransitionRows r;
    r.run_id = "run-1";
    r.task = "highway";
    for (int i = 0; i < n; ++i) {
      for (std::size_t k = 0; k < dim; ++k) r.observations.push_back((start + i) + 0.1 * k);
      r.actions.push_back(action);
      r.episodes.push_back(7);
      r.steps.push_back(start + i);
    }
    return r;
  };
  CHECK(store->AppendTransitions(rows(1500, 0, 1)) == 1500);
  CHECK(store->AppendTransitions(rows(700, 1500, 2)) == 700);
  // Beyond the cap: each new row replaces a random one with probability cap / seen.
  const std::int64_t replaced = store->AppendTransitions(rows(2800, 2200, 0));
  CHECK(replaced > 300);
  CHECK(replaced < 2800 - 300);
  TransitionRows other = rows(10, 0, 2);
  other.task = "merge";
  store->AppendTransitions(other);
  const TransitionStats st = store->GetTransitionStats();
  REQUIRE(st.tasks.size() == 2);
  CHECK(st.tasks[0].task == "highway");
  CHECK(st.tasks[0].seen == 5000);
  CHECK(st.tasks[0].stored == 2500);
  CHECK(st.tasks[0].per_action[0] + st.tasks[0].per_action[1] + st.tasks[0].per_action[2] ==
        2500);
  CHECK(st.tasks[0].per_action[0] > 0);
  CHECK(st.tasks[1].stored == 10);
  CHECK(st.bytes == 2510 * static_cast<std::int64_t>(dim) * 4);
  // Read back: rows are exactly the float32 of what went in, with their provenance.
  std::int64_t total = 0, checked = 0;
  store->ForEachTransitionChunk(0, [&](const TransitionChunk& c) {
    CHECK(c.rows <= kTransitionChunkRows);
    total += c.rows;
    for (int i = 0; i < c.rows; ++i) {
      const double first = c.observations[static_cast<std::size_t>(i) * dim];
      CHECK(first == static_cast<double>(static_cast<float>(c.steps[i])));
      const double second = c.observations[static_cast<std::size_t>(i) * dim + 1];
      CHECK(second == static_cast<double>(static_cast<float>(c.steps[i] + 0.1)));
      ++checked;
    }
  });
  CHECK(total == 2510);
  CHECK(checked == 2510);
  // Filtering by action skips chunks without it.
  std::int64_t with_action0 = 0;
  store->ForEachTransitionChunk(1u << 0, [&](const TransitionChunk& c) {
    CHECK((c.action_mask & 1u) != 0);
    ++with_action0;
  });
  CHECK(with_action0 > 0);
  // The observation BLOB is little-endian float32.
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  sqlite3_stmt* q = nullptr;
  sqlite3_prepare_v2(db, "SELECT obs FROM transition_chunk WHERE task = 'merge'", -1, &q,
                     nullptr);
  REQUIRE(sqlite3_step(q) == SQLITE_ROW);
  const auto* bytes = static_cast<const unsigned char*>(sqlite3_column_blob(q, 0));
  const float expect = 0.1f;  // second value of the first row: 0 + 0.1 * 1
  std::uint32_t bits;
  std::memcpy(&bits, &expect, 4);
  CHECK(bytes[4] == (bits & 0xff));
  CHECK(bytes[7] == (bits >> 24));
  sqlite3_finalize(q);
  sqlite3_close(db);
  // Bad rows are refused and change nothing.
  TransitionRows bad = rows(2, 0, 9);
  CHECK_THROWS_WITH(store->AppendTransitions(bad),
                    "transitions: action 9 is not an action index");
  CHECK(store->GetTransitionStats().tasks[0].seen == 5000);
}

TEST_CASE("store: incidents, runs, firing counts and checks round trip") {
  const std::string path = FreshDb("incidents");
  auto store = Store::Open(path, HighwaySchema());
  IncidentRecord in;
  in.run_id = "r1";
  in.scenario = "merge";
  in.seed = 0xfeedbeefcafeull;
  in.episode = 3;
  in.step = 41;
  in.actions = {1, 3, 3};
  for (int k = 0; k < 3; ++k) {
    in.observations.emplace_back(static_cast<std::size_t>(HighwaySchema().size()), 0.1 * k);
  }
  in.root_cause_step = 1;
  in.mistake_class = "rear_end";
  const std::int64_t id = store->AddIncident(in);
  const auto back = store->GetIncident(id);
  REQUIRE(back);
  CHECK(back->seed == in.seed);
  CHECK(back->actions == in.actions);
  CHECK(back->observations == in.observations);
  CHECK(back->mistake_class == "rear_end");
  CHECK(store->ListIncidents().size() == 1);
  CHECK_FALSE(store->GetIncident(id + 1));
  in.actions = {7};
  CHECK_THROWS_WITH(store->AddIncident(in), "incident: action 7 is not an action index (0..4)");

  store->RecordRun({.id = "r1", .config_json = "{\"seed\": 3}", .seed = 3,
                    .versions = "rbs 0.1.0"});
  CHECK_THROWS_WITH(store->RecordRun({.id = "r1", .seed = 3}),
                    "run 'r1' is already recorded");
  CHECK(store->ListRuns().size() == 1);
  store->AddFiringCounts("r1", {{"a.one", 5}, {"b", 2}});
  store->AddFiringCounts("r2", {{"a.one", 1}});
  const auto counts = store->FiringCounts();
  REQUIRE(counts.size() == 2);
  CHECK(counts[0] == std::make_pair(std::string("a.one"), std::int64_t{6}));

  const auto ids = store->AddRules({New(kRuleA)}, "");
  CheckRecord c;
  c.rule_version_id = ids[0];
  c.kind = "redundant";
  c.result = "unknown";
  c.evidence_json = "{\"reason\": \"timeout\"}";
  c.solver_version = "z3 4.8.12";
  c.ms = 12.5;
  store->RecordCheck(c);
  const auto checks = store->Checks(ids[0]);
  REQUIRE(checks.size() == 1);
  CHECK(checks[0].result == "unknown");
  CHECK(checks[0].evidence_json == "{\"reason\": \"timeout\"}");
  CHECK(checks[0].ms == 12.5);
  c.evidence_json = "{not json";
  CHECK_THROWS_WITH(store->RecordCheck(c), Catch::Contains("evidence and limits must be JSON"));
  CHECK(store->AuditLog(1).back().event == "check_run");
}

TEST_CASE("store: rule-set snapshots by id and by their rules' keys (issue 22)") {
  const std::string path = FreshDb("snapshots");
  auto store = Store::Open(path, HighwaySchema());
  const NewRule a = New(kRuleA), b = New(kRuleB);
  const std::string key_a = RuleKey(a.rule, HighwaySchema());
  const std::string key_b = RuleKey(b.rule, HighwaySchema());
  CHECK(store->FindRuleSet({}) == 1);  // the initial empty base
  store->AddRules({a}, "a");
  const std::int64_t only_a = store->HeadRuleSet().id;
  store->AddRules({b}, "b");
  const std::int64_t both = store->HeadRuleSet().id;
  CHECK(store->FindRuleSet({key_a}) == only_a);
  CHECK(store->FindRuleSet({key_b, key_a}) == both);  // any order
  CHECK_FALSE(store->FindRuleSet({key_b}));
  // An old snapshot keeps its members; retiring makes a new one with the same keys as only_a:
  // the head is preferred.
  const auto old = store->RuleSetRules(only_a);
  REQUIRE(old);
  REQUIRE(old->size() == 1);
  CHECK(old->at(0).name == "a.one");
  CHECK(store->RuleSetRules(both)->size() == 2);
  CHECK(store->RuleSetRules(1)->empty());
  CHECK_FALSE(store->RuleSetRules(999));
  store->RetireRule("b", "test");
  CHECK(store->FindRuleSet({key_a}) == store->HeadRuleSet().id);
  CHECK(store->HeadRuleSet().id != only_a);
}

TEST_CASE("store: incidents keep their snapshot, step and leak class; a v2 file gets the "
          "snapshot from its audit log") {
  const std::string path = FreshDb("incident_snapshots");
  IncidentRecord in;
  in.run_id = "r1";
  in.scenario = "highway";
  in.actions = {1};
  in.observations.emplace_back(static_cast<std::size_t>(HighwaySchema().size()), 0.0);
  std::int64_t before = 0, after = 0, head = 0;
  {
    auto store = Store::Open(path, HighwaySchema());
    IncidentRecord first = in;
    first.ruleset_id = 1;
    first.train_step = 1234;
    first.leak_class = "gap";
    first.leak_step = 0;
    before = store->AddIncident(first);
    store->AddRules({New(kRuleA)}, "a");
    head = store->HeadRuleSet().id;
    after = store->AddIncident(in);  // recorded without a snapshot
    const auto back = store->GetIncident(before);
    REQUIRE(back);
    CHECK(back->ruleset_id == 1);
    CHECK(back->train_step == 1234);
    CHECK(back->leak_class == "gap");
    CHECK(back->leak_step == 0);
    const auto listed = store->ListIncidents();
    REQUIRE(listed.size() == 2);
    CHECK(listed[0].leak_class == "gap");
    CHECK_FALSE(listed[1].ruleset_id);
    CHECK(listed[1].train_step == -1);
    CHECK(listed[1].leak_class.empty());
  }
  // Back to layout 2 (as an older rbs wrote it), then opened again: the migration gives each
  // incident the head at the time it was recorded.
  std::string err;
  REQUIRE(RawExec(path, "ALTER TABLE incident DROP COLUMN ruleset_id; "
                        "ALTER TABLE incident DROP COLUMN train_step; "
                        "ALTER TABLE incident DROP COLUMN leak_class; "
                        "ALTER TABLE incident DROP COLUMN leak_step; PRAGMA user_version = 2",
                  &err) == SQLITE_OK);
  INFO(err);
  auto store = Store::Open(path, HighwaySchema());
  CHECK(store->GetIncident(before)->ruleset_id == 1);
  CHECK(store->GetIncident(after)->ruleset_id == head);
  CHECK(store->GetIncident(after)->leak_class.empty());
}
