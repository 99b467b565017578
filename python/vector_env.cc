// rbs.VectorEnv: N simulator worlds stepped in one C++ call (optionally in threads), with
// Gymnasium's vector API and same-step auto-reset, the shield's masks for all of them, and the
// live rule base of rbs.Env shared by the N environments.
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <exception>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <map>
#include <memory>
#include <optional>
#include <thread>
#include <vector>

#include "loop/data.h"
#include "loop/errors.h"
#include "loop/sim_env.h"
#include "python/bindings.h"
#include "python/live_base.h"
#include "python/masking.h"
#include "sim/config.h"
#include "sim/observation.h"
#include "sim/world.h"

namespace rbs::python {
namespace {

constexpr int kObs = sim::kObservationSize;
constexpr int kActions = sim::kActionCount;

std::string ReprOfValue(const py::handle& o) { return py::str(py::repr(o)).cast<std::string>(); }

std::optional<std::uint64_t> VectorSeed(const py::object& o) {
  if (o.is_none()) return std::nullopt;
  if (py::isinstance<py::bool_>(o) || !PyIndex_Check(o.ptr())) {
    throw loop::InputError("seed must be None or an integer in [0, 2**64 - 1], got " +
                           ReprOfValue(o));
  }
  const py::int_ value = py::reinterpret_steal<py::int_>(PyNumber_Index(o.ptr()));
  const unsigned long long v = PyLong_AsUnsignedLongLong(value.ptr());
  if (PyErr_Occurred() != nullptr) {
    PyErr_Clear();
    throw loop::InputError("seed must be None or an integer in [0, 2**64 - 1], got " +
                           ReprOfValue(o));
  }
  return static_cast<std::uint64_t>(v);
}

// What one environment's step gave (written by the stepping threads).
struct StepOut {
  double reward = 0;
  bool crashed = false, terminated = false, truncated = false;
  int task = 0;                 // the task of the episode the step belonged to
  double episode_return = 0;    // when the episode ended
  int episode_length = 0;
};

// Threads that run chunks of [0, n) on every Run() call; started once, so that a step costs a
// wake-up per thread, not a thread start. The calling thread takes the last chunk.
class ChunkPool {
 public:
  explicit ChunkPool(int parts) : parts_(std::max(parts, 1)) {
    for (int k = 0; k + 1 < parts_; ++k) workers_.emplace_back([this, k] { Work(k); });
  }
  ~ChunkPool() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    wake_.notify_all();
    for (std::thread& t : workers_) t.join();
  }
  ChunkPool(const ChunkPool&) = delete;
  ChunkPool& operator=(const ChunkPool&) = delete;

  // Runs f(lo, hi) on the parts of [0, n), one per thread; returns when all are done.
  void Run(int n, const std::function<void(int, int)>& f) {
    const int parts = std::min(parts_, n);
    if (parts <= 1) {
      f(0, n);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      job_ = &f;
      n_ = n;
      active_ = parts;
      pending_ = parts - 1;
      ++generation_;
    }
    wake_.notify_all();
    f(n * (parts - 1) / parts, n);
    std::unique_lock<std::mutex> lock(mu_);
    done_.wait(lock, [this] { return pending_ == 0; });
  }

 private:
  void Work(int k) {
    std::uint64_t seen = 0;
    for (;;) {
      const std::function<void(int, int)>* job = nullptr;
      int n = 0, parts = 0;
      {
        std::unique_lock<std::mutex> lock(mu_);
        wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
        job = job_;
        n = n_;
        parts = active_;
      }
      if (k + 1 < parts) (*job)(n * k / parts, n * (k + 1) / parts);
      std::lock_guard<std::mutex> lock(mu_);
      if (k + 1 < parts && --pending_ == 0) done_.notify_one();
    }
  }

  int parts_;
  std::vector<std::thread> workers_;
  std::mutex mu_;
  std::condition_variable wake_, done_;
  const std::function<void(int, int)>* job_ = nullptr;
  int n_ = 0, active_ = 0, pending_ = 0;
  std::uint64_t generation_ = 0;
  bool stop_ = false;
};

class VectorEnv {
 public:
  VectorEnv(const std::string& task, int n, std::optional<std::uint64_t> seed,
            const std::map<std::string, std::string>& config, std::shared_ptr<Shield> shield,
            int threads)
      : n_(n), threads_(threads), seed_(seed.value_or(0)), shield_(std::move(shield)) {
    if (n < 1 || n > 65536) {
      throw loop::InputError("n must be an integer in [1, 65536], got " + std::to_string(n));
    }
    if (threads < 0 || threads > 256) {
      throw loop::InputError("threads must be an integer in [0, 256], got " +
                             std::to_string(threads));
    }
    if (task != "multi_task" && !sim::ParseTask(task)) {
      std::string list;
      for (const std::string& c : loop::EnvChoices()) {
        if (c != "cartpole") list += (list.empty() ? "" : ", ") + c;
      }
      throw loop::InputError("task must be one of " + list + "; got \"" + task + "\"");
    }
    std::optional<sim::Config> c;
    if (!config.empty()) {
      if (task == "multi_task") throw loop::InputError("config does not apply to multi_task");
      c = sim::DefaultConfig(*sim::ParseTask(task));
      for (const auto& [key, text] : config) {
        const std::string err = sim::SetConfigText(&*c, key, text);
        if (!err.empty()) throw loop::InputError("config: " + err);
      }
    }
    for (int i = 0; i < n; ++i) {
      std::string error;
      std::optional<sim::World> w = sim::World::Create(task, c, &error);
      if (!w) throw loop::InputError("config: " + error);
      worlds_.push_back(std::move(*w));
    }
    if (shield_ && shield_->schema().size() != kObs) {
      throw loop::InputError("the shield's schema has " + std::to_string(shield_->schema().size()) +
                             " features; the simulator's observation has " + std::to_string(kObs));
    }
    obs_.assign(static_cast<std::size_t>(n) * kObs, 0.0);
    final_obs_.assign(obs_.size(), 0.0);
    next_seed_.assign(static_cast<std::size_t>(n), 0);
    returns_.assign(static_cast<std::size_t>(n), 0.0);
    lengths_.assign(static_cast<std::size_t>(n), 0);
    masks_.resize(static_cast<std::size_t>(n));
    out_.resize(static_cast<std::size_t>(n));
  }

  void AttachLiveBase(std::unique_ptr<LiveBase> live) {
    live_ = std::move(live);
    live_->SetSlots(n_);
    shield_ = live_->Current();
  }

  py::tuple Reset(const py::object& seed_arg) {
    const std::optional<std::uint64_t> seed = VectorSeed(seed_arg);
    for (int i = 0; i < n_; ++i) {
      const auto k = static_cast<std::size_t>(i);
      if (live_ && started_) live_->EndEpisode(Task(i), true, i);  // abandoned: not all safe
      // Environment i's episodes start from seed + i, seed + i + n, seed + i + 2n, ...; a
      // reset without a seed continues each environment's sequence.
      const std::uint64_t s = seed ? *seed + k : started_ ? next_seed_[k] : seed_ + k;
      next_seed_[k] = s + static_cast<std::uint64_t>(n_);
      if (live_) live_->BeginEpisode(s, i);
      worlds_[k].Reset(s);
      worlds_[k].Observation(Row(&obs_, i));
      returns_[k] = 0;
      lengths_[k] = 0;
    }
    started_ = true;
    ComputeMasks();
    py::dict info = Info();
    return py::make_tuple(Observations(obs_), info);
  }

  py::tuple Step(const py::object& actions_arg) {
    if (!started_) throw loop::InputError("call reset() before step()");
    const std::vector<int> actions = Actions(actions_arg);
    if (live_) {
      for (int i = 0; i < n_; ++i) live_->RecordStep(Row(obs_, i), actions[static_cast<std::size_t>(i)], i);
    }
    {
      py::gil_scoped_release release;
      ForEachChunk([&](int lo, int hi) {
        for (int i = lo; i < hi; ++i) StepOne(i, actions[static_cast<std::size_t>(i)]);
      });
    }
    py::list incidents;
    // An analyst that fails (a Python one raising, a rule text that does not parse) is raised
    // after every crash of the step was stored and analysed and every ended episode closed,
    // so that the environments stay consistent; the first failure is raised.
    std::exception_ptr failure;
    for (int i = 0; i < n_; ++i) {
      const StepOut& r = out_[static_cast<std::size_t>(i)];
      if (!live_ || !(r.terminated || r.truncated)) continue;
      if (r.crashed) {
        try {
          py::dict d;
          d["env"] = i;
          live_->OnCrash(r.task, &d, i);
          incidents.append(d);
        } catch (...) {
          if (!failure) failure = std::current_exception();
        }
      }
      live_->EndEpisode(r.task, r.crashed, i);
      live_->BeginEpisode(next_seed_[static_cast<std::size_t>(i)] - static_cast<std::uint64_t>(n_), i);
    }
    ComputeMasks();
    if (failure) std::rethrow_exception(failure);
    py::array_t<double> rewards(n_);
    py::array_t<bool> terminated(n_), truncated(n_), crashed(n_), final(n_);
    py::array_t<double> cost(n_), ep_return(n_);
    py::array_t<int> ep_length(n_);
    for (int i = 0; i < n_; ++i) {
      const StepOut& r = out_[static_cast<std::size_t>(i)];
      rewards.mutable_data()[i] = r.reward;
      terminated.mutable_data()[i] = r.terminated;
      truncated.mutable_data()[i] = r.truncated;
      crashed.mutable_data()[i] = r.crashed;
      cost.mutable_data()[i] = r.crashed ? 1.0 : 0.0;
      final.mutable_data()[i] = r.terminated || r.truncated;
      ep_return.mutable_data()[i] = final.data()[i] ? r.episode_return : 0.0;
      ep_length.mutable_data()[i] = final.data()[i] ? r.episode_length : 0;
    }
    py::dict info = Info();
    info["crashed"] = crashed;
    info["cost"] = cost;
    info["final_observation"] = Observations(final_obs_);
    info["_final_observation"] = final;
    info["episode_return"] = ep_return;
    info["episode_length"] = ep_length;
    if (live_) info["incidents"] = incidents;
    return py::make_tuple(Observations(obs_), rewards, terminated, truncated, info);
  }

  py::array_t<bool> ActionMasks() {
    if (!started_) throw loop::InputError("call reset() before action_masks()");
    ComputeMasks();
    return MaskArray([](const MaskInfo& m) { return m.allowed; });
  }

  int num_envs() const { return n_; }
  std::shared_ptr<Shield> shield() { return live_ ? live_->Current() : shield_; }
  std::string mae_log() const { return live_ ? live_->mae_log() : ""; }

 private:
  static std::span<double> Row(std::vector<double>* v, int i) {
    return std::span<double>(v->data() + static_cast<std::size_t>(i) * kObs, kObs);
  }
  static std::span<const double> Row(const std::vector<double>& v, int i) {
    return std::span<const double>(v.data() + static_cast<std::size_t>(i) * kObs, kObs);
  }
  int Task(int i) const { return static_cast<int>(worlds_[static_cast<std::size_t>(i)].task()); }

  std::vector<int> Actions(const py::object& arg) const {
    py::array a = py::array::ensure(arg);
    if (!a || a.ndim() != 1 || a.shape(0) != n_ || a.dtype().kind() == 'b' ||
        (a.dtype().kind() != 'i' && a.dtype().kind() != 'u')) {
      PyErr_Clear();
      throw loop::InputError("actions must be integers of shape (" + std::to_string(n_) +
                             ",), got " + ReprOfValue(arg));
    }
    py::array_t<long long, py::array::forcecast> ints(a);
    std::vector<int> out(static_cast<std::size_t>(n_));
    for (int i = 0; i < n_; ++i) {
      const long long v = ints.data()[i];
      if (v < 0 || v >= kActions) {
        throw loop::InputError("actions[" + std::to_string(i) + "] must be in [0, " +
                               std::to_string(kActions - 1) + "], got " + std::to_string(v));
      }
      out[static_cast<std::size_t>(i)] = static_cast<int>(v);
    }
    return out;
  }

  // Runs f(lo, hi) over [0, n) in `threads_` chunks.
  void ForEachChunk(const std::function<void(int, int)>& f) {
    if (threads_ <= 1 || n_ == 1) {
      f(0, n_);
      return;
    }
    if (!pool_) pool_ = std::make_unique<ChunkPool>(std::min(threads_, n_));
    pool_->Run(n_, f);
  }

  // One world's step; an ended episode is reset at once (same-step auto-reset): the final
  // observation is kept in final_obs_ and obs_ holds the next episode's first one.
  void StepOne(int i, int action) {
    const auto k = static_cast<std::size_t>(i);
    sim::World& w = worlds_[k];
    StepOut& r = out_[k];
    r.task = static_cast<int>(w.task());
    const sim::StepResult s = w.Step(static_cast<sim::Action>(action));
    r.reward = s.reward;
    r.crashed = s.crashed;
    r.terminated = s.terminated;
    r.truncated = !s.terminated && (s.truncated || w.episode_step() >= loop::kMaxEpisodeSteps);
    returns_[k] += s.reward;
    ++lengths_[k];
    w.Observation(Row(&obs_, i));
    if (!(r.terminated || r.truncated)) return;
    std::copy_n(obs_.begin() + static_cast<std::ptrdiff_t>(k * kObs), kObs,
                final_obs_.begin() + static_cast<std::ptrdiff_t>(k * kObs));
    r.episode_return = returns_[k];
    r.episode_length = lengths_[k];
    returns_[k] = 0;
    lengths_[k] = 0;
    w.Reset(next_seed_[k]);
    next_seed_[k] += static_cast<std::uint64_t>(n_);
    w.Observation(Row(&obs_, i));
  }

  void ComputeMasks() {
    if (live_) shield_ = live_->Current();
    for (int i = 0; i < n_; ++i) {
      masks_[static_cast<std::size_t>(i)] =
          ShieldMask(shield_.get(), Row(obs_, i), worlds_[static_cast<std::size_t>(i)].ValidActions());
    }
  }

  template <typename Bits>
  py::array_t<bool> MaskArray(Bits bits) const {
    py::array_t<bool> out({n_, kActions});
    bool* d = out.mutable_data();
    for (int i = 0; i < n_; ++i) {
      const std::uint32_t m = bits(masks_[static_cast<std::size_t>(i)]);
      for (int a = 0; a < kActions; ++a) d[i * kActions + a] = (m >> a) & 1u;
    }
    return out;
  }

  py::dict Info() const {
    py::dict info;
    info["action_mask"] = MaskArray([](const MaskInfo& m) { return m.allowed; });
    info["valid_actions"] = MaskArray([](const MaskInfo& m) { return m.valid; });
    info["shield_forbidden"] =
        MaskArray([](const MaskInfo& m) { return m.valid & m.forbidden; });
    py::array_t<bool> fallback(n_), deadlock(n_);
    py::array_t<int> step(n_), task(n_);
    for (int i = 0; i < n_; ++i) {
      const MaskInfo& m = masks_[static_cast<std::size_t>(i)];
      fallback.mutable_data()[i] = m.fallback;
      deadlock.mutable_data()[i] = m.deadlock;
      step.mutable_data()[i] = worlds_[static_cast<std::size_t>(i)].episode_step();
      task.mutable_data()[i] = Task(i);
    }
    info["shield_fallback"] = fallback;
    info["deadlock"] = deadlock;
    info["episode_step"] = step;
    info["task_id"] = task;
    py::list names;
    for (int i = 0; i < n_; ++i) {
      names.append(sim::TaskName(worlds_[static_cast<std::size_t>(i)].task()));
    }
    info["task"] = names;
    return info;
  }

  static py::array_t<float> Observations(const std::vector<double>& obs) {
    const auto rows = static_cast<py::ssize_t>(obs.size() / kObs);
    py::array_t<float> out({rows, static_cast<py::ssize_t>(kObs)});
    float* d = out.mutable_data();
    for (std::size_t j = 0; j < obs.size(); ++j) d[j] = static_cast<float>(obs[j]);
    return out;
  }

  int n_, threads_;
  std::uint64_t seed_;
  std::shared_ptr<Shield> shield_;
  std::unique_ptr<LiveBase> live_;
  std::vector<sim::World> worlds_;
  std::vector<double> obs_, final_obs_;
  std::vector<std::uint64_t> next_seed_;
  std::vector<double> returns_;
  std::vector<int> lengths_;
  std::vector<MaskInfo> masks_;
  std::vector<StepOut> out_;
  bool started_ = false;
  std::unique_ptr<ChunkPool> pool_;  // threads_ > 1, started on the first step
};

}  // namespace

void BindVectorEnv(py::module_& m) {
  py::class_<VectorEnv>(m, "VectorEnv")
      .def(py::init([](const std::string& task, int n, const py::object& seed_arg,
                       const std::map<std::string, std::string>& config,
                       std::shared_ptr<Shield> shield, const std::optional<std::string>& rule_base,
                       const py::object& analyst, const std::optional<std::string>& library,
                       const std::string& log_dir, unsigned verify_timeout_ms, int threads) {
             const std::optional<std::uint64_t> seed = VectorSeed(seed_arg);
             if (rule_base && shield) {
               throw loop::InputError("give shield or rule_base, not both (a rule_base "
                                      "VectorEnv masks with the base's active rules)");
             }
             if (rule_base && !config.empty()) {
               throw loop::InputError(
                   "a rule_base VectorEnv records incidents that replay with the task's default "
                   "config; it takes no config (use shield=base.shield() there)");
             }
             if (!rule_base && !analyst.is_none()) {
               throw loop::InputError("an analyst needs a rule_base (where incidents and rules "
                                      "are stored)");
             }
             auto env = std::make_unique<VectorEnv>(task, n, seed, config, std::move(shield),
                                                    threads);
             if (rule_base) {
               LiveBaseOptions lo;
               lo.db = *rule_base;
               lo.task = task;
               lo.seed = seed.value_or(0);
               lo.analyst = analyst;
               lo.library = library ? *library : loop::FindDataFile("rules/highway.rules");
               lo.log_dir = log_dir;
               lo.verify_timeout_ms = verify_timeout_ms;
               env->AttachLiveBase(std::make_unique<LiveBase>(lo));
             }
             return env;
           }),
           py::arg("task"), py::arg("n"), py::arg("seed") = py::none(),
           py::arg("config") = std::map<std::string, std::string>{},
           py::arg("shield") = nullptr, py::arg("rule_base") = py::none(),
           py::arg("analyst") = py::none(), py::arg("library") = py::none(),
           py::arg("log_dir") = "", py::arg("verify_timeout_ms") = 10000,
           py::arg("threads") = 0)
      .def("reset", &VectorEnv::Reset, py::arg("seed") = py::none(),
           "Starts every environment: (obs (N, 88) float32, info); environment i from seed + i.")
      .def("step", &VectorEnv::Step, py::arg("actions"),
           "One step of every environment: (obs, reward, terminated, truncated, info), each "
           "batched; an ended episode is reset in the same step (info[\"final_observation\"]).")
      .def("action_masks", &VectorEnv::ActionMasks, "The current masks, bool (N, 5).")
      .def_property_readonly("num_envs", &VectorEnv::num_envs)
      .def_property_readonly("shield", &VectorEnv::shield,
                             "the shield the next step is masked with (None without one)")
      .def_property_readonly("analyst_log", &VectorEnv::mae_log,
                             "the library or synth analyst's mae.log (\"\" without one)");
}

}  // namespace rbs::python
