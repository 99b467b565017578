// The extension module rbs._rbs: the simulator as an environment, the compiled shield and the
// rule base with its reports (issue 14). python/rbs/__init__.py re-exports it.
#include <pybind11/pybind11.h>

#include "loop/errors.h"
#include "python/bindings.h"
#include "rulebase/store.h"

namespace rbs::python {

void BindErrors(py::module_& m) {
  py::module_ errors = py::module_::import("rbs._errors");
  // Kept alive for the translator (module objects live as long as the interpreter).
  static py::object input_error = errors.attr("InputError");
  static py::object rule_error = errors.attr("RuleError");
  static py::object observation_error = errors.attr("ObservationError");
  m.attr("InputError") = input_error;
  m.attr("RuleError") = rule_error;
  m.attr("ObservationError") = observation_error;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const RuleFileError& e) {
      py::list diags;
      for (const rulebase::Diagnostic& d : e.diagnostics) {
        diags.append(py::make_tuple(d.file, d.loc.line, d.loc.col, d.message));
      }
      const rulebase::Diagnostic& first = e.diagnostics.front();
      py::object exc = rule_error(first.ToString(), first.file, first.loc.line, first.loc.col,
                                  first.message, diags);
      PyErr_SetObject(rule_error.ptr(), exc.ptr());
    } catch (const ObservationError& e) {
      PyErr_SetString(observation_error.ptr(), e.message.c_str());
    } catch (const loop::InputError& e) {
      PyErr_SetString(input_error.ptr(), e.what());
    } catch (const rulebase::StoreError& e) {
      PyErr_SetString(input_error.ptr(), e.what());
    }
  });
}

}  // namespace rbs::python

PYBIND11_MODULE(_rbs, m) {
  m.doc() = "rbs: a rule-based safety shield for learning agents (C++ core)";
  rbs::python::BindErrors(m);
  rbs::python::BindEnv(m);
  rbs::python::BindShield(m);
  rbs::python::BindRuleBase(m);
  rbs::python::BindTrain(m);
  rbs::python::BindVectorEnv(m);
}
