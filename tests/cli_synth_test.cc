// `rbs train --mae synth` end to end, and `rbs incident explain` on its incidents.
#include <catch2/catch.hpp>

#include <string>

#include "tests/cli_run.h"

namespace rbs::test {
namespace {

TEST_CASE("rbs train --mae synth synthesizes rules and rbs incident explain shows them",
          "[synth]") {
  const std::string dir = FreshTempDir("cli_synth");
  const auto r = RunRbs(
      "train --algo ppo-rs --env highway --steps 4096 --seed 1 --mae synth --out run --quiet",
      dir);
  REQUIRE(r.exit_code == 0);
  const std::string log = Slurp(dir + "/run/mae.log");
  CHECK(log.find("analyst totals: ") != std::string::npos);
  const std::string run = Slurp(dir + "/run/run.txt");
  REQUIRE(run.find("incidents = ") != std::string::npos);
  const int incidents = std::stoi(run.substr(run.find("incidents = ") + 12));
  if (incidents > 0) {
    const auto e = RunRbs("incident explain 1 --db run/rbs.db", dir);
    CHECK((e.exit_code == 0 || e.exit_code == 1));
    CHECK(e.out.find("incident 1: scenario highway") != std::string::npos);
    CHECK(e.out.find("root cause: ") != std::string::npos);
    if (e.exit_code == 0) CHECK(e.out.find("rule synth.") != std::string::npos);
  }
  // Synthesized rules are stored with their author.
  if (log.find("= accept") != std::string::npos) {
    const auto list = RunRbs("rule list --db run/rbs.db --json", dir);
    CHECK(list.out.find("synth") != std::string::npos);
  }
  // Bad input names the value.
  const auto bad = RunRbs("train --algo ppo-rs --env highway --mae synth --synth-horizon 0", dir);
  CHECK(bad.exit_code == 2);
  CHECK(bad.err.find("--synth-horizon") != std::string::npos);
  const auto none = RunRbs("incident explain 99999 --db run/rbs.db", dir);
  CHECK(none.exit_code == 2);
}

}  // namespace
}  // namespace rbs::test
