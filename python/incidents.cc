// The incident reports of rbs.RuleBase: incidents(), incident(n), explain(n) and replay(n), the
// data of `rbs incident list|show|explain|replay` as dicts, from the same loop/ functions.
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include "audit/library_analyst.h"
#include "loop/counterfactual.h"
#include "loop/data.h"
#include "loop/errors.h"
#include "loop/incident_leaks.h"
#include "loop/incident_replay.h"
#include "loop/leak_accounting.h"
#include "loop/synth_mae.h"
#include "python/bindings.h"

namespace rbs::python {
namespace {

py::object ActionName(const rulebase::Schema& schema, int a) {
  if (a >= 0 && a < schema.action_count()) return py::str(schema.actions()[a]);
  return py::none();
}

py::object Optional(const std::optional<std::int64_t>& v) {
  return v ? py::object(py::int_(*v)) : py::object(py::none());
}

py::array_t<double> Rows(const std::vector<std::vector<double>>& rows, int width) {
  py::array_t<double> out({static_cast<py::ssize_t>(rows.size()), static_cast<py::ssize_t>(width)});
  double* data = out.mutable_data();
  for (std::size_t i = 0; i < rows.size(); ++i) {
    for (int j = 0; j < width; ++j) {
      data[i * static_cast<std::size_t>(width) + static_cast<std::size_t>(j)] =
          j < static_cast<int>(rows[i].size()) ? rows[i][static_cast<std::size_t>(j)] : 0.0;
    }
  }
  return out;
}

py::dict CauseDict(const rulebase::Schema& schema, const loop::CounterfactualCause& c,
                   int horizon) {
  py::dict d;
  d["status"] = loop::CounterfactualStatusName(c.status);
  d["step"] = c.step;
  d["action"] = ActionName(schema, c.action);
  d["alternative"] = ActionName(schema, c.alternative);
  d["continuation"] = ActionName(schema, c.continuation);
  d["crash_step"] = c.crash_step;
  d["steps_examined"] = c.steps_examined;
  d["rollout_steps"] = c.rollout_steps;
  d["text"] = loop::DescribeCause(c, horizon);
  return d;
}

py::dict LeakDict(const rulebase::Schema& schema, const loop::LeakJudgement& j) {
  py::dict d;
  d["class"] = loop::LeakClassName(j.leak_class);
  d["step"] = j.step;
  py::list forbidden;
  for (int a = 0; a < schema.action_count(); ++a) {
    if ((j.forbidden >> a) & 1u) forbidden.append(schema.actions()[a]);
  }
  d["forbidden"] = forbidden;
  d["reason"] = j.reason;
  d["text"] = loop::DescribeLeak(j);
  return d;
}

}  // namespace

py::list IncidentList(const rulebase::Store& store, int horizon, int budget) {
  const loop::CounterfactualOptions co{.horizon = horizon, .max_rollout_steps = budget};
  const loop::StoredLeaks leaks = loop::StoredLeakTables(store, co);
  py::list out;
  for (const rulebase::IncidentRecord& i : store.ListIncidents()) {
    py::dict d;
    d["id"] = i.id;
    d["run"] = i.run_id;
    d["scenario"] = i.scenario;
    d["task"] = loop::IncidentTask(i);
    d["seed"] = i.seed;
    d["episode"] = i.episode;
    d["step"] = i.step;
    d["root_cause_step"] = i.root_cause_step;
    d["class"] = i.mistake_class;
    const auto it = leaks.classes.find(i.id);
    d["leak"] = it == leaks.classes.end() ? "undecided" : loop::LeakClassName(it->second);
    d["ruleset"] = Optional(i.ruleset_id);
    d["train_step"] = i.train_step;
    d["occurred_at"] = i.occurred_at;
    out.append(d);
  }
  return out;
}

rulebase::IncidentRecord GetIncident(const rulebase::Store& store, std::int64_t id) {
  std::optional<rulebase::IncidentRecord> inc = store.GetIncident(id);
  if (!inc) {
    throw loop::InputError("incident " + std::to_string(id) + ": no such incident in " +
                           store.path());
  }
  return *inc;
}

py::dict IncidentShow(const rulebase::Store& store, const rulebase::Schema& schema,
                      std::int64_t id, const std::string& library, int horizon, int budget) {
  const rulebase::IncidentRecord inc = GetIncident(store, id);
  const loop::CounterfactualOptions co{.horizon = horizon, .max_rollout_steps = budget};
  py::dict d;
  d["id"] = inc.id;
  d["run"] = inc.run_id;
  d["scenario"] = inc.scenario;
  d["task"] = loop::IncidentTask(inc);
  d["seed"] = inc.seed;
  d["episode"] = inc.episode;
  d["step"] = inc.step;
  d["train_step"] = inc.train_step;
  d["occurred_at"] = inc.occurred_at;
  py::list actions;
  for (int a : inc.actions) actions.append(ActionName(schema, a));
  d["actions"] = actions;
  d["observations"] = Rows(inc.observations, schema.size());
  d["ruleset"] = Optional(inc.ruleset_id);
  // Per step, the actions the rules in force at the crash forbade and the rules that did.
  py::list forbidden;
  d["leak"] = py::none();
  if (const std::optional<loop::IncidentRuleSet> in_force = loop::IncidentRules(store, inc)) {
    for (const loop::StepForbidden& f : loop::ForbiddenPerStep(in_force->shield, inc.observations)) {
      py::dict step;
      for (int a = 0; a < schema.action_count(); ++a) {
        if (!((f.forbidden >> a) & 1u)) continue;
        step[py::str(schema.actions()[a])] =
            f.refused ? std::vector<std::string>{} : f.rules[static_cast<std::size_t>(a)];
      }
      forbidden.append(step);
    }
    d["leak"] = LeakDict(schema, loop::ClassifyIncident(store, inc, co));
  }
  d["forbidden"] = forbidden;
  // The root cause: the library's (as `rbs incident show`), else the stored one.
  py::dict cause;
  const audit::RootCause rc = library.empty() ? audit::RootCause{}
                                              : loop::ExplainIncident(schema, library, inc);
  cause["explained"] = rc.explained || inc.root_cause_step >= 0;
  cause["step"] = rc.explained ? static_cast<std::int64_t>(rc.step) : inc.root_cause_step;
  cause["action"] = rc.explained ? ActionName(schema, rc.action) : py::none();
  cause["rules"] = rc.rules;
  cause["class"] = rc.explained ? rc.mistake_class : inc.mistake_class;
  cause["source"] = rc.explained ? "library" : inc.root_cause_step >= 0 ? "stored" : "none";
  d["root_cause"] = cause;
  d["class"] = rc.explained ? rc.mistake_class : inc.mistake_class;
  return d;
}

py::dict IncidentExplain(const rulebase::Store& store, const rulebase::Schema& schema,
                         std::int64_t id, int horizon, int budget) {
  const rulebase::IncidentRecord inc = GetIncident(store, id);
  const loop::CounterfactualOptions co{.horizon = horizon, .max_rollout_steps = budget};
  if (const std::vector<std::string> bad = co.Validate(); !bad.empty()) {
    throw loop::InputError(bad.front());
  }
  loop::SynthExplanation e;
  {
    py::gil_scoped_release release;
    e = loop::ExplainBySynthesis(schema, store, inc, co);
  }
  py::dict d;
  d["id"] = inc.id;
  d["cause"] = CauseDict(schema, e.cause, horizon);
  d["already_forbidden"] = e.already_forbidden;
  d["ruleset"] = Optional(e.ruleset_id);
  d["leak"] = py::none();
  if (loop::IncidentRules(store, inc)) {
    d["leak"] = LeakDict(schema, loop::ClassifyIncident(store, inc, co));
  }
  py::object rule = py::none();
  if (e.rule) {
    py::dict r;
    r["found"] = e.rule->found;
    r["why_not"] = e.rule->why_not;
    r["text"] = e.rule->found ? py::object(py::str(e.rule->rule.canonical)) : py::none();
    r["name"] = e.rule->found ? py::object(py::str(e.rule->rule.name)) : py::none();
    r["culprit"] = e.rule->culprit;
    r["term"] = e.rule->term;
    r["op"] = e.rule->op;
    r["threshold"] = e.rule->threshold;
    r["value"] = e.rule->value;
    r["safe_checked"] = e.rule->safe_checked;
    r["candidates"] = e.rule->candidates;
    r["feasible"] = e.rule->feasible;
    rule = r;
  }
  d["rule"] = rule;
  return d;
}

py::dict IncidentReplayDict(const rulebase::Store& store, std::int64_t id) {
  const rulebase::IncidentRecord inc = GetIncident(store, id);
  const loop::IncidentReplayResult r = loop::ReplayIncident(inc);
  py::dict d;
  d["id"] = inc.id;
  d["reproduced"] = r.reproduced;
  d["crashed"] = r.crashed;
  d["crash_step"] = r.crash_step;
  d["recorded_step"] = inc.step;
  return d;
}

}  // namespace rbs::python
