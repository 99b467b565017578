// The falsify loop: search, analyse the avoidable crashes, commit rules, search again.
#include "loop/falsify_loop.h"

#include <map>
#include <set>

#include "loop/errors.h"
#include "loop/rule_shield.h"
#include "loop/sim_env.h"
#include "loop/synth_mae.h"
#include "loop/training_store.h"

namespace rbs::loop {

const char* FalsifyAnalystName(FalsifyAnalyst analyst) {
  return analyst == FalsifyAnalyst::kSynth ? "synth" : "library+synth";
}

std::optional<FalsifyAnalyst> ParseFalsifyAnalyst(std::string_view name) {
  if (name == "synth") return FalsifyAnalyst::kSynth;
  if (name == "library+synth") return FalsifyAnalyst::kLibrarySynth;
  return std::nullopt;
}

const std::vector<std::string>& FalsifyAnalystNames() {
  static const std::vector<std::string> kNames = {"synth", "library+synth"};
  return kNames;
}

namespace {

std::set<std::string> RuleNames(const std::vector<rulebase::Rule>& rules) {
  std::set<std::string> out;
  for (const rulebase::Rule& r : rules) out.insert(r.name);
  return out;
}

// The first crash of each avoidable group, largest groups first, at most `limit`.
std::vector<int> Chosen(const FalsifyResult& result, int limit) {
  std::vector<int> out;
  for (const CrashGroup& g : GroupCrashes(result)) {
    if (static_cast<int>(out.size()) >= limit) break;
    if (g.leak_class == LeakClass::kGap || g.leak_class == LeakClass::kFallbackResolvable) {
      out.push_back(g.crashes.front());
    }
  }
  return out;
}

// Hands the chosen crashes to the analyst; returns the names of the rules the base gained.
std::vector<std::string> Analyse(const FalsifyLoopConfig& config, int round,
                                 const FalsifyResult& result, const std::vector<int>& chosen) {
  const rulebase::Schema& schema = HighwaySchema();
  const std::string run_id = "falsify-" + std::to_string(config.search.seed) + "-round-" +
                             std::to_string(round);
  TrainingStore store(config.search.db, schema, run_id, config.search.seed);
  const std::set<std::string> before = RuleNames(store.ActiveRules());
  SynthMaeOptions so;
  so.counterfactual = config.search.explain;
  so.verifier.timeout_ms = config.verify_timeout_ms;
  if (config.analyst == FalsifyAnalyst::kLibrarySynth) {
    if (config.library_path.empty()) {
      throw InputError("--analyst library+synth needs the rule library (--library)");
    }
    so.library_path = config.library_path;
  }
  auto task_name = [](int task) { return TaskName("multi_task", task); };
  SynthMae mae(schema, "multi_task", run_id, so, task_name);
  mae.SetStore(&store);
  // Each incident's episode starts from its crash scene (the incident's episode number).
  std::map<int, sim::World> starts;
  for (std::size_t k = 0; k < chosen.size(); ++k) {
    starts.emplace(static_cast<int>(k), SceneWorld(result.crashes[chosen[k]].scene_text));
  }
  mae.SetEpisodeStart([&starts](const rl::Incident& incident) {
    return starts.at(incident.episode);
  });
  RuleShield shield(schema, RuleShield::MakeHolder(schema, store.ActiveRules()), &mae, nullptr);
  shield.SetStore(&store, task_name);
  for (std::size_t k = 0; k < chosen.size(); ++k) {
    const FoundCrash& c = result.crashes[chosen[k]];
    rl::Incident incident;
    incident.episode = static_cast<int>(k);
    incident.task = static_cast<int>(*sim::ParseTask(c.task));
    incident.actions = c.run.actions;
    incident.observations = c.run.observations;
    shield.OnIncident(incident);
  }
  store.Flush();
  std::vector<std::string> added;
  for (const std::string& name : RuleNames(store.ActiveRules())) {
    if (before.count(name) == 0) added.push_back(name);
  }
  return added;
}

}  // namespace

std::vector<FalsifyRound> RunFalsifyLoop(
    const FalsifyLoopConfig& config,
    const std::function<void(int round, const FalsifyProgress&)>& progress) {
  if (config.search.db.empty()) throw InputError("--analyst needs --db (the base it adds to)");
  if (config.rounds < 1) {
    throw InputError("--rounds must be >= 1, got " + std::to_string(config.rounds));
  }
  if (config.incidents_per_round < 1) {
    throw InputError("--incidents must be >= 1, got " +
                     std::to_string(config.incidents_per_round));
  }
  if (config.search.method == FalsifyMethod::kSeeds) {
    throw InputError("--analyst works on scenes: --method random or cem, not seeds");
  }
  std::vector<FalsifyRound> rounds;
  for (int r = 1; r <= config.rounds; ++r) {
    FalsifyRound round;
    round.round = r;
    Falsifier falsifier(config.search);  // reads the base as it is now
    round.result = falsifier.Run([&](const FalsifyProgress& p) {
      if (progress) progress(r, p);
    });
    const std::vector<int> chosen = Chosen(round.result, config.incidents_per_round);
    round.incidents = static_cast<int>(chosen.size());
    if (r < config.rounds && !chosen.empty()) {
      round.rules_added = Analyse(config, r, round.result, chosen);
    }
    rounds.push_back(std::move(round));
  }
  return rounds;
}

}  // namespace rbs::loop
