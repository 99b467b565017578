#include "loop/incident_replay.h"

#include <optional>

#include "loop/errors.h"
#include "sim/scene.h"

namespace rbs::loop {

sim::World IncidentWorld(const rulebase::IncidentRecord& incident) {
  std::string error;
  std::optional<sim::World> world = sim::World::Create(incident.scenario, std::nullopt, &error);
  if (!world) {
    throw InputError("incident " + std::to_string(incident.id) + ": scenario '" +
                     incident.scenario + "': " + error);
  }
  return *world;
}

IncidentReplayResult ReplayIncident(const rulebase::IncidentRecord& incident) {
  std::vector<sim::Action> actions;
  for (int a : incident.actions) actions.push_back(static_cast<sim::Action>(a));
  const sim::EpisodeReplay r = sim::ReplayEpisode(IncidentWorld(incident), incident.seed, actions);
  return {.reproduced = r.crashed && r.crash_step == incident.step,
          .crashed = r.crashed,
          .crash_step = r.crash_step};
}

std::vector<sim::World> EpisodeFrames(sim::World world, std::uint64_t seed,
                                      const std::vector<int>& actions, int last) {
  world.Reset(seed);
  std::vector<sim::World> frames{world};
  for (int a : actions) {
    const sim::StepResult s = world.Step(static_cast<sim::Action>(a));
    frames.push_back(world);
    if (s.terminated || s.truncated) break;
  }
  const std::size_t keep = static_cast<std::size_t>(last);
  if (frames.size() > keep) frames.erase(frames.begin(), frames.end() - static_cast<long>(keep));
  return frames;
}

audit::RootCause ExplainIncident(const rulebase::Schema& schema, const std::string& library_path,
                                 const rulebase::IncidentRecord& incident) {
  if (incident.observations.size() != incident.actions.size()) return {};
  std::string error;
  const auto analyst = audit::LibraryAnalyst::Load(schema, library_path, &error);
  if (!analyst) throw InputError(error);
  return analyst->Analyze({incident.observations, incident.actions});
}

}  // namespace rbs::loop
