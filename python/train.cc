// rbs.train: loop::RunTraining / RunMultiAgentTraining (what `rbs train` runs) from Python. The
// run goes on in a worker thread without the GIL; the calling thread waits for it, and every
// 100 ms (and on every progress report) takes the GIL back to deliver the progress to the
// Python callable and to check for signals, so that Ctrl-C stops the run at the next PPO
// iteration (the files are written as for a finished run) and then raises KeyboardInterrupt.
// python/rbs/__init__.py checks the arguments and turns run.txt into the summary dict.
#include <pybind11/stl.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>

#include "loop/data.h"
#include "loop/errors.h"
#include "loop/training_session.h"
#include "loop/versions.h"
#include "python/bindings.h"
#include "python/live_base.h"
#include "rl/ppo_config.h"

namespace rbs::python {
namespace {

py::dict ProgressDict(const loop::TrainProgress& p) {
  py::dict d;
  d["agents"] = p.agents;
  d["shield_mode"] = p.shield_mode;
  d["steps"] = p.steps;
  d["total_steps"] = p.total_steps;
  d["episodes"] = p.episodes;
  d["catastrophes"] = p.catastrophes;
  d["crash_rate"] = p.crash_rate;
  d["window"] = p.window;
  d["rules"] = p.rules;
  d["refused"] = p.refused;
  d["steps_per_second"] = p.steps_per_second;
  d["last"] = p.last;
  return d;
}

// What the worker thread hands to the waiting one.
struct Mailbox {
  std::mutex mu;
  std::condition_variable cv;
  std::deque<loop::TrainProgress> reports;
  bool done = false;
  std::exception_ptr error;
  std::atomic<bool> stop{false};
};

// What Python gets back; the summary figures are read from each agent's run.txt.
struct RunResult {
  std::vector<std::string> dirs;  // output directory per agent (one for a single agent)
  std::string mode;               // several agents: none | shared | individual
  int rules_in_shared_base = 0;
  double seconds = 0;
};

RunResult Train(loop::TrainOptions o, const py::object& progress) {
  auto box = std::make_shared<Mailbox>();
  o.on_progress = [box](const loop::TrainProgress& p) {
    std::lock_guard<std::mutex> lock(box->mu);
    box->reports.push_back(p);
    box->cv.notify_one();
  };
  o.stop_requested = [box] { return box->stop.load(); };
  RunResult result;
  std::optional<py::error_already_set> python_error;  // a signal or the callable's exception
  {
    py::gil_scoped_release release;
    std::thread worker([&o, &result, box] {
      try {
        if (o.agents > 1) {
          const loop::MultiSummary m = loop::RunMultiAgentTraining(o);
          for (const loop::TrainSummary& s : m.agents) result.dirs.push_back(s.out_dir);
          result.mode = m.mode;
          result.rules_in_shared_base = m.rules_in_shared_base;
          result.seconds = m.seconds;
        } else {
          const loop::TrainSummary s = loop::RunTraining(o);
          result.dirs.push_back(s.out_dir);
          result.seconds = s.seconds;
        }
      } catch (...) {
        std::lock_guard<std::mutex> lock(box->mu);
        box->error = std::current_exception();
      }
      std::lock_guard<std::mutex> lock(box->mu);
      box->done = true;
      box->cv.notify_one();
    });
    for (bool done = false; !done;) {
      std::deque<loop::TrainProgress> reports;
      {
        std::unique_lock<std::mutex> lock(box->mu);
        box->cv.wait_for(lock, std::chrono::milliseconds(100),
                         [&] { return box->done || !box->reports.empty(); });
        reports.swap(box->reports);
        done = box->done;
      }
      py::gil_scoped_acquire acquire;
      try {
        if (!python_error && PyErr_CheckSignals() != 0) throw py::error_already_set();
        for (const loop::TrainProgress& p : reports) {
          if (!python_error && !progress.is_none()) progress(ProgressDict(p));
        }
      } catch (py::error_already_set& e) {
        if (!python_error) python_error.emplace(std::move(e));
        box->stop = true;  // the run ends at its next iteration, its files written
      }
    }
    worker.join();
  }
  if (python_error) throw std::move(*python_error);
  if (box->error) std::rethrow_exception(box->error);
  return result;
}

}  // namespace

void BindTrain(py::module_& m) {
  m.def(
      "_train",
      [](const std::string& algo, const std::string& preset, const std::string& env,
         std::optional<std::int64_t> steps, std::optional<std::uint64_t> seed,
         std::optional<int> envs, const std::string& db, const py::object& mae,
         const std::string& library, const std::string& out, const std::string& config_file,
         const std::string& config_text, const std::optional<std::string>& fallback,
         const std::string& rules, bool force_rules, int synth_horizon, int synth_budget,
         int synth_max_rules, bool deadlock_entry, const std::string& review,
         unsigned verify_timeout_ms, int agents, const std::string& shield,
         const std::string& command_line, const py::object& progress) {
        loop::TrainOptions o;
        o.algo = algo;
        o.preset = preset;
        o.env = env;
        o.steps = steps.value_or(300000);  // `rbs train --steps`'s default
        o.seed = seed.value_or(1);
        o.envs = envs.value_or(4);
        o.steps_chosen = steps.has_value();
        o.seed_chosen = seed.has_value();
        o.envs_chosen = envs.has_value();
        o.db = db;
        if (py::isinstance<py::str>(mae)) {
          o.mae = mae.cast<std::string>();
        } else {
          o.mae = "python";  // a callable: the analyst of rbs.Env(analyst=f), in training
          o.make_analyst = PythonAnalystFactory(mae, verify_timeout_ms);
        }
        o.out = out;
        o.config_file = config_file;
        o.config_text = config_text;
        if (fallback) {
          const auto f = rl::ParseFallback(*fallback);
          if (!f) {
            throw loop::InputError("fallback must be one of declared, fixed_action, "
                                   "uniform_valid, policy_valid; got \"" + *fallback + "\"");
          }
          o.fallback = *f;
        }
        o.rules_file = rules;
        o.force_rules = force_rules;
        o.synth_horizon = synth_horizon;
        o.synth_budget = synth_budget;
        o.synth_max_rules = synth_max_rules;
        o.deadlock_entry = deadlock_entry;
        o.review = review;
        o.verify_timeout_ms = verify_timeout_ms;
        o.agents = agents;
        o.shield_mode = shield;
        o.command_line = command_line;
        if (algo == "ppo-rs" && (o.mae == "library" || o.mae == "library+synth")) {
          o.library_file = library.empty() ? loop::FindDataFile("rules/highway.rules") : library;
          if (o.library_file.empty()) {
            throw loop::InputError("mae=\"" + o.mae + "\": the rule library rules/highway.rules "
                                   "was not found; pass library=PATH");
          }
        }
        const RunResult r = Train(std::move(o), progress);
        return py::make_tuple(r.dirs, r.mode, r.rules_in_shared_base, r.seconds);
      },
      py::arg("algo"), py::arg("preset"), py::arg("env"), py::arg("steps"), py::arg("seed"),
      py::arg("envs"), py::arg("db"), py::arg("mae"), py::arg("library"), py::arg("out"),
      py::arg("config_file"), py::arg("config_text"), py::arg("fallback"), py::arg("rules"),
      py::arg("force_rules"), py::arg("synth_horizon"), py::arg("synth_budget"),
      py::arg("synth_max_rules"), py::arg("deadlock_entry"), py::arg("review"),
      py::arg("verify_timeout_ms"), py::arg("agents"), py::arg("shield"),
      py::arg("command_line"), py::arg("progress"));
  m.def("_version_text", &loop::VersionText);
  m.attr("ALGORITHMS") = loop::Algorithms();
}

}  // namespace rbs::python
