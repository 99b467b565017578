// rbs.Shield: allowed(), explain() and the rule text constructor.
#include "python/shield.h"

#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "loop/sim_env.h"
#include "python/bindings.h"
#include "rulebase/rules.h"

namespace rbs::python {

Shield::Shield(const rulebase::Schema& schema, std::vector<rulebase::Rule> rules)
    : shield_(rulebase::CompiledShield::Compile(schema, std::move(rules))), eval_(shield_) {
  eval_.set_check_invariants(true);  // a broken domain invariant is a refused row
}

Shield::Shield(std::shared_ptr<const rulebase::CompiledShield> compiled)
    : shield_(std::move(compiled)), eval_(shield_) {
  eval_.set_check_invariants(true);
}

std::shared_ptr<Shield> Shield::FromText(const std::string& text, const std::string& file,
                                         const rulebase::Schema& schema) {
  rulebase::RuleParseResult r = rulebase::ParseRules(text, file, schema);
  if (!r.ok()) throw RuleFileError{r.diagnostics};
  return std::make_shared<Shield>(schema, std::move(r.rules));
}

void Shield::Forbidden(std::span<const double> obs, int count, std::span<std::uint32_t> out,
                       std::vector<rulebase::BadRow>* bad) {
  std::lock_guard<std::mutex> lock(mu_);
  eval_.ForbiddenBatch(obs, count, out, bad);
}

rulebase::ShieldResult Shield::Evaluate(std::span<const double> obs) {
  std::lock_guard<std::mutex> lock(mu_);
  return eval_.Evaluate(obs, true);
}

namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// Rows of `obs` as a C-contiguous float64 array of shape (N, dim): float64 C-contiguous
// input is used as is, anything else (float32, strided) is converted once.
DoubleArray Rows(const py::array& obs, int dim, bool* single) {
  if (obs.ndim() != 1 && obs.ndim() != 2) {
    throw ObservationError{"observations must be an array of shape (" + std::to_string(dim) +
                           ",) or (N, " + std::to_string(dim) + "), got " +
                           std::to_string(obs.ndim()) + " dimensions"};
  }
  *single = obs.ndim() == 1;
  const py::ssize_t width = obs.shape(obs.ndim() - 1);
  if (width != dim) {
    throw ObservationError{"observations must have " + std::to_string(dim) +
                           " features per row (the schema's), got " + std::to_string(width)};
  }
  if (obs.dtype().kind() == 'b' || obs.dtype().kind() == 'O' || obs.dtype().kind() == 'U') {
    throw ObservationError{"observations must be float32 or float64, got dtype " +
                           std::string(py::str(obs.dtype()))};
  }
  DoubleArray rows = DoubleArray::ensure(obs);
  if (!rows) throw py::error_already_set();
  return rows;
}

std::string RefusedMessage(const rulebase::BadRow& bad, const rulebase::Schema& schema,
                           bool single) {
  const std::string what = bad.feature.Describe(schema);
  return single ? what : "row " + std::to_string(bad.row) + ": " + what;
}

py::array_t<bool> Allowed(Shield& shield, const py::array& obs, bool strict) {
  const rulebase::Schema& schema = shield.schema();
  bool single = false;
  DoubleArray rows = Rows(obs, schema.size(), &single);
  const int count = single ? 1 : static_cast<int>(rows.shape(0));
  const int actions = schema.action_count();
  py::array_t<bool> allowed(single ? std::vector<py::ssize_t>{actions}
                                   : std::vector<py::ssize_t>{count, actions});
  std::vector<std::uint32_t> masks(static_cast<std::size_t>(count));
  std::vector<rulebase::BadRow> bad;
  bool* out = allowed.mutable_data();
  const double* data = rows.data();
  {
    py::gil_scoped_release release;
    shield.Forbidden(std::span<const double>(data, static_cast<std::size_t>(count) *
                                                       static_cast<std::size_t>(schema.size())),
                     count, masks, &bad);
    for (int i = 0; i < count; ++i) {
      for (int a = 0; a < actions; ++a) {
        out[static_cast<std::size_t>(i) * actions + a] = (masks[i] & (1u << a)) == 0;
      }
    }
  }
  if (strict && !bad.empty()) throw ObservationError{RefusedMessage(bad[0], schema, single)};
  return allowed;
}

py::list Explain(Shield& shield, const py::array& obs) {
  const rulebase::Schema& schema = shield.schema();
  bool single = false;
  DoubleArray rows = Rows(obs, schema.size(), &single);
  if (!single) throw ObservationError{"explain() takes one observation of shape (" +
                                      std::to_string(schema.size()) + ",)"};
  const rulebase::ShieldResult r = shield.Evaluate(
      std::span<const double>(rows.data(), static_cast<std::size_t>(schema.size())));
  if (!r.bad_input.valid()) {
    throw ObservationError{r.bad_input.Describe(schema) +
                           "; the shield refuses it and forbids every action"};
  }
  std::vector<std::pair<int, std::string>> fired;
  for (int k : r.fired) {
    const rulebase::Rule& rule = shield.rules()[static_cast<std::size_t>(k)];
    for (int a : rule.actions) fired.emplace_back(a, rule.name);
  }
  std::sort(fired.begin(), fired.end());
  py::list out;
  for (const auto& [a, name] : fired) {
    out.append(py::make_tuple(schema.actions()[static_cast<std::size_t>(a)], name));
  }
  return out;
}

py::array_t<bool> Refused(Shield& shield, const py::array& obs) {
  const rulebase::Schema& schema = shield.schema();
  bool single = false;
  DoubleArray rows = Rows(obs, schema.size(), &single);
  const int count = single ? 1 : static_cast<int>(rows.shape(0));
  std::vector<std::uint32_t> masks(static_cast<std::size_t>(count));
  std::vector<rulebase::BadRow> bad;
  shield.Forbidden(std::span<const double>(rows.data(), static_cast<std::size_t>(count) *
                                                            static_cast<std::size_t>(schema.size())),
                   count, masks, &bad);
  py::array_t<bool> out(count);
  std::fill(out.mutable_data(), out.mutable_data() + count, false);
  for (const rulebase::BadRow& b : bad) out.mutable_data()[b.row] = true;
  return out;
}

// The benchmark's C++ reference: seconds per observation of ShieldEvaluator::Forbidden in a C++
// loop over the rows, the best of `repeats` passes (bench/python_shield_bench.py).
double TimeCpp(Shield& shield, const py::array& obs, int repeats) {
  const rulebase::Schema& schema = shield.schema();
  bool single = false;
  DoubleArray rows = Rows(obs, schema.size(), &single);
  const int count = single ? 1 : static_cast<int>(rows.shape(0));
  const auto dim = static_cast<std::size_t>(schema.size());
  py::gil_scoped_release release;
  rulebase::ShieldEvaluator eval(shield.compiled());  // its own evaluator: no lock in the loop
  double best = 1e300;
  volatile std::uint32_t sink = 0;
  for (int r = 0; r < std::max(repeats, 1); ++r) {
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < count; ++i) {
      sink = sink ^ eval.Forbidden(
                        std::span<const double>(rows.data() + static_cast<std::size_t>(i) * dim, dim));
    }
    const std::chrono::duration<double> dt = std::chrono::steady_clock::now() - start;
    best = std::min(best, dt.count() / count);
  }
  return best;
}

}  // namespace

void BindShield(py::module_& m) {
  py::class_<Shield, std::shared_ptr<Shield>>(m, "Shield", R"doc(
A compiled rule set: forbids action a on an observation when an active rule for a fires.

Shield(text, file="<rules>") compiles a rule text (the language of `rbs rule check`) for the
highway schema; a text that does not parse or check raises rbs.RuleError. RuleBase.shield()
compiles the active rules of a database.)doc")
      .def(py::init([](const std::string& text, const std::string& file) {
             return Shield::FromText(text, file, loop::HighwaySchema());
           }),
           py::arg("text"), py::arg("file") = "<rules>")
      .def("allowed", &Allowed, py::arg("obs"), py::arg("strict") = false, R"doc(
Allowed actions: obs of shape (N, 88) (or (88,)), float32 or float64, gives a bool array of
shape (N, 5) (or (5,)); True = allowed. One C++ call for the whole batch, without the GIL.

Fails safe: an observation the shield refuses (a feature NaN, infinite or outside its schema
range, or a broken domain invariant) gets an all-False row (every action forbidden), like
`rbs shield eval`; strict=True
raises rbs.ObservationError naming the first such row and feature instead. refused(obs) says
which rows were refused.)doc")
      .def("explain", &Explain, py::arg("obs"), R"doc(
The (action name, rule name) pairs of every rule that fires on one observation of shape (88,),
in action order, then rule name; [] when nothing is forbidden. Raises rbs.ObservationError for
an observation the shield refuses.)doc")
      .def("refused", &Refused, py::arg("obs"),
           "bool array (N,): True for the rows the shield refuses (see allowed()).")
      .def_property_readonly("rules", [](const Shield& s) {
        std::vector<std::string> names;
        for (const rulebase::Rule& r : s.rules()) names.push_back(r.name);
        return names;
      }, "names of the compiled rules, in compiled order")
      .def_property_readonly("action_names", [](const Shield& s) { return s.schema().actions(); })
      .def("_time_cpp", &TimeCpp, py::arg("obs"), py::arg("repeats") = 5,
           "benchmark only: seconds per observation of the C++ evaluation in a C++ loop")
      .def("__len__", [](const Shield& s) { return s.rules().size(); })
      .def("__repr__", [](const Shield& s) {
        return "<rbs.Shield with " + std::to_string(s.rules().size()) + " rules>";
      });
}

}  // namespace rbs::python
