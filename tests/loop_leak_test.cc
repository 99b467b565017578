// Leak accounting (issue 22, part 1; loop/leak_accounting.h, loop/incident_leaks.h): one
// hand-checkable case per class on committed scenes, the table's counts, and a real short
// training run with the library analyst whose every crash gets a class judged by the rule-set
// snapshot that was in force.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "loop/incident_leaks.h"
#include "loop/leak_accounting.h"
#include "loop/sim_env.h"
#include "loop/training_session.h"
#include "rulebase/rules.h"
#include "sim/scene.h"
#include "tests/loop_test_util.h"
#include "tests/test_scale.h"

namespace rbs::loop::leak_test {
namespace {

using rbs::test::LoadScene;

// The scene's actions up to the crash, and the observation before each.
struct Episode {
  std::vector<int> actions;
  std::vector<std::vector<double>> observations;
};
Episode ToCrash(const sim::Scene& scene) {
  sim::World w = scene.world;
  Episode e;
  for (sim::Action a : scene.actions) {
    e.observations.emplace_back(sim::kObservationSize);
    w.Observation(e.observations.back());
    e.actions.push_back(static_cast<int>(a));
    if (w.Step(a).crashed) return e;
  }
  return {};
}

std::shared_ptr<const rulebase::CompiledShield> Rules(const std::string& text) {
  rulebase::RuleParseResult r = rulebase::ParseRules(text, "test.rules", HighwaySchema());
  REQUIRE(r.ok());
  return rulebase::CompiledShield::Compile(HighwaySchema(), std::move(r.rules));
}

const char* kForbidAll = "rule all: forbid lane_left, idle, lane_right, faster, slower when true";

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST_CASE("leak classes: one hand-checked case each, on committed scenes", "[leak]") {
  const CounterfactualOptions options{.horizon = 5};
  const sim::Scene avoidable = LoadScene("avoidable_rear_end.json");
  const Episode e = ToCrash(avoidable);
  REQUIRE(e.actions.size() >= 2);
  const CounterfactualCause cause = FindCounterfactualCause(avoidable.world, e.actions, options);
  REQUIRE(cause.status == CounterfactualStatus::kAvoidable);
  REQUIRE(cause.action == static_cast<int>(sim::Action::kIdle));

  // No rules: idle was allowed where another action avoids the crash: a missing rule.
  const LeakJudgement gap = ClassifyLeak(avoidable.world, e.actions, e.observations, Rules(""),
                                         options);
  CHECK(gap.leak_class == LeakClass::kGap);
  CHECK(gap.step == cause.step);
  CHECK(gap.forbidden == 0);
  CHECK_FALSE(gap.alternative_forbidden);
  CHECK(DescribeLeak(gap).rfind("gap: step " + std::to_string(cause.step) + " (idle allowed)", 0) ==
        0);

  // Everything forbidden: the fallback chose, and the forbidden alternative survives.
  const LeakJudgement resolvable =
      ClassifyLeak(avoidable.world, e.actions, e.observations, Rules(kForbidAll), options);
  CHECK(resolvable.leak_class == LeakClass::kFallbackResolvable);
  CHECK(resolvable.step == cause.step);
  CHECK((resolvable.valid & ~resolvable.forbidden) == 0);
  CHECK(resolvable.alternative_forbidden);

  // Only the surviving alternative forbidden: still a gap (idle was allowed), and the survivor
  // is reported as forbidden.
  const std::string alt = std::string(sim::ActionRuleName(static_cast<sim::Action>(
      cause.alternative)));
  const LeakJudgement gap_forbidden_alt = ClassifyLeak(
      avoidable.world, e.actions, e.observations,
      Rules("rule x: forbid " + alt + " when true"), options);
  CHECK(gap_forbidden_alt.leak_class == LeakClass::kGap);
  CHECK(gap_forbidden_alt.alternative_forbidden);

  // The crash-time rules forbid idle but allow other actions: idle could not have been chosen
  // under them, so a newer rule than the step is in force: undecided, said why.
  const LeakJudgement newer = ClassifyLeak(avoidable.world, e.actions, e.observations,
                                           Rules("rule x: forbid idle when true"), options);
  CHECK(newer.leak_class == LeakClass::kUndecided);
  CHECK(newer.reason.find("a rule newer than the step") != std::string::npos);

  const sim::Scene unavoidable = LoadScene("unavoidable_crash.json");
  const Episode u = ToCrash(unavoidable);
  REQUIRE(u.actions.size() == 1);
  const LeakJudgement none =
      ClassifyLeak(unavoidable.world, u.actions, u.observations, Rules(""), options);
  CHECK(none.leak_class == LeakClass::kUnavoidable);
  CHECK(none.step == 0);  // the crash step
  const LeakJudgement inevitable =
      ClassifyLeak(unavoidable.world, u.actions, u.observations, Rules(kForbidAll), options);
  CHECK(inevitable.leak_class == LeakClass::kFallbackInevitable);
  CHECK(inevitable.step == 0);

  // Undecided: the budget runs out, the replay does not crash, observations are missing.
  const LeakJudgement budget = ClassifyLeak(avoidable.world, e.actions, e.observations, Rules(""),
                                            {.horizon = 5, .max_rollout_steps = 1});
  CHECK(budget.leak_class == LeakClass::kUndecided);
  CHECK(budget.reason.find("budget of 1 simulated steps") != std::string::npos);
  std::vector<int> short_actions(e.actions.begin(), e.actions.end() - 1);
  std::vector<std::vector<double>> short_obs(e.observations.begin(), e.observations.end() - 1);
  CHECK(ClassifyLeak(avoidable.world, short_actions, short_obs, Rules(""), options).leak_class ==
        LeakClass::kUndecided);
  CHECK(ClassifyLeak(avoidable.world, e.actions, {}, Rules(""), options).reason ==
        "the incident has 0 observations for " + std::to_string(e.actions.size()) + " actions");

  // Which rules forbade what, per step.
  const auto per_step =
      ForbiddenPerStep(Rules(kForbidAll + std::string("\nrule y: forbid idle when true")),
                       e.observations);
  REQUIRE(per_step.size() == e.observations.size());
  CHECK(per_step[0].forbidden == 0x1fu);
  CHECK(per_step[0].rules[static_cast<size_t>(sim::Action::kIdle)] ==
        std::vector<std::string>{"all", "y"});
  CHECK(per_step[0].rules[static_cast<size_t>(sim::Action::kFaster)] ==
        std::vector<std::string>{"all"});
}

TEST_CASE("leak table: whole run, last fifth and per task; run.txt lines", "[leak]") {
  for (int k = 0; k < kLeakClassCount; ++k) {
    const LeakClass c = static_cast<LeakClass>(k);
    CHECK(LeakClassFromName(LeakClassName(c)) == c);
  }
  CHECK_FALSE(LeakClassFromName("leak"));
  // 100 steps: the last fifth starts at step 80.
  const std::vector<LeakRecord> records = {
      {.task = "merge", .train_step = 10, .leak_class = LeakClass::kGap},
      {.task = "merge", .train_step = 85, .leak_class = LeakClass::kGap},
      {.task = "highway", .train_step = 80, .leak_class = LeakClass::kFallbackResolvable},
      {.task = "highway", .train_step = 79, .leak_class = LeakClass::kUnavoidable},
      {.task = "highway", .train_step = -1, .leak_class = LeakClass::kUndecided}};
  const LeakTable t = BuildLeakTable(records, 100);
  CHECK(t.all.total() == 5);
  CHECK(t.last_fifth.total() == 2);
  CHECK(t.all[LeakClass::kGap] == 2);
  CHECK(t.last_fifth[LeakClass::kGap] == 1);
  CHECK(t.last_fifth[LeakClass::kFallbackResolvable] == 1);
  REQUIRE(t.tasks.size() == 2);
  CHECK(t.tasks[0].task == "highway");
  CHECK(t.tasks[0].all.total() == 3);
  CHECK(t.tasks[0].last_fifth.total() == 1);
  CHECK(t.tasks[1].all[LeakClass::kGap] == 2);
  const std::string run = LeakTableRunText(t);
  CHECK(run.find("leak.gap = 2\n") != std::string::npos);
  CHECK(run.find("leak.last_fifth.gap = 1\n") != std::string::npos);
  CHECK(run.find("leak.task.highway.last_fifth.fallback-resolvable = 1\n") != std::string::npos);
  CHECK(run.find("leak.task.merge.unavoidable = 0\n") != std::string::npos);
  const std::string text = LeakTableText(t);
  CHECK(text.find("whole run/last fifth") != std::string::npos);
  CHECK(text.find("  gap ") != std::string::npos);
  CHECK(text.find("2/1") != std::string::npos);
  // Without a total there is no last fifth.
  CHECK(BuildLeakTable(records, 0).last_fifth.total() == 0);
}

TEST_CASE("leak accounting on a short training run with the library analyst", "[leak]") {
  TrainOptions o;
  o.algo = "ppo-rs";
  o.env = "multi_task";
  o.steps = test::Scaled(8192, 1024);
  o.seed = 1;
  o.mae = "library";
  o.library_file = std::string(RBS_SOURCE_DIR) + "/examples/rules/highway.rules";
  o.verify_timeout_ms = 2000;
  o.out = std::string(RBS_TEST_TMP) + "/leak-run";
  std::filesystem::remove_all(o.out);
  const TrainSummary s = RunTraining(o);
  REQUIRE(s.catastrophes > 0);
  REQUIRE(s.leak);
  const LeakTable& t = *s.leak;
  // Every crash got a class; the counts add up over classes, tasks and windows.
  CHECK(s.incidents == s.catastrophes);
  CHECK(t.all.total() == s.incidents);
  for (int k = 0; k < kLeakClassCount; ++k) {
    std::int64_t all = 0, last = 0;
    for (const LeakTable::Row& r : t.tasks) {
      all += r.all.n[static_cast<size_t>(k)];
      last += r.last_fifth.n[static_cast<size_t>(k)];
    }
    CHECK(all == t.all.n[static_cast<size_t>(k)]);
    CHECK(last == t.last_fifth.n[static_cast<size_t>(k)]);
    CHECK(t.last_fifth.n[static_cast<size_t>(k)] <= t.all.n[static_cast<size_t>(k)]);
  }
  CHECK(t.simulated_steps > 0);
  CHECK(t.seconds > 0);
  CHECK(t.seconds < s.seconds);
  const std::string run = Slurp(o.out + "/run.txt");
  CHECK(run.find("leak.gap = " + std::to_string(t.all[LeakClass::kGap]) + "\n") !=
        std::string::npos);
  CHECK(run.find("leak.last_fifth.fallback-resolvable = " +
                 std::to_string(t.last_fifth[LeakClass::kFallbackResolvable]) + "\n") !=
        std::string::npos);
  CHECK(run.find("leak.share = ") != std::string::npos);

  // The store: every incident has its class, the snapshot in force and the trainer's step; a
  // fresh classification against that snapshot gives the stored class.
  const auto store =
      rulebase::Store::Open(o.out + "/rbs.db", HighwaySchema(), {.read_only = true});
  const auto incidents = store->ListIncidents();
  REQUIRE(static_cast<int>(incidents.size()) == s.incidents);
  const std::int64_t from = s.steps - s.steps / 5;
  std::int64_t last_fifth = 0, judged_empty = 0;
  for (const rulebase::IncidentRecord& listed : incidents) {
    INFO("incident " << listed.id);
    REQUIRE(LeakClassFromName(listed.leak_class));
    REQUIRE(listed.ruleset_id);
    CHECK(listed.train_step > 0);
    if (listed.train_step >= from) ++last_fifth;
    const auto full = store->GetIncident(listed.id);
    const LeakJudgement j = ClassifyIncident(
        *store, *full, {.horizon = o.synth_horizon, .max_rollout_steps = o.synth_budget});
    CHECK(LeakClassName(j.leak_class) == listed.leak_class);
    CHECK(j.step == listed.leak_step);
    // A crash before any rule existed forbade nothing: never a fallback class.
    if (store->RuleSetRules(*listed.ruleset_id)->empty()) {
      ++judged_empty;
      CHECK(j.forbidden == 0);
      CHECK(j.leak_class != LeakClass::kFallbackResolvable);
      CHECK(j.leak_class != LeakClass::kFallbackInevitable);
    }
  }
  CHECK(judged_empty >= 1);  // the first crash came before the first rule
  CHECK(last_fifth == t.last_fifth.total());
  // `rbs incident list`'s tables: the stored classes, nothing classified again.
  const StoredLeaks stored = StoredLeakTables(*store, {});
  REQUIRE(stored.runs.size() == 1);
  CHECK(stored.runs[0].classified_now == 0);
  CHECK(stored.runs[0].table.all.n == t.all.n);
  CHECK(stored.runs[0].table.last_fifth.n == t.last_fifth.n);
}

}  // namespace
}  // namespace rbs::loop::leak_test
