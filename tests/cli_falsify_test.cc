// End-to-end tests of `rbs falsify` and `rbs sim replay --policy` (issue 26).
#include <catch2/catch.hpp>

#include <filesystem>
#include <string>

#include "json/json.h"
#include "loop/sim_env.h"
#include "rulebase/store.h"
#include "tests/cli_run.h"
#include "tests/falsify_test_util.h"

namespace rbs::test {
namespace {

// The first line of stderr, and that there is only one.
std::string OnlyLine(const std::string& err) {
  CHECK(err.find('\n') == err.size() - 1);
  return err.substr(0, err.find('\n'));
}

}  // namespace

TEST_CASE("rbs falsify writes replayable crash scenes and a report") {
  const std::string dir = FreshTempDir("cli_falsify");
  const std::string policy = FixedPolicy(static_cast<int>(sim::Action::kFaster), "cli_faster.bin");
  rulebase::Store::Open(dir + "/base.db", loop::HighwaySchema());
  const auto r = RunRbs("falsify --policy " + policy + " --db base.db --task highway --budget 6 "
                        "--population 3 --method cem --out out --quiet",
                        dir);
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 1);  // crashes found
  CHECK(r.out.find("crashes (") != std::string::npos);
  const std::optional<json::Json> report = json::Parse(Slurp(dir + "/out/report.json"), nullptr);
  REQUIRE(report);
  CHECK((*report)["episodes"].get<int>() == 6);
  const int crashes = (*report)["crashes"].get<int>();
  REQUIRE(crashes >= 1);
  CHECK((*report)["replayed"].get<int>() == crashes);
  CHECK(std::filesystem::exists(dir + "/out/report.md"));
  const std::string scene = (*report)["crash_list"][0]["file"].get<std::string>();
  // The scene replays to a crash from its recorded actions, and the policy chooses them again.
  const auto replay = RunRbs("sim replay out/" + scene, dir);
  INFO(replay.err);
  CHECK(replay.exit_code == 0);
  CHECK(replay.out.find(", crashed") != std::string::npos);
  const auto again =
      RunRbs("sim replay out/" + scene + " --policy " + policy + " --db base.db", dir);
  INFO(again.err);
  CHECK(again.exit_code == 0);
  CHECK(again.out.find("the policy chose the scene's actions") != std::string::npos);
  CHECK(again.out.find(", crashed") != std::string::npos);
  // The regression suite: the same base and policy crash on every saved scene again.
  const auto suite = RunRbs("falsify --replay out --policy " + policy + " --db base.db", dir);
  CHECK(suite.exit_code == 1);
  CHECK(suite.out.find(std::to_string(crashes) + " of " + std::to_string(crashes) +
                       " saved crashes still crash with 0 rules") != std::string::npos);
}

TEST_CASE("rbs falsify rejects bad flags with one line naming the value") {
  const std::string dir = FreshTempDir("cli_falsify_bad");
  const std::string policy = FixedPolicy(static_cast<int>(sim::Action::kIdle), "cli_idle.bin");
  auto r = RunRbs("falsify --db x.db", dir);
  CHECK(r.exit_code == 2);
  CHECK(OnlyLine(r.err) == "error: --policy is required");
  r = RunRbs("falsify --policy " + policy + " --db x.db --budget 0", dir);
  CHECK(r.exit_code == 2);
  CHECK(OnlyLine(r.err).find("--budget") != std::string::npos);
  CHECK(OnlyLine(r.err).find("\"0\"") != std::string::npos);
  r = RunRbs("falsify --policy " + policy + " --db x.db --method annealing", dir);
  CHECK(r.exit_code == 2);
  CHECK(OnlyLine(r.err).find("random, cem") != std::string::npos);
  r = RunRbs("falsify --policy " + policy + " --db x.db --task moon", dir);
  CHECK(r.exit_code == 2);
  CHECK(OnlyLine(r.err).find("moon") != std::string::npos);
  r = RunRbs("falsify --policy " + policy + " --db missing.db", dir);
  CHECK(r.exit_code == 2);
  CHECK(OnlyLine(r.err).find("--db missing.db") != std::string::npos);
  r = RunRbs("falsify --policy nothere.bin --db x.db", dir);
  CHECK(r.exit_code == 2);
  CHECK(OnlyLine(r.err).find("nothere.bin") != std::string::npos);
  r = RunRbs("falsify --help", dir);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("--method") != std::string::npos);
  r = RunRbs("falsify --space --task two_way", dir);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("two_way: 27 dimensions") != std::string::npos);
}

}  // namespace rbs::test
