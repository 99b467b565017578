// Submissions that race each other are checked against each other (issue 28, finding 2).
//
// Eight submitters each submit one rule to one database at the same moment. No rule deadlocks
// or is redundant on its own; together they do: three of the five "forbid <action> when
// ego.vx > 20" rules leave no action allowed where no side lane exists, "faster when 20 < vx <
// 30" and "faster when vx >= 30" together make "faster when vx > 20" redundant (and each of
// them is redundant given it), and "idle when vx > 25" is redundant given "idle when vx > 20".
// Whatever order the commits land in, the committed base must be one that submitting the
// same rules one after the other could give: every committed rule passes redundancy and
// deadlock against the rules committed before it. Each race is run through the loop's
// submission API from threads (what Python's RuleBase.add does with the GIL released) many
// times, and through `rbs rule add` processes a few times.
#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <thread>

#include "loop/rule_verification.h"
#include "loop/sim_env.h"
#include "loop/training_store.h"
#include "rulebase/rules.h"
#include "solver/supervised.h"
#include "tests/cli_run.h"
#include "tests/safety_util.h"
#include "tests/test_scale.h"

namespace rbs::test {
namespace {

const std::vector<std::string> kRaceRules = {
    "rule race.lane_left: forbid lane_left when ego.vx > 20",
    "rule race.idle: forbid idle when ego.vx > 20",
    "rule race.lane_right: forbid lane_right when ego.vx > 20",
    "rule race.faster: forbid faster when ego.vx > 20",
    "rule race.slower: forbid slower when ego.vx > 20",
    "rule race.faster_mid: forbid faster when ego.vx > 20 and ego.vx < 30",
    "rule race.faster_high: forbid faster when ego.vx >= 30",
    "rule race.idle_high: forbid idle when ego.vx > 25",
};

rulebase::Rule Parse(const std::string& text, const rulebase::Schema& schema) {
  rulebase::RuleParseResult r = rulebase::ParseRules(text, "race.rules", schema);
  REQUIRE(r.ok());
  REQUIRE(r.rules.size() == 1);
  return r.rules[0];
}

// The committed rules in commit order each pass redundancy and deadlock against the ones
// before them, as they would have had they been submitted one after the other.
void CheckSerializable(const std::string& db, const rulebase::Schema& schema) {
  std::unique_ptr<rulebase::Store> store =
      rulebase::Store::Open(db, schema, {.read_only = true});
  std::vector<rulebase::RuleRecord> active = store->ActiveRules();
  std::sort(active.begin(), active.end(),
            [](const auto& a, const auto& b) { return a.version_id < b.version_id; });
  REQUIRE(!active.empty());
  solver::SupervisedVerifier checker(schema);
  checker.SetBase({});
  std::string order;
  for (const rulebase::RuleRecord& rec : active) {
    order += rec.name + " ";
    const rulebase::Rule rule = Parse(rec.canonical, schema);
    INFO("committed in this order: " << order);
    CHECK(checker.Redundant(rule).result == solver::Result::kPass);
    CHECK(checker.Deadlock(rule).check.result == solver::Result::kPass);
    checker.AddRule(rule);
  }
}

TEST_CASE("8 submitters racing through the submission API commit no unreviewed deadlock or "
          "redundancy", "[concurrency][recheck]") {
  const rulebase::Schema& schema = loop::HighwaySchema();
  const std::string dir = FreshTempDir("commit_race_api");
  const int trials = Scaled(100, 5);
  int raced = 0, refused_after_recheck = 0, watchdog = 0;
  for (int trial = 0; trial < trials; ++trial) {
    const std::string db = dir + "/race" + std::to_string(trial) + ".db";
    rulebase::Store::Open(db, schema);  // created before the race
    std::atomic<int> ready{0};
    std::vector<loop::CommitResult> results(kRaceRules.size());
    std::vector<std::string> errors(kRaceRules.size());
    std::vector<std::thread> threads;
    for (std::size_t k = 0; k < kRaceRules.size(); ++k) {
      threads.emplace_back([&, k] {
        try {
          std::unique_ptr<rulebase::Store> store = rulebase::Store::Open(db, schema);
          const rulebase::Rule rule = Parse(kRaceRules[k], schema);
          // Every submitter verifies against the same (empty) head, then commits.
          loop::RuleVerification v = loop::VerifyRules(schema, store.get(), {rule}, std::nullopt);
          ready.fetch_add(1);
          while (ready.load() < static_cast<int>(kRaceRules.size())) std::this_thread::yield();
          results[k] = loop::CommitReviews(store.get(), schema, v, {});
        } catch (const std::exception& e) {
          errors[k] = e.what();
        }
      });
    }
    for (auto& t : threads) t.join();
    for (std::size_t k = 0; k < kRaceRules.size(); ++k) {
      INFO("submitter " << k);
      CHECK(errors[k].empty());
      // A check the worker's watchdog cut off is unknown (fail safe: the rule goes to review,
      // nothing is committed, so there is no commit to find the head moved). A worker forked
      // from this 8-thread process can inherit a lock another thread held (seen under ASan,
      // whose allocator clang 14 does not lock around fork), hang, and be killed.
      if (results[k].verification.text.find("gave no answer within") != std::string::npos) {
        ++watchdog;
      }
      if (results[k].base_changed) {
        ++raced;
        CHECK(results[k].recheck.rfind("the base changed (rule set ", 0) == 0);
        if (results[k].committed == 0) ++refused_after_recheck;
      }
    }
    CheckSerializable(db, schema);
  }
  // Every submitter saw the empty base, so all but the first commit found the head moved.
  INFO("submitters whose check the watchdog cut off: " << watchdog);
  CHECK(raced >= trials * (static_cast<int>(kRaceRules.size()) - 1) - watchdog);
  CHECK(watchdog <= trials * static_cast<int>(kRaceRules.size()) / 4);
  CHECK(refused_after_recheck >= trials);
}

TEST_CASE("8 rbs rule add processes racing commit no unreviewed deadlock or redundancy",
          "[concurrency][recheck]") {
  const rulebase::Schema& schema = loop::HighwaySchema();
  const std::string dir = FreshTempDir("commit_race_cli");
  for (std::size_t k = 0; k < kRaceRules.size(); ++k) {
    std::ofstream(dir + "/r" + std::to_string(k) + ".rules") << kRaceRules[k] << "\n";
  }
  const int trials = Scaled(5, 2);
  int rechecked = 0;
  for (int trial = 0; trial < trials; ++trial) {
    const std::string db = dir + "/race" + std::to_string(trial) + ".db";
    rulebase::Store::Open(db, schema);
    std::vector<Child> children;
    for (std::size_t k = 0; k < kRaceRules.size(); ++k) {
      children.push_back(SpawnRbs({"rule", "add", "--db", db, "r" + std::to_string(k) + ".rules"},
                                  dir + "/out" + std::to_string(trial) + "_" +
                                      std::to_string(k) + ".log",
                                  dir));
    }
    for (std::size_t k = 0; k < children.size(); ++k) {
      const int code = Wait(&children[k]);
      const std::string log =
          Slurp(dir + "/out" + std::to_string(trial) + "_" + std::to_string(k) + ".log");
      INFO(log);
      CHECK((code == 0 || code == 1));  // committed, or sent to review / rejected
      if (log.find("the base changed (rule set ") != std::string::npos) ++rechecked;
    }
    CheckSerializable(db, schema);
  }
  // Processes start at different moments, so not every trial races; over all of them, some do.
  WARN("rbs rule add processes that found the base changed at commit: " << rechecked);
}

}  // namespace
}  // namespace rbs::test
