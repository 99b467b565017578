#include "python/live_base.h"

#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <stdexcept>

#include "loop/errors.h"
#include "loop/rule_verification.h"
#include "loop/sim_env.h"
#include "python/bindings.h"
#include "rulebase/rules.h"

namespace rbs::python {
namespace {

std::string ReprOf(const py::handle& o) { return py::str(py::repr(o)).cast<std::string>(); }

// A Python callable as the mistake analyst: it receives the stored incident (a dict) and returns
// rule text or None; the rules are checked and committed as RuleBase.add(text, incident=id)
// does it (loop::VerifyRules, then CommitReviews without force), so they are verified like any
// submission.
class PythonAnalyst : public loop::MistakeAnalyst {
 public:
  PythonAnalyst(std::shared_ptr<py::object> fn, const loop::AnalystSetup& setup,
                unsigned timeout_ms)
      : fn_(std::move(fn)), schema_(setup.schema), scenario_(setup.env), store_(setup.store),
        timeout_ms_(timeout_ms) {}

  loop::AnalysisOutcome Analyze(const rl::Incident& incident,
                                const std::vector<rulebase::Rule>& active,
                                const loop::SafeTransitionLog&) override {
    const std::string task = loop::TaskName(scenario_, incident.task);
    const std::int64_t id = store_->AddIncident(incident, scenario_, task, -1, "");
    std::string text;
    {
      py::gil_scoped_acquire gil;
      py::object r = (*fn_)(IncidentDict(incident, id, task, active));
      if (r.is_none()) return {};
      if (!py::isinstance<py::str>(r)) {
        throw loop::InputError("the analyst must return rule text (a str) or None, got " +
                               ReprOf(r));
      }
      text = r.cast<std::string>();
    }
    const std::string file = "<analyst, incident " + std::to_string(id) + ">";
    rulebase::RuleParseResult parsed = rulebase::ParseRules(text, file, schema_);
    if (!parsed.ok()) throw RuleFileError{parsed.diagnostics};
    loop::AnalysisOutcome out;
    if (parsed.rules.empty()) return out;
    out.explained = true;
    const loop::RuleVerification v = loop::VerifyRules(
        schema_, &store_->store(), parsed.rules, id, solver::VerifierOptions{.timeout_ms = timeout_ms_},
        {});
    loop::CommitOptions commit;
    commit.author = "python analyst";
    commit.note = "rbs.Env analyst, incident " + std::to_string(id);
    const loop::CommitResult result = loop::CommitReviews(&store_->store(), schema_, v, commit);
    for (const loop::RuleReview& r : result.verification.reviews) {
      loop::RuleVerdict verdict{.rule = r.rule.name, .mistake_class = r.rule.mistake_class,
                                .verdict = r.verdict,
                                .reason = r.reasons.empty() ? "" : r.reasons.front()};
      if (r.verdict == "accept") out.accepted.push_back(r.rule);
      if (out.mistake_class.empty()) out.mistake_class = r.rule.mistake_class;
      out.verdicts.push_back(std::move(verdict));
    }
    return out;
  }

 private:
  py::dict IncidentDict(const rl::Incident& incident, std::int64_t id, const std::string& task,
                        const std::vector<rulebase::Rule>& active) const {
    py::dict d;
    d["id"] = id;
    d["task"] = task;
    d["scenario"] = scenario_;
    d["seed"] = incident.episode_seed;
    d["episode"] = incident.episode;
    d["step"] = incident.actions.size();
    py::list actions;
    for (int a : incident.actions) actions.append(schema_.actions()[static_cast<std::size_t>(a)]);
    d["actions"] = actions;
    const auto width = static_cast<std::size_t>(schema_.size());
    py::array_t<double> obs({static_cast<py::ssize_t>(incident.observations.size()),
                             static_cast<py::ssize_t>(width)});
    for (std::size_t i = 0; i < incident.observations.size(); ++i) {
      std::copy(incident.observations[i].begin(), incident.observations[i].end(),
                obs.mutable_data() + i * width);
    }
    d["observations"] = obs;
    std::vector<std::string> names;
    for (const rulebase::Rule& r : active) names.push_back(r.name);
    d["rules_in_force"] = names;
    return d;
  }

  std::shared_ptr<py::object> fn_;  // released with the GIL held (PythonAnalystFactory)
  const rulebase::Schema& schema_;
  std::string scenario_;
  loop::TrainingStore* store_;
  unsigned timeout_ms_;
};

}  // namespace

std::function<std::unique_ptr<loop::MistakeAnalyst>(const loop::AnalystSetup&)>
PythonAnalystFactory(py::object fn, unsigned verify_timeout_ms) {
  // Copies of the factory share this pointer (atomic counts); the last one frees the Python
  // object with the GIL.
  std::shared_ptr<py::object> held(new py::object(std::move(fn)), [](py::object* o) {
    py::gil_scoped_acquire gil;
    delete o;
  });
  return [held, verify_timeout_ms](const loop::AnalystSetup& setup) {
    return std::make_unique<PythonAnalyst>(held, setup, verify_timeout_ms);
  };
}

LiveBase::LiveBase(const LiveBaseOptions& options) : task_(options.task) {
  loop::TrainOptions o;
  o.algo = "python";  // the run id: python-<task>-seed<seed>-<time>-<pid>
  o.env = options.task;
  o.seed = options.seed;
  o.db = options.db;
  o.out = options.log_dir;
  o.verify_timeout_ms = options.verify_timeout_ms;
  if (options.analyst.is_none()) {
    o.mae = "none";
  } else if (py::isinstance<py::str>(options.analyst)) {
    o.mae = options.analyst.cast<std::string>();
    if (o.mae != "library" && o.mae != "synth" && o.mae != "library+synth") {
      throw loop::InputError("analyst must be None, \"library\", \"synth\", \"library+synth\" or "
                             "a callable; got \"" + o.mae + "\"");
    }
    if (o.mae != "synth") {
      o.library_file = options.library;
      if (o.library_file.empty()) {
        throw loop::InputError("analyst=\"" + o.mae + "\": the rule library rules/highway.rules "
                               "was not found; pass library=PATH");
      }
    }
    mae_log_ = options.log_dir + "/mae.log";
  } else if (PyCallable_Check(options.analyst.ptr()) != 0) {
    o.make_analyst = PythonAnalystFactory(options.analyst, options.verify_timeout_ms);
  } else {
    throw loop::InputError("analyst must be None, \"library\", \"synth\", \"library+synth\" or a "
                           "callable; got " + ReprOf(options.analyst));
  }
  live_ = loop::OpenLiveRuleShield(o);
  shield_ = std::make_shared<Shield>(live_->holder()->Current());
  generation_ = live_->holder()->generation();
}

LiveBase::~LiveBase() {
  py::gil_scoped_release release;  // the store flushes the safe log; a Python analyst is freed
  live_.reset();
}

std::shared_ptr<Shield> LiveBase::Current() {
  live_->shield().Refresh(true);
  if (live_->holder()->generation() != generation_) {
    generation_ = live_->holder()->generation();
    shield_ = std::make_shared<Shield>(live_->holder()->Current());
  }
  return shield_;
}

void LiveBase::SetSlots(int n) { slots_.resize(static_cast<std::size_t>(std::max(n, 1))); }

LiveBase::Slot& LiveBase::At(int slot) {
  if (slot < 0 || slot >= static_cast<int>(slots_.size())) {
    throw std::logic_error("LiveBase: no slot " + std::to_string(slot));
  }
  return slots_[static_cast<std::size_t>(slot)];
}

void LiveBase::BeginEpisode(std::uint64_t seed, int slot) {
  Slot& s = At(slot);
  s.episode_seed = seed;
  ++s.episode;
  s.actions.clear();
  s.observations.clear();
}

void LiveBase::RecordStep(std::span<const double> obs, int action, int slot) {
  Slot& s = At(slot);
  s.observations.emplace_back(obs.begin(), obs.end());
  s.actions.push_back(action);
  ++steps_;
}

rl::Incident LiveBase::Trajectory(int task, int slot) const {
  const Slot& s = slots_[static_cast<std::size_t>(slot)];
  return rl::Incident{.env_index = slot, .episode = s.episode, .episode_seed = s.episode_seed,
                      .task = task, .actions = s.actions, .observations = s.observations,
                      .train_step = steps_};
}

void LiveBase::OnCrash(int task, py::dict* info, int slot) {
  At(slot);
  loop::RuleShield& shield = live_->shield();
  const std::size_t verdicts_before = shield.stats().verdicts.size();
  const std::int64_t incident_before = live_->store().last_incident_id();
  const rl::Incident incident = Trajectory(task, slot);
  {
    py::gil_scoped_release release;  // the analysts run Z3; a Python analyst takes it back
    shield.OnIncident(incident);
  }
  const std::int64_t id = live_->store().last_incident_id();
  py::dict inc;
  inc["id"] = id != incident_before ? py::object(py::int_(id)) : py::object(py::none());
  inc["root_cause_step"] = -1;
  inc["class"] = "";
  inc["leak"] = "";
  if (id != incident_before) {
    if (const auto record = live_->store().store().GetIncident(id)) {
      inc["root_cause_step"] = record->root_cause_step;
      inc["class"] = record->mistake_class;
      inc["leak"] = record->leak_class;
    }
  }
  (*info)["incident"] = inc;
  py::list added, not_added;
  const std::vector<loop::RuleVerdict>& all = shield.stats().verdicts;
  for (std::size_t k = verdicts_before; k < all.size(); ++k) {
    py::dict v;
    v["name"] = all[k].rule;
    v["verdict"] = all[k].verdict;
    v["class"] = all[k].mistake_class;
    v["reason"] = all[k].reason;
    const bool entered = all[k].verdict == "accept" || all[k].verdict == "forced";
    (entered ? added : not_added).append(v);
  }
  (*info)["rules_added"] = added;
  (*info)["rules_not_added"] = not_added;
}

void LiveBase::EndEpisode(int task, bool crashed, int slot) {
  Slot& s = At(slot);
  if (s.actions.empty()) return;
  live_->shield().OnEpisodeEnd(Trajectory(task, slot), crashed);
  s.actions.clear();
  s.observations.clear();
}

}  // namespace rbs::python
