// What the training entry points give a front end that is not `rbs train` (the Python module):
// TrainOptions::stop_requested and config_text, and OpenLiveRuleShield driven step by step.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "loop/errors.h"
#include "loop/sim_env.h"
#include "loop/training_session.h"
#include "sim/world.h"

namespace {

using namespace rbs::loop;

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string Fresh(const std::string& name) {
  const std::string dir = std::string(RBS_TEST_TMP) + "/" + name;
  std::filesystem::remove_all(dir);
  return dir;
}

TEST_CASE("stop_requested ends a run after the iteration and writes its files", "[front_end]") {
  TrainOptions o;
  o.algo = "ppo";
  o.env = "highway";
  o.steps = 100 * 512;  // 100 iterations of 4 envs x 128 steps
  o.seed = 2;
  o.out = Fresh("stop-run");
  int iterations = 0;
  o.on_progress = [&](const TrainProgress&) { ++iterations; };
  o.stop_requested = [&] { return iterations >= 3; };
  const TrainSummary s = RunTraining(o);
  CHECK(s.stopped);
  CHECK(s.steps == 3 * 512);
  const std::string run = Slurp(o.out + "/run.txt");
  CHECK(run.find("\nsteps = 1536\n") != std::string::npos);
  CHECK(run.find("\nstopped = true\n") != std::string::npos);
  CHECK(std::filesystem::exists(o.out + "/policy.bin"));

  // Without a stop the run.txt has no such line.
  o.stop_requested = nullptr;
  o.steps = 512;
  o.out = Fresh("no-stop-run");
  CHECK_FALSE(RunTraining(o).stopped);
  CHECK(Slurp(o.out + "/run.txt").find("stopped") == std::string::npos);
}

TEST_CASE("config_text is a config file's settings as text", "[front_end]") {
  const std::string settings = "learning_rate = 0.001\nnum_steps = 64\n";
  TrainOptions o;
  o.algo = "ppo";
  o.env = "highway";
  o.steps = 1024;
  o.seed = 4;
  o.config_file = Fresh("config-file") + ".txt";
  std::ofstream(o.config_file) << settings;
  o.out = Fresh("config-file-run");
  RunTraining(o);
  TrainOptions t = o;
  t.config_file.clear();
  t.config_text = settings;
  t.out = Fresh("config-text-run");
  RunTraining(t);
  CHECK(Slurp(o.out + "/config.txt") == Slurp(t.out + "/config.txt"));
  CHECK(Slurp(o.out + "/episodes.csv") == Slurp(t.out + "/episodes.csv"));
  CHECK(Slurp(o.out + "/policy.bin") == Slurp(t.out + "/policy.bin"));

  t.config_text = "learning_rat = 1\n";
  REQUIRE_THROWS_AS(RunTraining(t), InputError);
  try {
    RunTraining(t);
  } catch (const InputError& e) {
    CHECK(std::string(e.what()).rfind("config: ", 0) == 0);
  }
  t.config_file = o.config_file;
  REQUIRE_THROWS_WITH(RunTraining(t), Catch::Contains("or from a config text, not both"));
}

TEST_CASE("OpenLiveRuleShield: a crash is stored and analysed, its rules mask at once",
          "[front_end]") {
  const std::string dir = Fresh("live");
  std::filesystem::create_directories(dir);
  TrainOptions o;
  o.algo = "test";
  o.env = "highway";
  o.seed = 3;
  o.db = dir + "/rbs.db";
  o.out = dir;
  o.mae = "library";
  o.library_file = std::string(RBS_SOURCE_DIR) + "/examples/rules/highway.rules";
  o.verify_timeout_ms = 2000;
  std::unique_ptr<LiveRuleShield> live = OpenLiveRuleShield(o);
  RuleShield& shield = live->shield();
  CHECK(shield.ActiveRuleCount() == 0);
  CHECK(live->store().last_incident_id() == 0);

  // Highway from seed 3, always faster: a crash within a few steps.
  std::string error;
  std::optional<rbs::sim::World> world = rbs::sim::World::Create("highway", std::nullopt, &error);
  REQUIRE(world);
  world->Reset(3);
  rbs::rl::Incident incident;
  incident.episode_seed = 3;
  std::vector<double> obs(static_cast<size_t>(rbs::sim::kObservationSize));
  const int faster = static_cast<int>(rbs::sim::Action::kFaster);
  bool crashed = false;
  for (int t = 0; t < 50 && !crashed; ++t) {
    world->Observation(obs);
    CHECK(shield.Forbidden(obs) == 0u);
    incident.observations.push_back(obs);
    incident.actions.push_back(faster);
    crashed = world->Step(rbs::sim::Action::kFaster).crashed;
  }
  REQUIRE(crashed);
  incident.task = static_cast<int>(world->task());
  const int added = shield.OnIncident(incident);
  CHECK(added > 0);
  CHECK(shield.ActiveRuleCount() == added);
  CHECK(live->store().last_incident_id() == 1);
  const auto stored = live->store().store().GetIncident(1);
  REQUIRE(stored);
  CHECK(stored->seed == 3);
  CHECK(stored->actions == incident.actions);
  CHECK(stored->run_id.rfind("test-highway-seed3-", 0) == 0);
  // The step the library blames is now forbidden faster.
  REQUIRE(stored->root_cause_step >= 0);
  const auto& at = incident.observations[static_cast<size_t>(stored->root_cause_step)];
  CHECK((shield.Forbidden(at) >> faster & 1u) == 1u);
  shield.OnEpisodeEnd(incident, true);

  TrainOptions bad = o;
  bad.mae = "oracle";
  REQUIRE_THROWS_WITH(OpenLiveRuleShield(bad), Catch::Contains("--mae must be one of"));
}

}  // namespace

TEST_CASE("algorithm and analyst names parse once into their enums, from one list each") {
  using rbs::loop::Algorithm;
  using rbs::loop::Analyst;
  CHECK(rbs::loop::ParseAlgorithm("ppo") == Algorithm::kPpo);
  CHECK(rbs::loop::ParseAlgorithm("ppo-rs") == Algorithm::kPpoRs);
  CHECK(rbs::loop::ParseAlgorithm("shield-ppo") == Algorithm::kShieldPpo);
  CHECK_FALSE(rbs::loop::ParseAlgorithm("PPO-RS").has_value());
  for (std::size_t i = 0; i < rbs::loop::Algorithms().size(); ++i) {
    CHECK(rbs::loop::ParseAlgorithm(rbs::loop::Algorithms()[i]) == static_cast<Algorithm>(i));
  }
  CHECK(rbs::loop::ParseAnalyst("library+synth") == Analyst::kLibrarySynth);
  CHECK(rbs::loop::ParseAnalyst("none") == Analyst::kNone);
  CHECK_FALSE(rbs::loop::ParseAnalyst("library + synth").has_value());
  CHECK(rbs::loop::AnalystNames().size() == 5);
  CHECK(rbs::loop::ReadsLibrary(Analyst::kLibrarySynth));
  CHECK_FALSE(rbs::loop::ReadsLibrary(Analyst::kSynth));
  CHECK(rbs::loop::WritesMaeLog(Analyst::kSynth));
  CHECK_FALSE(rbs::loop::WritesMaeLog(Analyst::kHuman));
}
