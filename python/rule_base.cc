// rbs.RuleBase: an rbs database (rulebase/store.h) with the reports of `rbs rule check|add`,
// `rbs rule list`, `rbs audit` and `rbs log import|stats`. Every method opens the database for
// the call, as the commands do, so it sees what other processes committed. Reports are
// returned as JSON text; python/rbs/__init__.py turns them into dicts.
#include <pybind11/stl.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <optional>

#include "audit/base_audit.h"
#include "loop/data.h"
#include "loop/errors.h"
#include "loop/rule_verification.h"
#include "loop/sim_env.h"
#include "loop/store_commands.h"
#include "loop/training_store.h"
#include "python/bindings.h"
#include "python/shield.h"
#include "rulebase/obs_csv.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"

namespace rbs::python {
namespace {

std::string User() {
  const char* user = std::getenv("USER");
  return user != nullptr && *user != '\0' ? user : "rbs";
}

class RuleBase {
 public:
  RuleBase(std::string path, const std::optional<std::string>& schema_file)
      : path_(std::move(path)), schema_(loop::HighwaySchema()) {
    if (schema_file) {
      std::string error;
      std::optional<rulebase::Schema> s = rulebase::LoadSchemaFile(*schema_file, &error);
      if (!s) throw loop::InputError("schema: " + error);
      schema_ = std::move(*s);
    }
    Open(false);  // creates the file when missing; refuses a foreign or newer one
  }

  const std::string& path() const { return path_; }
  const rulebase::Schema& schema() const { return schema_; }

  std::string Check(const std::string& text, const std::string& file, unsigned timeout_ms,
                    double fp_max_rate, std::int64_t fp_min_sample) {
    const std::vector<rulebase::Rule> rules = Parse(text, file);
    std::unique_ptr<rulebase::Store> store = Open(true);
    return Verify(*store, rules, std::nullopt, timeout_ms, fp_max_rate, fp_min_sample).json;
  }

  std::string Add(const std::string& text, const std::string& file, bool force,
                  const std::optional<std::string>& author, std::optional<std::int64_t> incident,
                  const std::optional<std::string>& note, unsigned timeout_ms,
                  double fp_max_rate, std::int64_t fp_min_sample) {
    const std::vector<rulebase::Rule> rules = Parse(text, file);
    std::unique_ptr<rulebase::Store> store = Open(false);
    if (incident && !store->GetIncident(*incident)) {
      throw loop::InputError("incident " + std::to_string(*incident) + ": no such incident in " +
                             store->path());
    }
    const loop::RuleVerification v =
        Verify(*store, rules, incident, timeout_ms, fp_max_rate, fp_min_sample);
    loop::CommitOptions commit;
    commit.force = force;
    commit.author = author.value_or(User());
    commit.note = note.value_or("rbs.RuleBase.add " + file);
    const loop::CommitResult result = loop::CommitReviews(store.get(), schema_, v, commit);
    return result.verification.json;
  }

  std::string Rules(bool all) { return loop::RuleListJson(Open(true)->ListRules(all)); }

  std::string Audit(bool use_log, std::int64_t watchdog_ms) {
    // As `rbs audit --watchdog-ms`: below 100 ms every check would be cut off as unknown.
    if (watchdog_ms < 100 || watchdog_ms > 3'600'000) {
      throw loop::InputError("watchdog_ms must be in [100, 3600000], got " +
                             std::to_string(watchdog_ms));
    }
    std::unique_ptr<rulebase::Store> store = Open(true);
    loop::StoreAuditOptions options;
    options.use_log = use_log;
    options.watchdog_ms = static_cast<unsigned>(watchdog_ms);
    return audit::AuditJson(loop::AuditStore(*store, schema_, options), schema_);
  }

  std::vector<std::tuple<std::string, std::int64_t, std::int64_t>> ImportLog(
      const std::string& csv, const std::string& file, const std::string& run) {
    std::string error;
    std::optional<rulebase::ObservationTable> t =
        rulebase::ParseObservationCsv(csv, file, schema_, true, &error);
    if (!t) throw loop::InputError(error);
    std::unique_ptr<rulebase::Store> store = Open(false);
    std::vector<std::tuple<std::string, std::int64_t, std::int64_t>> out;
    for (const loop::ImportedTask& task : loop::ImportTransitions(store.get(), *t, schema_, run)) {
      out.emplace_back(task.task, task.read, task.kept);
    }
    return out;
  }

  std::string LogStats() {
    return loop::TransitionStatsJson(Open(true)->GetTransitionStats(), schema_);
  }

  void Retire(const std::string& name, const std::string& why) {
    std::unique_ptr<rulebase::Store> store = Open(false);
    try {
      store->RetireRule(name, why);
    } catch (const rulebase::StoreError& e) {
      throw loop::InputError(e.what());
    }
  }

  py::list Incidents(int horizon, int budget) {
    CheckSearch(horizon, budget);
    return IncidentList(*Open(true), horizon, budget);
  }
  py::dict Incident(std::int64_t id, const std::optional<std::string>& library, int horizon,
                    int budget) {
    CheckSearch(horizon, budget);
    const std::string lib = library ? *library : loop::FindDataFile("rules/highway.rules");
    return IncidentShow(*Open(true), schema_, id, lib, horizon, budget);
  }
  py::dict Explain(std::int64_t id, int horizon, int budget) {
    CheckSearch(horizon, budget);
    return IncidentExplain(*Open(true), schema_, id, horizon, budget);
  }
  py::dict Replay(std::int64_t id) { return IncidentReplayDict(*Open(true), id); }

  std::shared_ptr<Shield> MakeShield() {
    return std::make_shared<Shield>(schema_, loop::LoadActiveRules(*Open(true)));
  }

 private:
  std::unique_ptr<rulebase::Store> Open(bool read_only) {
    if (read_only && !std::filesystem::exists(path_)) {
      throw loop::InputError("no rule database at '" + path_ + "' (it was removed)");
    }
    rulebase::StoreOptions so;
    so.read_only = read_only;
    so.actor = User();
    try {
      return rulebase::Store::Open(path_, schema_, so);
    } catch (const rulebase::StoreError& e) {
      throw loop::InputError(e.what());  // names the file
    }
  }

  // As `rbs incident --horizon --budget`.
  static void CheckSearch(int horizon, int budget) {
    if (horizon < 1 || horizon > 100) {
      throw loop::InputError("horizon must be in [1, 100], got " + std::to_string(horizon));
    }
    if (budget < 1 || budget > 100000000) {
      throw loop::InputError("budget must be in [1, 100000000], got " + std::to_string(budget));
    }
  }

  std::vector<rulebase::Rule> Parse(const std::string& text, const std::string& file) {
    rulebase::RuleParseResult r = rulebase::ParseRules(text, file, schema_);
    if (!r.ok()) throw RuleFileError{r.diagnostics};
    if (r.rules.empty()) {
      throw loop::InputError(file + " holds no rules (a rule starts with 'rule NAME:'); nothing "
                             "was checked");
    }
    return std::move(r.rules);
  }

  loop::RuleVerification Verify(const rulebase::Store& store,
                                const std::vector<rulebase::Rule>& rules,
                                std::optional<std::int64_t> incident, unsigned timeout_ms,
                                double fp_max_rate, std::int64_t fp_min_sample) {
    if (timeout_ms < 10 || timeout_ms > 3'600'000) {
      throw loop::InputError("timeout_ms must be in [10, 3600000], got " +
                             std::to_string(timeout_ms));
    }
    if (!(fp_max_rate >= 0.0 && fp_max_rate <= 1.0)) {
      throw loop::InputError("fp_max_rate must be in [0, 1], got " + std::to_string(fp_max_rate));
    }
    if (fp_min_sample < 1) {
      throw loop::InputError("fp_min_sample must be at least 1, got " +
                             std::to_string(fp_min_sample));
    }
    solver::VerifierOptions limits;
    limits.timeout_ms = timeout_ms;
    audit::FalsePositivePolicy fp;
    fp.max_rate = fp_max_rate;
    fp.min_sample = fp_min_sample;
    return loop::VerifyRules(schema_, &store, rules, incident, limits, fp);
  }

  std::string path_;
  rulebase::Schema schema_;
};

}  // namespace

void BindRuleBase(py::module_& m) {
  py::class_<RuleBase>(m, "_RuleBase")
      .def(py::init<std::string, std::optional<std::string>>(), py::arg("path"),
           py::arg("schema") = py::none())
      .def_property_readonly("path", &RuleBase::path)
      .def_property_readonly("action_names",
                             [](const RuleBase& b) { return b.schema().actions(); })
      .def("check", &RuleBase::Check, py::arg("text"), py::arg("file"), py::arg("timeout_ms"),
           py::arg("fp_max_rate"), py::arg("fp_min_sample"),
           py::call_guard<py::gil_scoped_release>())
      .def("add", &RuleBase::Add, py::arg("text"), py::arg("file"), py::arg("force"),
           py::arg("author"), py::arg("incident"), py::arg("note"), py::arg("timeout_ms"),
           py::arg("fp_max_rate"), py::arg("fp_min_sample"),
           py::call_guard<py::gil_scoped_release>())
      .def("rules", &RuleBase::Rules, py::arg("all"))
      .def("audit", &RuleBase::Audit, py::arg("use_log"), py::arg("watchdog_ms"),
           py::call_guard<py::gil_scoped_release>())
      .def("import_log", &RuleBase::ImportLog, py::arg("csv"), py::arg("file"), py::arg("run"))
      .def("log_stats", &RuleBase::LogStats)
      .def("retire", &RuleBase::Retire, py::arg("name"), py::arg("why"))
      .def("shield", &RuleBase::MakeShield)
      .def("incidents", &RuleBase::Incidents, py::arg("horizon"), py::arg("budget"))
      .def("incident", &RuleBase::Incident, py::arg("id"), py::arg("library"),
           py::arg("horizon"), py::arg("budget"))
      .def("explain", &RuleBase::Explain, py::arg("id"), py::arg("horizon"), py::arg("budget"))
      .def("replay", &RuleBase::Replay, py::arg("id"));
}

}  // namespace rbs::python
