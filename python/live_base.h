#pragma once
// The live rule base of rbs.Env(rule_base=..., analyst=...): the shield is compiled from the
// base's active rules and follows it (rules another process commits are in force at the next
// step); each crash is stored as an incident and, with an analyst, analysed: the rules it
// proposes go through the verifier and the accepted ones are in force from the next step (the
// next reset, since a crash ends the episode). The parts are loop::OpenLiveRuleShield's, the
// ones `rbs train --algo ppo-rs` uses; a Python callable can be the analyst.
#include <pybind11/pybind11.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "loop/training_session.h"
#include "python/shield.h"
#include "rl/shield.h"

namespace rbs::python {

namespace py = pybind11;

// TrainOptions::make_analyst for a Python callable(incident dict) -> rule text | None: the
// analyst of rbs.Env(analyst=f) and rbs.train(mae=f). Its rules are checked and committed as
// RuleBase.add(text, incident=id) does it (nothing forced). The callable is held without
// Python reference counting outside the GIL, so the factory may be copied in any thread.
std::function<std::unique_ptr<loop::MistakeAnalyst>(const loop::AnalystSetup&)>
PythonAnalystFactory(py::object fn, unsigned verify_timeout_ms);

struct LiveBaseOptions {
  std::string db;                  // the rule database
  std::string task;                // the Env's task or multi_task (incidents replay with it)
  std::uint64_t seed = 0;          // the Env's first seed (names the run)
  // None, "library", "synth", "library+synth", or a callable(incident dict) -> rule text|None.
  py::object analyst = py::none();
  std::string library;             // the library analysts' .rules file
  std::string log_dir;             // mae.log of the library and synth analysts
  unsigned verify_timeout_ms = 10000;
};

class LiveBase {
 public:
  // Throws InputError for a bad analyst name, a missing library or a refused database.
  explicit LiveBase(const LiveBaseOptions& options);
  ~LiveBase();

  // Adopts what other processes committed; the shield to mask the next step with (a new
  // object whenever the rule set changed).
  std::shared_ptr<Shield> Current();

  // The environments of a VectorEnv are slots 0..n-1 (an Env has slot 0); each has its own
  // episode. Sets the number of slots (at least 1; the default is 1).
  void SetSlots(int n);
  // An episode of `slot` starts from `seed`.
  void BeginEpisode(std::uint64_t seed, int slot = 0);
  // The observation before `action`, and the action.
  void RecordStep(std::span<const double> obs, int action, int slot = 0);
  // The last recorded action of `slot` crashed in a `task` episode: the incident is stored and
  // analysed. Fills info["incident"], info["rules_added"] and info["rules_not_added"].
  void OnCrash(int task, py::dict* info, int slot = 0);
  // The episode ended (`crashed`: with a crash), or was abandoned by a reset (its last steps are
  // then not logged as safe, as for a crash). Logs its safe transitions.
  void EndEpisode(int task, bool crashed, int slot = 0);

  const std::string& mae_log() const { return mae_log_; }

 private:
  // One environment's current episode.
  struct Slot {
    std::uint64_t episode_seed = 0;
    int episode = -1;
    std::vector<int> actions;
    std::vector<std::vector<double>> observations;
  };
  rl::Incident Trajectory(int task, int slot) const;
  Slot& At(int slot);

  std::unique_ptr<loop::LiveRuleShield> live_;
  std::shared_ptr<Shield> shield_;
  std::uint64_t generation_ = 0;
  std::string task_, mae_log_;
  std::int64_t steps_ = 0;  // over all slots
  std::vector<Slot> slots_ = std::vector<Slot>(1);
};

}  // namespace rbs::python
