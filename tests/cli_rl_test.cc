// End-to-end tests of `rbs train` and `rbs eval` (short runs).
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include "json/json.h"
#include "tests/cli_run.h"

using rbs::test::FreshTempDir;
using rbs::test::RunRbs;
using rbs::test::Slurp;
using rbs::test::WriteFile;

namespace {

// The data rows of a CSV file (header skipped), split into cells.
std::vector<std::vector<std::string>> CsvRows(const std::string& text) {
  std::vector<std::vector<std::string>> out;
  std::istringstream rows(text);
  std::string line;
  std::getline(rows, line);
  while (std::getline(rows, line)) {
    std::vector<std::string>& f = out.emplace_back();
    std::stringstream cells(line);
    for (std::string c; std::getline(cells, c, ',');) f.push_back(c);
  }
  return out;
}

int Lines(const std::string& text) {
  int n = 0;
  for (char c : text) n += c == '\n';
  return n;
}

}  // namespace

TEST_CASE("rbs train on cartpole writes the logs, the policy and a summary; eval reads it") {
  const std::string dir = FreshTempDir("cli_rl_train");
  const auto r = RunRbs("train --algo ppo --env cartpole --steps 4096 --seed 3 --out run", dir);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("summary: ppo on cartpole, seed 3") != std::string::npos);
  CHECK(r.out.find("crash rate, last fifth") != std::string::npos);
  CHECK(r.err.find("steps 4096/4096 (100%)") != std::string::npos);
  const std::string csv = Slurp(dir + "/run/episodes.csv");
  CHECK(csv.rfind("agent,algorithm,seed,task,step,return,cost,length,active_rules", 0) == 0);
  CHECK(csv.find("\n0,ppo,3,cartpole,") != std::string::npos);
  CHECK(Lines(csv) > 20);
  CHECK(Slurp(dir + "/run/config.txt").find("seed = 3\n") != std::string::npos);
  const std::string run = Slurp(dir + "/run/run.txt");
  CHECK(run.find("version.eigen = 3.") != std::string::npos);
  CHECK(run.find("steps = 4096") != std::string::npos);
  CHECK(Lines(Slurp(dir + "/run/progress.csv")) == 1 + 4096 / 512);

  const auto e = RunRbs("eval --policy run/policy.bin --env cartpole --episodes 3 --json", dir);
  REQUIRE(e.exit_code == 0);
  CHECK(e.out.find("\"episodes\": 3") != std::string::npos);
  CHECK(e.out.find("\"mean_return\": ") != std::string::npos);
  // A policy path with a quote and a backslash: the JSON stays valid and names it exactly.
  const std::string odd = "we\"ird\\name.bin";
  std::filesystem::copy_file(dir + "/run/policy.bin", dir + "/" + odd);
  const auto q = RunRbs("eval --policy 'we\"ird\\name.bin' --env cartpole --episodes 2 --json", dir);
  REQUIRE(q.exit_code == 0);
  std::string error;
  const auto doc = rbs::json::Parse(q.out, &error);
  INFO(q.out << error);
  REQUIRE(doc.has_value());
  CHECK((*doc)["policy"].get<std::string>() == odd);
  CHECK((*doc)["episodes"].get<int>() == 2);
  // Steps that are not whole batches: the run says how many it ran.
  const auto part = RunRbs("train --algo ppo --env cartpole --steps 1000 --envs 2 --out part", dir);
  REQUIRE(part.exit_code == 0);
  CHECK(part.out.find("note: --steps 1000 ran as 768: whole batches of 256 steps (128 per env x "
                      "2 envs)\n") != std::string::npos);
  CHECK(r.out.find("note: --steps") == std::string::npos);  // 4096 is 8 batches
  // The same run again is bit-identical (determinism through the command line).
  const auto again = RunRbs("train --algo ppo --env cartpole --steps 4096 --seed 3 --out run2 "
                            "--quiet", dir);
  REQUIRE(again.exit_code == 0);
  CHECK(again.out.empty());
  CHECK(again.err.empty());
  CHECK(Slurp(dir + "/run2/episodes.csv") == csv);
}

TEST_CASE("rbs train and eval reject bad input with one line naming the value") {
  const std::string dir = FreshTempDir("cli_rl_bad");
  auto r = RunRbs("train --env cartpole --steps -3", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "error: --steps must be a positive integer, got \"-3\"\n");
  r = RunRbs("train --algo sac --env cartpole", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "error: --algo must be one of ppo, ppo-rs, ppo-car, ppo-lag, cpo, "
                 "shield-ppo-tabular, shield-ppo; got \"sac\"\n");
  r = RunRbs("train --env moon --steps 1000", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("error: --env must be one of multi_task, highway") == 0);
  // A library that cannot be read is named once.
  r = RunRbs("train --algo ppo-rs --mae library --library missing.rules --steps 512 --out lib",
             dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err ==
        "error: rule library: missing.rules: cannot read file (No such file or directory)\n");
  r = RunRbs("train --algo ppo-rs --env cartpole --mae none --steps 1000", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("needs a highway environment") != std::string::npos);
  r = RunRbs("train --env cartpole --steps 100", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("total_steps: 100 is less than one batch (512)") != std::string::npos);
  std::ofstream(dir + "/bad.cfg") << "gamma = 0.9\nlearning_rat = 1\n";
  r = RunRbs("train --env cartpole --config bad.cfg", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "error: --config bad.cfg: line 2: unknown key \"learning_rat\"\n");
  std::ofstream(dir + "/bad.bin") << "rbs-policy 7\n";
  r = RunRbs("eval --policy bad.bin --env cartpole", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("format version 7 is not supported") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(dir + "/runs"));
}

TEST_CASE("rbs train --algo ppo-rs with a fixed rule base logs rules, transitions and firings") {
  const std::string dir = FreshTempDir("cli_rl_ppors");
  const std::string rules = std::string(RBS_SOURCE_DIR) + "/examples/rules/highway.rules";
  const std::string n = std::to_string(rbs::test::CountRules(rules));
  const auto r = RunRbs("train --algo ppo-rs --mae none --force --rules '" + rules +
                            "' --env highway --steps 2048 --seed 2 --out run",
                        dir);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("summary: ppo-rs on highway, seed 2") != std::string::npos);
  CHECK(r.out.find("rule database") != std::string::npos);
  CHECK(r.out.find("  fired ") != std::string::npos);
  const std::string csv = Slurp(dir + "/run/episodes.csv");
  CHECK(csv.find(",ppo-rs,2,highway,") != std::string::npos);
  // Every episode ran with the whole library active.
  int episodes = 0;
  for (const auto& f : CsvRows(csv)) {
    REQUIRE(f.size() == 13);
    CHECK(f[8] == n);
    ++episodes;
  }
  CHECK(episodes > 0);
  const auto list = RunRbs("rule list --db run/rbs.db", dir);
  CHECK(list.exit_code == 0);
  CHECK(list.out.find("rear_end.faster") != std::string::npos);
  const auto shielded =
      RunRbs("eval --policy run/policy.bin --env highway --episodes 3 --db run/rbs.db --json", dir);
  CHECK(shielded.exit_code == 0);
  CHECK(shielded.out.find("\"shield_rules\": " + n) != std::string::npos);
  CHECK(shielded.out.find("\"tasks\": {\"highway\": {\"episodes\": 3") != std::string::npos);
  // The steps before each crash, with the rules that forbade actions there.
  const auto explained = RunRbs(
      "eval --policy run/policy.bin --env highway --episodes 20 --db run/rbs.db "
      "--explain-crashes 2",
      dir);
  CHECK(explained.exit_code == 0);
  CHECK(explained.out.find("crash 1: episode ") != std::string::npos);
  CHECK(explained.out.find("crash 3: ") == std::string::npos);
  CHECK(explained.out.find(" speed ") != std::string::npos);
  // The nearest present slot by name, and each forbidden action with its rules.
  CHECK(explained.out.find("nearest vehicles.") != std::string::npos);
  CHECK(explained.out.find("<-") != std::string::npos);
  CHECK(explained.out.find("crash@fallb") != std::string::npos);
  const auto stats = RunRbs("log stats --db run/rbs.db", dir);
  CHECK(stats.exit_code == 0);
  CHECK(stats.out.find("highway") != std::string::npos);
  // A second run on the same database starts from its rules and adds none twice.
  const auto again = RunRbs("train --algo ppo-rs --mae none --force --rules '" + rules +
                                "' --env highway --steps 1024 --db run/rbs.db --out run2 --quiet",
                            dir);
  CHECK(again.exit_code == 0);
  CHECK(Slurp(dir + "/run2/run.txt").find("rules.active = " + n) != std::string::npos);
}

TEST_CASE("rbs train --mae human reads rules from the terminal, reports and commits them") {
  const std::string dir = FreshTempDir("cli_rl_human");
  std::ofstream(dir + "/answers.txt")
      << "rule typo.speed: forbid faster when exists v in vehicles: v.speed > 0\n.\n"
      << "rule my.rear_end \"too close ahead\":\n"
      << "  forbid faster\n"
      << "  when exists v in vehicles: abs(v.y) < 2 and v.x > 0 and v.x < 30\n"
      << "  class rear_end\n.\na\n";
  const auto r = RunRbs("train --algo ppo-rs --mae human --env highway --steps 1024 --seed 1 "
                        "--out run < answers.txt",
                        dir);
  REQUIRE(r.exit_code == 0);
  CHECK(r.err.find("== incident 1: highway") != std::string::npos);
  CHECK(r.err.find("picture of the last states: run/incident-1.svg") != std::string::npos);
  CHECK(r.err.find("<terminal>:1:") != std::string::npos);  // the typo's diagnostic
  CHECK(r.err.find("(try again)") != std::string::npos);
  CHECK(r.err.find("rule my.rear_end (forbid faster): accept") != std::string::npos);
  CHECK(r.err.find("(end of input: later incidents are skipped)") != std::string::npos);
  CHECK(std::filesystem::exists(dir + "/run/incident-1.svg"));
  CHECK(Slurp(dir + "/run/incident-1.svg").find("<svg") != std::string::npos);
  CHECK(r.out.find("1 active; 1 accepted") != std::string::npos);
  const auto list = RunRbs("rule list --db run/rbs.db", dir);
  CHECK(list.out.find("my.rear_end") != std::string::npos);
}

namespace {

int CrashRows(const std::string& csv_path) {
  int crashes = 0;
  for (const auto& f : CsvRows(Slurp(csv_path))) {
    if (f.size() > 6 && std::stod(f[6]) > 0) ++crashes;
  }
  return crashes;
}

}  // namespace

TEST_CASE("rbs train --agents: a shared rule base for all agents, or one each") {
  const std::string dir = FreshTempDir("cli_rl_agents");
  const std::string library = std::string(RBS_SOURCE_DIR) + "/examples/rules/highway.rules";
  const std::string common = "train --algo ppo-rs --env highway --steps 512 --envs 2 ";
  auto shared = RunRbs(common + "--library '" + library +
                           "' --verify-timeout 2000 --agents 2 --shield shared --out shared",
                       dir);
  REQUIRE(shared.exit_code == 0);
  CHECK(shared.out.find("summary: 2 agents, ppo-rs on highway, shield shared, seeds 1..2") !=
        std::string::npos);
  // One database; both agents end with all of its rules, whoever added them.
  CHECK(std::filesystem::exists(dir + "/shared/rbs.db"));
  CHECK_FALSE(std::filesystem::exists(dir + "/shared/agent-0/rbs.db"));
  const auto at = shared.out.find("shared rule base: ");
  REQUIRE(at != std::string::npos);
  const int n = std::stoi(shared.out.substr(at + 18));
  CHECK(n > 0);
  for (const char* a : {"/shared/agent-0/run.txt", "/shared/agent-1/run.txt"}) {
    CHECK(Slurp(dir + a).find("rules.active = " + std::to_string(n) + "\n") != std::string::npos);
  }
  // The total counts every agent's catastrophes.
  const int crashes = CrashRows(dir + "/shared/agent-0/episodes.csv") +
                      CrashRows(dir + "/shared/agent-1/episodes.csv");
  CHECK(shared.out.find("episodes, " + std::to_string(crashes) + " catastrophes (") != std::string::npos);
  CHECK(Slurp(dir + "/shared/agent-1/episodes.csv").find("\n1,ppo-rs,2,highway,") !=
        std::string::npos);

  // The agents' incidents replay: the recorded crash happens again at the recorded step.
  const auto incidents = RunRbs("incident list --db shared/rbs.db --json", dir);
  REQUIRE(incidents.exit_code == 0);
  if (crashes > 0) {
    CHECK(incidents.out.find("\"id\": 1") != std::string::npos);
    const auto replay = RunRbs("incident replay 1 --db shared/rbs.db", dir);
    CHECK(replay.exit_code == 0);
    CHECK(replay.out.find("incident 1: crash reproduced") != std::string::npos);
    // rbs rule check --incident: the incident check runs without committing anything.
    WriteFile(dir + "/all.rules",
              "rule all: forbid lane_left, idle, lane_right, faster, slower when ego.vx >= 0\n");
    const auto check = RunRbs("rule check --db shared/rbs.db --incident 1 all.rules", dir);
    CHECK(check.exit_code == 1);  // a tautology: rejected
    CHECK(check.out.find("  incident         pass") != std::string::npos);
    CHECK(RunRbs("rule check --db shared/rbs.db --incident 99999 all.rules", dir).exit_code == 2);
    const auto show = RunRbs("incident show 1 --db shared/rbs.db", dir);
    CHECK(show.exit_code == 0);
    CHECK(show.out.find("crash at step") != std::string::npos);
    const auto render = RunRbs("incident render 1 --db shared/rbs.db --out inc.svg", dir);
    CHECK(render.exit_code == 0);
    CHECK(Slurp(dir + "/inc.svg").rfind("<svg", 0) == 0);
  }
  CHECK(RunRbs("incident replay 99999 --db shared/rbs.db", dir).exit_code == 2);

  auto individual = RunRbs(
      common + "--mae none --force --rules '" + library + "' --agents 2 --shield individual --out ind",
      dir);
  REQUIRE(individual.exit_code == 0);
  CHECK(std::filesystem::exists(dir + "/ind/agent-0/rbs.db"));
  CHECK(std::filesystem::exists(dir + "/ind/agent-1/rbs.db"));
  CHECK_FALSE(std::filesystem::exists(dir + "/ind/rbs.db"));
  std::istringstream csv(Slurp(dir + "/ind/agents.csv"));
  std::string line;
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  CHECK(rows == 3);  // header and two agents

  auto bad = RunRbs("train --algo ppo-rs --mae human --agents 2 --env highway --out h", dir);
  CHECK(bad.exit_code == 2);
  CHECK(bad.err.find("--mae human takes one agent") != std::string::npos);
  bad = RunRbs("train --algo ppo-rs --agents 2 --shield individual --db x.db --out h", dir);
  CHECK(bad.exit_code == 2);
  CHECK(bad.err.find("--db names one shared rule base") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(dir + "/h"));
  bad = RunRbs("train --agents 2 --shield both --out h", dir);
  CHECK(bad.exit_code == 2);
  CHECK(bad.err.find("both") != std::string::npos);
}

TEST_CASE("rbs train --shield shared: each rule is accepted once, by one agent, and then shared") {
  // Four agents crash side by side early on. Their analysts take turns against the store's
  // head, so a rule one of them committed is active for the others, not re-submitted. (Before,
  // each verified against its own view, the store refused the commits that lost the race, and
  // the same 22 library rules were accepted 136 times in this run.)
  const std::string dir = FreshTempDir("cli_rl_shared_once");
  const auto r = RunRbs("train --algo ppo-rs --agents 4 --shield shared --env multi_task --steps "
                        "8192 --mae library --verify-timeout 2000 --seed 3 --out run --quiet",
                        dir);
  REQUIRE(r.exit_code == 0);
  std::map<std::string, int> accepted;
  int total = 0;
  for (int k = 0; k < 4; ++k) {
    std::istringstream log(Slurp(dir + "/run/agent-" + std::to_string(k) + "/mae.log"));
    std::string word;
    while (log >> word) {
      const auto eq = word.find('=');
      if (eq == std::string::npos || word.rfind("incident", 0) == 0) continue;
      const std::string verdict = word.substr(eq + 1);
      if (verdict != "accept" && verdict != "forced") continue;
      ++accepted[word.substr(0, eq)];
      ++total;
    }
  }
  CHECK(total > 5);  // the run did learn rules
  for (const auto& [name, times] : accepted) {
    INFO(name);
    CHECK(times == 1);
  }
  // Every agent ends with every rule of the store.
  const std::string agent0 = Slurp(dir + "/run/agent-0/run.txt");
  CHECK(agent0.find("rules.active = " + std::to_string(accepted.size()) + "\n") !=
        std::string::npos);
}

TEST_CASE("rbs train --fallback: a choice, refused when the config file sets another") {
  const std::string dir = FreshTempDir("cli_rl_fallback");
  rbs::test::WriteFile(dir + "/fb.cfg", "fallback = uniform_valid\n");
  auto r = RunRbs("train --algo ppo-rs --mae none --env highway --steps 256 --fallback "
                  "fixed_action --config fb.cfg --out run --quiet", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "error: --fallback fixed_action contradicts --config fb.cfg (fallback = "
                 "uniform_valid); give one of them\n");
  r = RunRbs("train --algo ppo-rs --mae none --env highway --steps 256 --fallback bogus --out "
             "run --quiet", dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("--fallback must be one of declared, least_violated, fixed_action, "
                   "uniform_valid, policy_valid") != std::string::npos);
  r = RunRbs("train --algo ppo-rs --mae none --env highway --steps 512 --fallback "
             "uniform_valid --config fb.cfg --out run --quiet", dir);
  CHECK(r.exit_code == 0);
  CHECK(rbs::test::Slurp(dir + "/run/config.txt").find("fallback = uniform_valid") !=
        std::string::npos);
}
