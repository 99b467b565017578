#pragma once
// Stored incidents re-simulated (rules.md section 6): an incident is its scenario, episode seed
// and actions, so the simulator can replay it, confirm the crash and draw its last states. The
// root cause is found by the library analyst of audit/ (audit::LibraryAnalyst).
#include <cstdint>
#include <string>
#include <vector>

#include "audit/library_analyst.h"
#include "rulebase/schema.h"
#include "rulebase/store.h"
#include "sim/world.h"

namespace rbs::loop {

// The world of the incident's scenario (a task name or multi_task); InputError naming it.
sim::World IncidentWorld(const rulebase::IncidentRecord& incident);

struct IncidentReplayResult {
  bool reproduced = false;  // crashed at the recorded step
  bool crashed = false;
  int crash_step = -1;      // when crashed
};

// Re-simulates the incident from its scenario, seed and actions.
IncidentReplayResult ReplayIncident(const rulebase::IncidentRecord& incident);

// The states of an episode of `world` from `seed` under `actions` (the initial state and the
// one after each action, up to the end of the episode), the last `last` of them.
std::vector<sim::World> EpisodeFrames(sim::World world, std::uint64_t seed,
                                      const std::vector<int>& actions, int last);

// The root cause by the expert library at `library_path` (a .rules file over `schema`): the
// latest step whose action a library rule forbids. Not explained when the incident has no
// observations. InputError for a library that does not parse.
audit::RootCause ExplainIncident(const rulebase::Schema& schema, const std::string& library_path,
                                 const rulebase::IncidentRecord& incident);

}  // namespace rbs::loop
