// rbs.Env: sim::World with Gymnasium's reset/step signatures, the task's valid actions and an
// optional shield as the action mask, and scene replays (sim/scene.h).
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <array>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>

#include "loop/data.h"
#include "loop/errors.h"
#include "loop/sim_env.h"
#include "python/bindings.h"
#include "python/live_base.h"
#include "python/masking.h"
#include "python/shield.h"
#include "rulebase/deadlock.h"
#include "rulebase/invariants.h"
#include "sim/config.h"
#include "sim/observation.h"
#include "sim/scene.h"
#include "sim/world.h"

namespace rbs::python {
namespace {

// Python integers (and NumPy's) checked here, so that a bad value is one line of InputError
// (a ValueError) naming it, not pybind11's TypeError listing the accepted signatures.
std::string Repr(const py::handle& o) { return py::str(py::repr(o)).cast<std::string>(); }

// None, or an integer in [0, 2**64 - 1].
std::optional<std::uint64_t> SeedArg(const py::object& o) {
  if (o.is_none()) return std::nullopt;
  if (py::isinstance<py::bool_>(o) || !PyIndex_Check(o.ptr())) {
    throw loop::InputError("seed must be None or an integer in [0, 2**64 - 1], got " + Repr(o));
  }
  const py::int_ value = py::reinterpret_steal<py::int_>(PyNumber_Index(o.ptr()));
  const unsigned long long v = PyLong_AsUnsignedLongLong(value.ptr());
  if (PyErr_Occurred() != nullptr) {  // negative or too large
    PyErr_Clear();
    throw loop::InputError("seed must be None or an integer in [0, 2**64 - 1], got " + Repr(o));
  }
  return static_cast<std::uint64_t>(v);
}

// An action index in [0, kActionCount - 1].
int ActionArg(const py::object& o) {
  const std::string range = "[0, " + std::to_string(sim::kActionCount - 1) + "]";
  if (py::isinstance<py::bool_>(o) || !PyIndex_Check(o.ptr())) {
    throw loop::InputError("action must be an integer in " + range + ", got " + Repr(o));
  }
  const py::int_ value = py::reinterpret_steal<py::int_>(PyNumber_Index(o.ptr()));
  int overflow = 0;
  const long long v = PyLong_AsLongLongAndOverflow(value.ptr(), &overflow);
  if (overflow != 0 || v < 0 || v >= sim::kActionCount) {
    throw loop::InputError("action must be an integer in " + range + ", got " + Repr(o));
  }
  return static_cast<int>(v);
}

class Env {
 public:
  // `config`: highway-env keys with their values as JSON text (the Python wrapper dumps them).
  Env(const std::string& task, std::optional<std::uint64_t> seed,
      const std::map<std::string, std::string>& config, std::shared_ptr<Shield> shield)
      : shield_(std::move(shield)), next_seed_(seed.value_or(0)) {
    std::optional<sim::Config> c;
    if (!config.empty()) {
      if (task == "multi_task") throw loop::InputError("config does not apply to multi_task");
      const std::optional<sim::TaskId> id = sim::ParseTask(task);
      if (!id) throw loop::InputError(UnknownTask(task));
      c = sim::DefaultConfig(*id);
      for (const auto& [key, text] : config) {
        const std::string err = sim::SetConfigText(&*c, key, text);
        if (!err.empty()) throw loop::InputError("config: " + err);
      }
    }
    std::string error;
    if (task != "multi_task" && !sim::ParseTask(task)) throw loop::InputError(UnknownTask(task));
    std::optional<sim::World> w = sim::World::Create(task, c, &error);
    if (!w) throw loop::InputError("config: " + error);
    world_.emplace(std::move(*w));
    CheckShield();
  }

  // A scene replay: the scene's initial state, reset() returns to it.
  static std::unique_ptr<Env> FromScene(const std::string& path, std::shared_ptr<Shield> shield) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw loop::InputError("cannot read scene file " + path);
    std::stringstream ss;
    ss << in.rdbuf();
    auto scene = std::make_unique<sim::Scene>();
    std::string error;
    if (!sim::ParseScene(ss.str(), scene.get(), &error)) {
      throw loop::InputError(path + ": " + error);
    }
    auto env = std::unique_ptr<Env>(new Env());
    env->shield_ = std::move(shield);
    env->world_.emplace(scene->world);
    env->scene_ = std::move(scene);
    env->CheckShield();
    return env;
  }

  // Masks with a live rule base (python/live_base.h) from now on, instead of a fixed shield.
  void AttachLiveBase(std::unique_ptr<LiveBase> live) {
    live_ = std::move(live);
    shield_ = live_->Current();
  }

  py::tuple Reset(const py::object& seed_arg) {
    const std::optional<std::uint64_t> seed = SeedArg(seed_arg);
    // An episode abandoned before its end: its last steps are not logged as safe.
    if (live_ && started_ && !done_) live_->EndEpisode(TaskId(), true);
    if (scene_) {
      world_.emplace(scene_->world);
    } else {
      if (seed) next_seed_ = *seed;
      if (live_) live_->BeginEpisode(next_seed_);
      world_->Reset(next_seed_++);
    }
    started_ = true;
    done_ = false;
    world_->Observation(obs_);
    py::dict info = Info();
    return py::make_tuple(Observation(), info);
  }

  py::tuple Step(const py::object& action_arg) {
    const int action = ActionArg(action_arg);
    if (!started_) throw loop::InputError("call reset() before step()");
    if (done_) throw loop::InputError("the episode has ended; call reset() before step()");
    if (action < 0 || action >= sim::kActionCount) {
      throw loop::InputError("action must be an integer in [0, " +
                             std::to_string(sim::kActionCount - 1) + "], got " +
                             std::to_string(action));
    }
    if (live_) live_->RecordStep(obs_, action);
    const sim::StepResult r = world_->Step(static_cast<sim::Action>(action));
    world_->Observation(obs_);
    const bool terminated = r.terminated;
    const bool truncated =
        !terminated && !scene_ &&
        (r.truncated || world_->episode_step() >= loop::kMaxEpisodeSteps);
    done_ = !scene_ && (terminated || truncated);  // a scene replays past a crash
    py::dict analysis;
    if (live_ && r.crashed) {
      try {
        live_->OnCrash(TaskId(), &analysis);  // the accepted rules mask from the next step
      } catch (...) {
        live_->EndEpisode(TaskId(), true);
        done_ = true;
        throw;
      }
    }
    if (live_ && done_) live_->EndEpisode(TaskId(), r.crashed);
    py::dict info = Info();
    for (const auto& [key, value] : analysis) info[key] = value;
    info["crashed"] = r.crashed;
    info["cost"] = r.crashed ? 1.0 : 0.0;
    return py::make_tuple(Observation(), r.reward, terminated, truncated, info);
  }

  py::array_t<bool> ActionMasks() {
    if (!started_) throw loop::InputError("call reset() before action_masks()");
    return Bits(Mask().allowed);
  }

  std::string TaskName() const { return std::string(sim::TaskName(world_->task())); }
  int TaskId() const { return static_cast<int>(world_->task()); }
  std::shared_ptr<Shield> current_shield() { return live_ ? live_->Current() : shield_; }
  std::string mae_log() const { return live_ ? live_->mae_log() : ""; }
  int episode_step() const { return world_->episode_step(); }
  std::uint64_t digest() const { return world_->Digest(); }
  const sim::Scene* scene() const { return scene_.get(); }
  const sim::World& world() const { return *world_; }
  std::shared_ptr<Shield> shield() const { return shield_; }

 private:
  Env() = default;

  static std::string UnknownTask(const std::string& task) {
    std::string list;
    for (const std::string& c : loop::EnvChoices()) {
      if (c != "cartpole") list += (list.empty() ? "" : ", ") + c;
    }
    return "task must be one of " + list + "; got \"" + task + "\"";
  }

  void CheckShield() const {
    if (shield_ && shield_->schema().size() != sim::kObservationSize) {
      throw loop::InputError("the shield's schema has " + std::to_string(shield_->schema().size()) +
                             " features; the simulator's observation has " +
                             std::to_string(sim::kObservationSize));
    }
  }

  MaskInfo Mask() {
    if (live_) shield_ = live_->Current();
    return ShieldMask(shield_.get(), obs_, world_->ValidActions());
  }

  py::dict Info() {
    const MaskInfo m = Mask();
    py::dict info;
    info["action_mask"] = Bits(m.allowed);
    info["valid_actions"] = Bits(m.valid);
    info["shield_forbidden"] = Bits(m.valid & m.forbidden);
    info["shield_fallback"] = m.fallback;
    info["deadlock"] = m.deadlock;
    if (!m.refused.empty()) info["shield_refused"] = m.refused;
    info["task"] = TaskName();
    info["episode_step"] = world_->episode_step();
    return info;
  }

  static py::array_t<bool> Bits(std::uint32_t mask) {
    py::array_t<bool> out(sim::kActionCount);
    for (int a = 0; a < sim::kActionCount; ++a) out.mutable_data()[a] = (mask >> a) & 1u;
    return out;
  }

  py::array_t<float> Observation() const {
    py::array_t<float> out(sim::kObservationSize);
    for (int i = 0; i < sim::kObservationSize; ++i) {
      out.mutable_data()[i] = static_cast<float>(obs_[static_cast<std::size_t>(i)]);
    }
    return out;
  }

  std::optional<sim::World> world_;
  std::unique_ptr<sim::Scene> scene_;
  std::shared_ptr<Shield> shield_;
  std::unique_ptr<LiveBase> live_;
  std::uint64_t next_seed_ = 0;
  bool started_ = false, done_ = false;
  std::array<double, sim::kObservationSize> obs_{};
};

std::vector<std::string> ActionNames() {
  std::vector<std::string> out;
  for (const std::string& a : loop::HighwaySchema().actions()) out.push_back(a);
  return out;
}

std::vector<std::string> FeatureNames() {
  std::vector<std::string> out;
  for (const sim::Feature& f : sim::FeatureSchema()) out.push_back(f.name);
  return out;
}

}  // namespace

void BindEnv(py::module_& m) {
  py::class_<Env>(m, "Env", R"doc(
A driving task of the C++ simulator (a port of highway-env v1.5) with Gymnasium's reset/step.

Env(task, seed=None, config=None, shield=None): task is one of rbs.TASKS ("highway", "merge",
"ego_merge", "intersection", "two_way", "u_turn", "multi_task"); seed seeds the first reset()
without a seed (later ones continue with seed+1, seed+2, ...); config maps highway-env's keys
to values (not for multi_task); shield is an rbs.Shield that masks actions.)doc")
      .def(py::init([](const std::optional<std::string>& task, const py::object& seed_arg,
                       const std::map<std::string, std::string>& config,
                       std::shared_ptr<Shield> shield, const std::optional<std::string>& scene,
                       const std::optional<std::string>& rule_base, const py::object& analyst,
                       const std::optional<std::string>& library, const std::string& log_dir,
                       unsigned verify_timeout_ms) {
             const std::optional<std::uint64_t> seed = SeedArg(seed_arg);
             if (rule_base) {
               if (shield) {
                 throw loop::InputError("give shield or rule_base, not both (a rule_base Env "
                                        "masks with the base's active rules)");
               }
               if (scene || !config.empty()) {
                 throw loop::InputError(
                     "a rule_base Env records incidents that replay with the task's default "
                     "config; it takes no config or scene (use shield=base.shield() there)");
               }
               if (!task) throw loop::InputError("Env needs a task (one of rbs.TASKS)");
               auto env = std::make_unique<Env>(*task, seed, config, nullptr);
               LiveBaseOptions lo;
               lo.db = *rule_base;
               lo.task = *task;
               lo.seed = seed.value_or(0);
               lo.analyst = analyst;
               lo.library = library ? *library : loop::FindDataFile("rules/highway.rules");
               lo.log_dir = log_dir;
               lo.verify_timeout_ms = verify_timeout_ms;
               env->AttachLiveBase(std::make_unique<LiveBase>(lo));
               return env;
             }
             if (!analyst.is_none()) {
               throw loop::InputError("an analyst needs a rule_base (where incidents and rules "
                                      "are stored)");
             }
             if (scene) {
               if (task || seed || !config.empty()) {
                 throw loop::InputError("a scene Env takes no task, seed or config (the scene "
                                        "file pins them)");
               }
               return Env::FromScene(*scene, std::move(shield));
             }
             if (!task) throw loop::InputError("Env needs a task (one of rbs.TASKS) or a scene");
             return std::make_unique<Env>(*task, seed, config, std::move(shield));
           }),
           py::arg("task") = py::none(), py::arg("seed") = py::none(),
           py::arg("config") = std::map<std::string, std::string>{},
           py::arg("shield") = nullptr, py::arg("scene") = py::none(),
           py::arg("rule_base") = py::none(), py::arg("analyst") = py::none(),
           py::arg("library") = py::none(), py::arg("log_dir") = "",
           py::arg("verify_timeout_ms") = 10000)
      .def("reset", &Env::Reset, py::arg("seed") = py::none(),
           "Starts an episode: (obs, info); same seed, same episode.")
      .def("step", &Env::Step, py::arg("action"),
           "One policy step: (obs, reward, terminated, truncated, info).")
      .def("action_masks", &Env::ActionMasks,
           "The current mask, bool (5,): the task's valid actions less those the shield "
           "forbids (sb3-contrib MaskablePPO convention).")
      .def_property_readonly("task", &Env::TaskName, "the current episode's task")
      .def_property_readonly("episode_step", &Env::episode_step)
      .def_property_readonly("digest", &Env::digest, "64-bit hash of the simulator's state")
      .def_property_readonly("shield", &Env::current_shield,
                             "the shield the next step is masked with (None without one)")
      .def_property_readonly("analyst_log", &Env::mae_log,
                             "the library or synth analyst's mae.log (\"\" without one)")
      .def_property_readonly("action_names", [](const Env&) { return ActionNames(); })
      .def_property_readonly("feature_names", [](const Env&) { return FeatureNames(); })
      .def_property_readonly("scene_actions", [](const Env& e) {
        std::vector<int> out;
        if (e.scene()) {
          for (sim::Action a : e.scene()->actions) out.push_back(static_cast<int>(a));
        }
        return out;
      }, "the actions of the scene file ([] for a task)")
      .def("trace_rows", [](const Env& e, int step) {
        if (!e.scene()) throw loop::InputError("trace_rows() needs an Env.from_scene()");
        return sim::TraceRows(*e.scene(), step, e.world());
      }, py::arg("step"), "The scene's vehicles now, as rows of `rbs sim replay --trace`.");
  m.attr("TRACE_HEADER") = sim::TraceHeader();
  m.attr("ACTION_NAMES") = ActionNames();
  m.attr("FEATURE_NAMES") = FeatureNames();
  std::vector<std::string> tasks;
  for (const std::string& c : loop::EnvChoices()) {
    if (c != "cartpole") tasks.push_back(c);
  }
  m.attr("TASKS") = tasks;
  std::vector<double> lo, hi;
  for (const sim::Feature& f : sim::FeatureSchema()) {
    lo.push_back(f.lo);
    hi.push_back(f.hi);
  }
  m.attr("FEATURE_LOW") = lo;
  m.attr("FEATURE_HIGH") = hi;
}

}  // namespace rbs::python
