// The experiment module: grid configs, their expansion, and the statistics `rbs plot` draws.
#include <catch2/catch.hpp>
#include <cmath>

#include "experiment/grid.h"
#include "experiment/results.h"
#include "experiment/summary.h"

namespace ex = rbs::experiment;

namespace {

std::string ErrorOf(const std::string& text) {
  try {
    ex::ParseGridConfig(text, "g.json", {"ppo", "ppo-rs"});
  } catch (const ex::InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("a grid expands into settings x algorithms x seeds", "[experiment]") {
  const ex::GridConfig c = ex::ParseGridConfig(
      R"({"steps": 5000, "seeds": [3, 1], "algorithms": ["ppo", "ppo-rs"],
          "args": ["--envs", "2"],
          "settings": [{"name": "a"},
                       {"name": "shared", "algorithms": ["ppo-rs"], "agents": 4, "steps": 100,
                        "args": ["--shield", "shared"]}]})",
      "g.json", {"ppo", "ppo-rs"});
  const std::vector<ex::RunSpec> runs = ex::ExpandGrid(c);
  REQUIRE(runs.size() == 6);
  CHECK(runs[0].id == "a/ppo/seed-3");
  CHECK(runs[1].id == "a/ppo/seed-1");
  CHECK(runs[3].id == "a/ppo-rs/seed-1");
  CHECK(runs[5].id == "shared/ppo-rs/seed-1");
  CHECK(ex::ShellCommand(runs[0].train_args) ==
        "--algo ppo --env multi_task --steps 5000 --seed 3 --envs 2");
  CHECK(ex::ShellCommand(runs[5].train_args) ==
        "--algo ppo-rs --env multi_task --steps 100 --seed 1 --agents 4 --envs 2 --shield shared");
  CHECK(runs[5].agents == 4);
  // The grid's JSON (what --resume compares) changes with any run's command.
  ex::GridConfig d = c;
  d.seeds = {3, 2};
  CHECK(ex::GridJson(c, runs) != ex::GridJson(d, ex::ExpandGrid(d)));
  CHECK(ex::GridJson(c, runs) == ex::GridJson(c, ex::ExpandGrid(c)));
}

TEST_CASE("bad grid configs are refused with one line naming the key and value",
          "[experiment]") {
  CHECK(ErrorOf("[1]") == "g.json: the config must be a JSON object");
  CHECK(ErrorOf("{\"steps\": 5") == "g.json: line 1, column 12: expected ',' or '}' in an object");
  CHECK(ErrorOf(R"({"seeds": [1], "algorithms": ["ppo"]})") ==
        "g.json: \"steps\" is missing (steps per run, e.g. 1000000)");
  CHECK(ErrorOf(R"({"steps": -3, "seeds": [1], "algorithms": ["ppo"]})") ==
        "g.json: \"steps\" must be a positive integer, got a number -3");
  CHECK(ErrorOf(R"({"steps": 10, "seeds": [1, 1], "algorithms": ["ppo"]})") ==
        "g.json: \"seeds\" repeats 1");
  CHECK(ErrorOf(R"({"steps": 10, "seeds": [-1], "algorithms": ["ppo"]})") ==
        "g.json: \"seeds\" must hold integers >= 0, got a number -1");
  CHECK(ErrorOf(R"({"steps": 10, "seeds": [1], "algorithms": ["dqn"]})") ==
        "g.json: \"algorithms\": unknown algorithm \"dqn\" (one of ppo, ppo-rs)");
  CHECK(ErrorOf(R"({"steps": 10, "seeds": [1], "algorithms": ["ppo"], "sed": 1})") ==
        "g.json: unknown key \"sed\" (allowed: name, description, env, steps, seeds, "
        "algorithms, args, settings)");
  CHECK(ErrorOf(R"({"steps": 10, "seeds": [1], "algorithms": ["ppo"], "args": ["--seed", "4"]})") ==
        "g.json: \"args\" may not set --seed (the grid sets it)");
  CHECK(ErrorOf(R"({"steps": 10, "seeds": [1], "settings": [{"name": "a/b"}]})") ==
        "g.json: \"settings[0].name\" must be letters, digits, '_', '-' or '.', got \"a/b\"");
  CHECK(ErrorOf(R"({"steps": 10, "seeds": [1], "settings": [{"name": "a"}]})") ==
        "g.json: \"settings[0]\" has no \"algorithms\" and the grid has none either");
  CHECK(ErrorOf(R"({"steps": 10, "seeds": [1], "algorithms": ["ppo"],
                    "settings": [{"name": "a"}, {"name": "a"}]})") ==
        "g.json: two settings are named \"a\"");
}

TEST_CASE("shell quoting survives spaces and quotes", "[experiment]") {
  CHECK(ex::ShellQuote("runs/a-1") == "runs/a-1");
  CHECK(ex::ShellQuote("a b") == "'a b'");
  CHECK(ex::ShellQuote("it's") == "'it'\\''s'");
  CHECK(ex::ShellQuote("") == "''");
}

TEST_CASE("moving average, sampling on a step grid, mean and standard error", "[experiment]") {
  const std::vector<double> ma = ex::MovingAverage({1, 0, 1, 1, 0}, 2);
  CHECK(ma == std::vector<double>{1, 0.5, 0.5, 1, 0.5});
  const std::vector<double> s = ex::SampleAt({10, 20, 30}, {1, 2, 3}, {5, 10, 25, 40});
  CHECK(std::isnan(s[0]));
  CHECK(s[1] == 1);
  CHECK(s[2] == 2);
  CHECK(s[3] == 3);
  const ex::Curve c = ex::MeanAndError({1, 2}, {{1, NAN}, {3, 5}});
  CHECK(c.mean[0] == 2);
  CHECK(c.se[0] == Approx(1.0));  // sd sqrt(2), over sqrt(2)
  CHECK(c.n[1] == 1);
  CHECK(c.mean[1] == 5);
  CHECK(c.se[1] == 0);
  CHECK(ex::StepGrid(100, 4) == std::vector<double>{25, 50, 75, 100});
  CHECK(ex::MeanPlusMinus({1, 3}, 1) == "2.0 ± 1.0");
  CHECK(ex::MeanPlusMinus({4}, 2) == "4.00");
}

TEST_CASE("episodes.csv, mae.log and run.txt are read by name", "[experiment]") {
  const std::string csv =
      "agent,algorithm,seed,task,step,return,cost,length,active_rules,env_index,episode,"
      "episode_seed,terminated\n"
      "0,ppo-rs,1,highway,40,10.5,1,40,0,0,0,7,1\n"
      "0,ppo-rs,1,merge,30,2,0,30,1,1,0,8,0\n"
      "0,ppo-rs,1,highway,90,12,0,50,2,0,1,9,0\n"
      "0,ppo-rs,1,highw";  // cut off while being written
  const std::vector<ex::Episode> eps = ex::ParseEpisodes(csv, "e.csv");
  REQUIRE(eps.size() == 3);
  CHECK(eps[0].task == "merge");  // sorted by step
  CHECK(eps[1].cost == 1);
  CHECK(eps[2].active_rules == 2);
  const std::vector<double> x = {50, 100};
  CHECK(ex::Series(eps, "highway", ex::Quantity::kCumulativeMistakes, x, 50) ==
        std::vector<double>{1, 1});
  CHECK(ex::Series(eps, "highway", ex::Quantity::kMistakeRate, x, 50) ==
        std::vector<double>{1, 0.5});
  CHECK(ex::Series(eps, "", ex::Quantity::kRules, x, 50) == std::vector<double>{0, 2});
  try {
    ex::ParseEpisodes("agent,step\n1,2\n", "e.csv");
    FAIL("no error");
  } catch (const ex::InputError& e) {
    CHECK(std::string(e.what()) == "e.csv: no column \"task\" in the header");
  }

  ex::RunData run;
  ex::ParseMaeLog(
      "incident 1 task 0 seed 5 steps 12: root cause step 10 class rear_end, keep_gap=accept "
      "slow=reject (3 ms)\n"
      "  report text\n"
      "incident 2 task 1 seed 6 steps 8: unexplained\n"
      "incident 3 task 0 seed 7 steps 9: root cause step 7 class rear_end, keep_gap=active (1 ms)\n"
      "incident 4 task 2 seed 8 steps 9: root cause step 7 class lane_change, side=forced (1 ms)\n",
      &run);
  CHECK(run.incidents == 4);
  CHECK(run.incidents_by_class == std::map<std::string, int>{
                                      {"lane_change", 1}, {"rear_end", 2}, {"unexplained", 1}});
  CHECK(run.rules == std::set<std::string>{"keep_gap", "side"});
  CHECK(run.incidents_new_rule == 2);
  CHECK(run.incidents_no_new_rule == 1);
  ex::ParseRunText("steps_per_second = 100\nshare.env = 0.5\nrule_blocks.keep_gap = 7\n", 0, &run);
  ex::ParseRunText("steps_per_second = 300\nshare.env = 0.3\nrule_blocks.keep_gap = 3\n", 1, &run);
  CHECK(run.steps_per_second == 400);
  CHECK(run.share_env == Approx(0.4));
  CHECK(run.rule_blocks.at("keep_gap") == 10);
}

TEST_CASE("runs are grouped by algorithm or by sharing mode, in the paper's order",
          "[experiment]") {
  std::vector<ex::RunData> runs(4);
  runs[0].algo = "shield-ppo";
  runs[1].algo = "ppo";
  runs[2].algo = "ppo-rs";
  runs[2].agents = 10;
  runs[2].setting = "shared";
  runs[3].algo = "ppo-rs";
  runs[3].agents = 10;
  runs[3].setting = "individual";
  for (auto& r : runs) {
    if (r.setting.empty()) r.setting = "default";
  }
  const auto single = ex::GroupRuns(runs, false);
  REQUIRE(single.size() == 2);
  CHECK(single[0].label == "ppo");
  CHECK(single[1].label == "shield-ppo");
  const auto multi = ex::GroupRuns(runs, true);
  REQUIRE(multi.size() == 2);
  CHECK(multi[0].label == "individual");
  CHECK(multi[1].label == "shared");
}
