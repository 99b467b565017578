// End-to-end tests of `rbs sim ...` and `rbs schema`.
#include <catch2/catch.hpp>

#include <fstream>
#include <sstream>

#include "json/json.h"
#include "tests/cli_run.h"

using rbs::test::FreshTempDir;
using rbs::test::RunRbs;
using rbs::test::Slurp;
using rbs::test::WriteFile;

TEST_CASE("rbs schema --json reproduces the features of examples/schemas/highway.json") {
  const auto r = RunRbs("schema --json");
  REQUIRE(r.exit_code == 0);
  std::string error;
  const auto ours = rbs::json::Parse(r.out, &error);
  const auto file =
      rbs::json::Parse(Slurp(std::string(RBS_SOURCE_DIR) + "/examples/schemas/highway.json"), &error);
  REQUIRE(ours);
  REQUIRE(file);
  const auto& a = ours->at("features");
  const auto& b = file->at("features");
  REQUIRE(a.size() == b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    INFO(b[i].at("name").get<std::string>());
    for (const char* key : {"name", "group", "type", "unit"}) {
      CHECK(a[i].at(key).get<std::string>() == b[i].at(key).get<std::string>());
    }
    CHECK(a[i].at("lo").get<double>() == b[i].at("lo").get<double>());
    CHECK(a[i].at("hi").get<double>() == b[i].at("hi").get<double>());
  }
}

TEST_CASE("rbs schema prints the table; --task shows the valid actions") {
  const auto r = RunRbs("schema --task intersection");
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("valid actions idle faster slower") != std::string::npos);
  CHECK(r.out.find("vehicles.9.sin_h") != std::string::npos);
  CHECK(RunRbs("schema --task moon").exit_code == 2);
}

TEST_CASE("rbs sim run prints episodes and a summary, deterministically") {
  const auto a = RunRbs("sim run --task merge --episodes 3 --seed 5");
  REQUIRE(a.exit_code == 0);
  CHECK(a.out.find("episode 2  seed 7  task merge") != std::string::npos);
  CHECK(a.out.find("summary: 3 episodes") != std::string::npos);
  CHECK(RunRbs("sim run --task merge --episodes 3 --seed 5").out == a.out);
  const std::string dir = FreshTempDir("cli_sim_run");
  const auto j = RunRbs("sim run --task multi_task --episodes 2 --json --render " + dir + "/e.svg");
  CHECK(j.exit_code == 0);
  CHECK(j.out.find("\"crash_rate\"") != std::string::npos);
  // One JSON document per line (two episodes and the summary), written by the one JSON writer.
  std::istringstream lines(j.out);
  std::string line;
  int documents = 0;
  while (std::getline(lines, line)) {
    std::string error;
    INFO(line);
    const auto doc = rbs::json::Parse(line, &error);
    REQUIRE(doc.has_value());
    ++documents;
    if (documents <= 2) CHECK((*doc)["episode"].get<int>() == documents - 1);
  }
  CHECK(documents == 3);
  CHECK(Slurp(dir + "/e.svg").rfind("<svg", 0) == 0);
  const auto bad = RunRbs("sim run --task moon");
  CHECK(bad.exit_code == 2);
  CHECK(bad.err.rfind("error: --task must be one of", 0) == 0);
  const auto cfg = RunRbs("sim run --task highway --config \"lanes_count=9\"");
  CHECK(cfg.exit_code == 2);
  CHECK(cfg.err == "error: --config: lanes_count must be in [1, 8], got 9\n");
}

TEST_CASE("rbs sim replay writes the trace; bad scenes exit 2 naming the JSON path") {
  const std::string dir = FreshTempDir("cli_sim_replay");
  WriteFile(dir + "/s.json", R"({"scenario": "straight", "config": {"lanes_count": 2},
    "vehicles": [{"role": "ego", "lane": ["0", "1", 0], "s": 0, "speed": 20},
                 {"role": "obstacle", "lane": ["0", "1", 0], "s": 60}],
    "actions": ["IDLE", "IDLE", "IDLE"]})");
  const auto r = RunRbs("sim replay " + dir + "/s.json --trace " + dir + "/t.csv --render " + dir +
                        "/t.svg");
  REQUIRE(r.exit_code == 0);
  const std::string csv = Slurp(dir + "/t.csv");
  CHECK(csv.rfind("step,index,role,x,y,heading,speed,lane_from,lane_to,lane_id,crashed\n"
                  "0,0,ego,0.000000,0.000000,0.000000,20.000000,0,1,0,0\n", 0) == 0);
  CHECK(csv.find("\n3,0,ego,") != std::string::npos);
  CHECK(csv.find(",1\n") != std::string::npos);  // the ego hits the obstacle and stays crashed
  CHECK(r.out.find("crashed") != std::string::npos);
  WriteFile(dir + "/bad.json", R"({"scenario": "straight", "vehicles": [
    {"role": "ego", "lane": ["0", "1", 0], "speed": 20},
    {"role": "idm", "lane": ["0", "1", 0], "speed": "fast"}]})");
  const auto bad = RunRbs("sim replay " + dir + "/bad.json");
  CHECK(bad.exit_code == 2);
  CHECK(bad.err == "error: " + dir + "/bad.json: $.vehicles[1].speed: must be a number, got a string\n");
  CHECK(RunRbs("sim replay " + dir + "/missing.json").exit_code == 2);
  // --compare: the trace agrees with itself (exit 0) and not with a shifted copy (exit 1).
  const auto same = RunRbs("sim replay " + dir + "/s.json --compare " + dir + "/t.csv");
  CHECK(same.exit_code == 0);
  CHECK(same.out.find("trace agrees with") != std::string::npos);
  std::string shifted = csv;
  shifted.replace(shifted.find("\n1,0,ego,") + 9, 2, "21");
  WriteFile(dir + "/shifted.csv", shifted);
  const auto diff = RunRbs("sim replay " + dir + "/s.json --compare " + dir + "/shifted.csv");
  CHECK(diff.exit_code == 1);
  CHECK(diff.err.find("row 3 (step 1, index 0): x 20.000000 vs expected 21.000000") !=
        std::string::npos);
}

TEST_CASE("rbs sim bench prints a row per case") {
  const auto r = RunRbs("sim bench --task two-way-v0 --steps 300 --threads 2");
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("two-way-v0") != std::string::npos);
  CHECK(r.out.find("steps/s") != std::string::npos);
  CHECK(r.out.find("n/a") == std::string::npos);  // highway-env and envpool figures exist
  // A paper task has no reference figures: "n/a", not a ratio of 0.
  const auto paper = RunRbs("sim bench --task two_way --steps 300 --threads 1");
  CHECK(paper.exit_code == 0);
  CHECK(paper.out.find("two_way (paper task)") != std::string::npos);
  CHECK(paper.out.find("      n/a       n/a      n/a") != std::string::npos);
  CHECK(RunRbs("sim bench --task nothing").exit_code == 2);
  CHECK(RunRbs("sim fly").exit_code == 2);
}
