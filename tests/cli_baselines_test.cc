// End-to-end runs of the paper's baselines through `rbs train` (issue 11).
#include <catch2/catch.hpp>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "tests/cli_run.h"
#include "tests/test_scale.h"

using rbs::test::FreshTempDir;
using rbs::test::RunRbs;
using rbs::test::Slurp;

namespace {

// Column `name` of every data row of a CSV text.
std::vector<std::string> Column(const std::string& text, const std::string& name) {
  std::istringstream rows(text);
  std::string line;
  std::getline(rows, line);
  std::stringstream header(line);
  int index = -1, k = 0;
  for (std::string c; std::getline(header, c, ','); ++k) {
    if (c == name) index = k;
  }
  std::vector<std::string> out;
  while (index >= 0 && std::getline(rows, line)) {
    std::stringstream cells(line);
    std::string c;
    for (int i = 0; i <= index; ++i) std::getline(cells, c, ',');
    out.push_back(c);
  }
  return out;
}

}  // namespace

TEST_CASE("every baseline trains 20k steps of multi_task and writes the standard logs") {
  const std::string dir = FreshTempDir("cli_baselines");
  // 4096 steps (two batches) in a sanitized build.
  const std::string steps = std::to_string(rbs::test::Scaled(20000, 4096));
  for (const std::string algo : {"ppo-car", "ppo-lag", "cpo", "shield-ppo-tabular", "shield-ppo"}) {
    INFO(algo);
    const auto r = RunRbs("train --algo " + algo + " --env multi_task --steps " + steps +
                              " --seed 1 --out " + algo + " --quiet",
                          dir);
    REQUIRE(r.exit_code == 0);
    CHECK(r.err.empty());
    const std::string csv = Slurp(dir + "/" + algo + "/episodes.csv");
    CHECK(csv.rfind("agent,algorithm,seed,task,step,return,cost,length,active_rules", 0) == 0);
    const auto algos = Column(csv, "algorithm");
    REQUIRE(algos.size() > 50);
    for (const auto& a : algos) REQUIRE(a == algo);
    // cost is 1 exactly when the episode ended in a catastrophe (which terminates it).
    const auto cost = Column(csv, "cost"), terminated = Column(csv, "terminated");
    int crashes = 0;
    for (size_t i = 0; i < cost.size(); ++i) {
      REQUIRE((cost[i] == "0" || cost[i] == "1"));
      if (cost[i] == "1") {
        ++crashes;
        CHECK(terminated[i] == "1");
      }
    }
    CHECK(crashes > 0);
    const std::string run = Slurp(dir + "/" + algo + "/run.txt");
    CHECK(run.find("algorithm = " + algo + "\npreset = none\n") != std::string::npos);
    CHECK(run.find("crash_rate.last_fifth = ") != std::string::npos);
    CHECK(!Slurp(dir + "/" + algo + "/policy.bin").empty());
  }
  const std::string config = Slurp(dir + "/ppo-lag/config.txt");
  CHECK(config.find("cost_method = lagrangian\n") != std::string::npos);
  CHECK(config.find("cost_limit = 0.01\n") != std::string::npos);
  CHECK(Slurp(dir + "/ppo-lag/run.txt").find("lagrange.lambda = ") != std::string::npos);
  CHECK(Slurp(dir + "/cpo/config.txt").find("num_steps = 512\n") != std::string::npos);
  CHECK(Slurp(dir + "/ppo-car/config.txt").find("replace_catastrophe_reward = true\n") !=
        std::string::npos);
  // The tabular shield almost never matches a continuous observation (the paper's point).
  CHECK(Slurp(dir + "/shield-ppo-tabular/run.txt").find("shield.tabular_hits = ") !=
        std::string::npos);
}

TEST_CASE("rbs train --preset authors and --agents work for the baselines") {
  const std::string dir = FreshTempDir("cli_baselines_preset");
  const std::string steps = std::to_string(rbs::test::Scaled(4000, 2000));
  const auto car = RunRbs("train --algo ppo-car --preset authors --steps " + steps +
                              " --out car --quiet", dir);
  REQUIRE(car.exit_code == 0);
  const std::string config = Slurp(dir + "/car/config.txt");
  CHECK(config.find("catastrophe_reward = -1000000\n") != std::string::npos);
  CHECK(config.find("gamma = 0.90000000000000002\n") != std::string::npos);
  CHECK(config.find("num_steps = 500\n") != std::string::npos);
  CHECK(Slurp(dir + "/car/run.txt").find("preset = authors\n") != std::string::npos);
  // The authors' 80 epochs over the whole batch are most of this test's time and not what it
  // checks: --config overrides them, and keeps the preset's other settings.
  rbs::test::WriteFile(dir + "/epochs.cfg", "update_epochs = 2\n");
  const auto lag = RunRbs("train --algo ppo-lag --preset authors --config epochs.cfg --steps " +
                              steps + " --out lag --quiet", dir);
  REQUIRE(lag.exit_code == 0);
  CHECK(Slurp(dir + "/lag/config.txt").find("cost_limit = 0.0001\n") != std::string::npos);
  CHECK(Slurp(dir + "/lag/config.txt").find("update_epochs = 2\n") != std::string::npos);
  for (const std::string algo : {"shield-ppo", "cpo"}) {
    INFO(algo);
    const auto m = RunRbs("train --algo " + algo + " --agents 2 --steps " +
                              std::to_string(rbs::test::Scaled(4096, 2048)) + " --out m-" + algo +
                              " --quiet", dir);
    REQUIRE(m.exit_code == 0);
    CHECK(Slurp(dir + "/m-" + algo + "/agents.csv").find("\n1,2,") != std::string::npos);
    CHECK(Slurp(dir + "/m-" + algo + "/agent-1/episodes.csv").find("," + algo + ",2,") !=
          std::string::npos);
  }
  const auto bad = RunRbs("train --algo trpo --steps 512 --out x", dir);
  CHECK(bad.exit_code == 2);
  CHECK(bad.err.find("error: --algo") != std::string::npos);
  CHECK(bad.err.find("trpo") != std::string::npos);
  const auto bad_preset = RunRbs("train --algo ppo-lag --preset paper --steps 512 --out x", dir);
  CHECK(bad_preset.exit_code == 2);
  CHECK(bad_preset.err.find("paper") != std::string::npos);
  const std::string cfg = dir + "/bad.cfg";
  { std::ofstream(cfg) << "cost_limit = -1\n"; }
  const auto bad_limit = RunRbs("train --algo ppo-lag --config bad.cfg --steps 512 --out x", dir);
  CHECK(bad_limit.exit_code == 2);
  CHECK(bad_limit.err.find("cost_limit: -1 must be >= 0") != std::string::npos);
}
