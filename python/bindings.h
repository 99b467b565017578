#pragma once
// The pybind11 module `rbs._rbs` (wrapped by the pure-Python package python/rbs/): shared
// declarations of the binding files. Python-facing documentation is in python/rbs/__init__.py
// and in the docstrings set here.
#include <pybind11/pybind11.h>

#include <string>
#include <vector>

#include "rulebase/schema.h"
#include "rulebase/store.h"
#include "rulebase/syntax.h"

namespace rbs::python {

namespace py = pybind11;

// Raised as rbs.RuleError: the diagnostics of a rule file that does not parse or check.
struct RuleFileError {
  std::vector<rulebase::Diagnostic> diagnostics;  // not empty
};

// Raised as rbs.ObservationError: an observation the shield refuses (not finite or outside
// its schema range) or of the wrong shape.
struct ObservationError {
  std::string message;
};

// The incident reports of rbs.RuleBase (python/incidents.cc); `store` is open for the call.
py::list IncidentList(const rulebase::Store& store, int horizon, int budget);
py::dict IncidentShow(const rulebase::Store& store, const rulebase::Schema& schema,
                      std::int64_t id, const std::string& library, int horizon, int budget);
py::dict IncidentExplain(const rulebase::Store& store, const rulebase::Schema& schema,
                         std::int64_t id, int horizon, int budget);
py::dict IncidentReplayDict(const rulebase::Store& store, std::int64_t id);

// Registers the exception translators; needs the Python module rbs._errors.
void BindErrors(py::module_& m);
void BindEnv(py::module_& m);
void BindShield(py::module_& m);
void BindRuleBase(py::module_& m);
void BindTrain(py::module_& m);
void BindVectorEnv(py::module_& m);

}  // namespace rbs::python
