#include "solver/supervised.h"

#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <exception>
#include <stdexcept>
#include <thread>

#include "solver/verifier_impl.h"
#include "solver/wire.h"
#include "solver/z3_info.h"

namespace rbs::solver {

namespace {

enum class Kind : std::uint64_t {
  kSetBase = 1,
  kAddRule,
  kRetire,
  kVacuous,
  kTautology,
  kRedundant,
  kSubsumes,
  kDeadlock,
  kBaseDeadlock,
  kIncident,
  kRedundantInBase,
};

std::string Dispatch(Verifier& v, const std::string& request) {
  wire::Reader r(request);
  const Kind kind = static_cast<Kind>(r.U64());
  const bool hang = r.Bool();
  if (hang) {
    while (true) std::this_thread::sleep_for(std::chrono::hours(1));
  }
  wire::Writer w;
  try {
    switch (kind) {
      case Kind::kSetBase: {
        std::vector<rulebase::Rule> rules(r.U64());
        for (auto& rule : rules) rule = wire::ReadRule(r);
        v.SetBase(std::move(rules));
        return w.bytes();
      }
      case Kind::kAddRule:
        v.AddRule(wire::ReadRule(r));
        return w.bytes();
      case Kind::kRetire:
        v.RetireRule(r.Str());
        return w.bytes();
      case Kind::kVacuous:
        wire::WriteCheck(w, v.Vacuous(wire::ReadRule(r)));
        break;
      case Kind::kTautology:
        wire::WriteCheck(w, v.Tautology(wire::ReadRule(r)));
        break;
      case Kind::kRedundant:
        wire::WriteCheck(w, v.Redundant(wire::ReadRule(r)));
        break;
      case Kind::kSubsumes:
      {
        const rulebase::Rule rule = wire::ReadRule(r);
        std::vector<std::string> still_needed(r.U64());
        for (auto& name : still_needed) name = r.Str();
        wire::WriteCheck(w, v.Subsumes(rule, still_needed));
      }
        break;
      case Kind::kDeadlock:
        wire::WriteDeadlock(w, v.Deadlock(wire::ReadRule(r)));
        break;
      case Kind::kBaseDeadlock:
        wire::WriteDeadlock(w, v.BaseDeadlock());
        break;
      case Kind::kRedundantInBase:
        wire::WriteCheck(w, v.RedundantInBase(r.Str()));
        break;
      case Kind::kIncident: {
        const rulebase::Rule rule = wire::ReadRule(r);
        const std::vector<double> obs = wire::ReadDoubles(r);
        const int action = static_cast<int>(r.I64());
        wire::WriteCheck(w, v.Incident(rule, obs, action));
        break;
      }
    }
  } catch (const std::exception& e) {
    // A solver error is a value for the caller: `unknown` with the message.
    wire::Writer err;
    CheckResult c;
    c.result = Result::kUnknown;
    c.reason = std::string("solver error: ") + e.what();
    wire::WriteCheck(err, c);
    if (kind == Kind::kDeadlock || kind == Kind::kBaseDeadlock) err.Bool(false);
    return err.bytes();
  }
  return w.bytes();
}

[[noreturn]] void WorkerMain(int fd, const rulebase::Schema& schema, VerifierOptions options,
                             const std::vector<rulebase::Rule>& base) {
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);
  int code = 0;
  try {
    Verifier v(schema, options);
    v.SetBase(base);
    std::string request;
    bool timed_out = false;
    while (wire::ReceiveFrame(fd, -1, &request, &timed_out)) {
      if (!wire::SendFrame(fd, Dispatch(v, request))) break;
    }
    // Out without destroying the verifier: freeing its memory is work for nothing in a process
    // that ends here, and the allocator of a child forked from a multi-threaded parent may hold a
    // lock that another parent thread had taken at the fork (seen under ASan: a worker stuck in
    // free() in ~Verifier, its parent in waitpid, for ever).
    ::_exit(0);
  } catch (...) {
    code = 3;
  }
  ::_exit(code);  // no atexit handlers or stdio flushes of the parent's state
}

}  // namespace

struct SupervisedVerifier::Impl {
  rulebase::Schema schema;
  VerifierOptions options;
  SupervisorOptions supervisor;
  std::vector<rulebase::Rule> base;
  pid_t pid = -1;
  int fd = -1;
  int restarts = 0;
  bool hang_next = false;
  // Test hook: RBS_TEST_SOLVER_HANG=N makes the worker stop answering on the N-th check of this
  // verifier (1-based), so that end-to-end tests can drive the watchdog through `rbs`.
  long hang_at = [] {
    const char* v = std::getenv("RBS_TEST_SOLVER_HANG");
    return v != nullptr ? std::strtol(v, nullptr, 10) : 0L;
  }();
  long checks = 0;

  void Start() {
    int fds[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, fds) != 0) {
      throw std::runtime_error("solver worker: socketpair failed");
    }
    const pid_t child = ::fork();
    if (child < 0) {
      ::close(fds[0]);
      ::close(fds[1]);
      throw std::runtime_error("solver worker: fork failed");
    }
    if (child == 0) {
      // Keep only the standard streams and this worker's socket: a copy of another worker's
      // socket (a second verifier in the same process) would keep that worker from seeing EOF.
      ::close_range(3, static_cast<unsigned>(fds[1]) - 1, 0);
      ::close_range(static_cast<unsigned>(fds[1]) + 1, ~0u, 0);
      WorkerMain(fds[1], schema, options, base);
    }
    ::close(fds[1]);
    pid = child;
    fd = fds[0];
  }

  // Ends the worker. A healthy one sees EOF and exits at once; one that has not exited within
  // kStopGraceMs (stuck: a child forked from a multi-threaded process can inherit a lock that
  // another thread held) is killed, so that no destructor waits on a worker for ever.
  void Stop(bool kill_it) {
    if (pid <= 0) return;
    constexpr int kStopGraceMs = 2000;
    if (kill_it) ::kill(pid, SIGKILL);
    ::close(fd);
    if (!kill_it && !ReapedWithin(pid, kStopGraceMs)) {
      ::kill(pid, SIGKILL);
      kill_it = true;
    }
    if (kill_it) {
      int status = 0;
      ::waitpid(pid, &status, 0);
    }
    pid = -1;
    fd = -1;
  }

  // Whether `child` exited (and was reaped) within `ms` milliseconds.
  static bool ReapedWithin(pid_t child, int ms) {
    for (int waited = 0; waited <= ms; ++waited) {
      int status = 0;
      if (::waitpid(child, &status, WNOHANG) == child) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return false;
  }

  // Sends one request; returns the answer, or an empty optional with *why set.
  std::optional<std::string> Call(Kind kind, const std::string& body, bool is_check,
                                  std::string* why, double* waited_ms) {
    Stopwatch sw;
    if (pid <= 0) Start();
    wire::Writer w;
    w.U64(static_cast<std::uint64_t>(kind));
    if (is_check && ++checks == hang_at) hang_next = true;
    w.Bool(is_check && hang_next);
    if (is_check) hang_next = false;
    std::string payload = w.bytes() + body;
    std::string answer;
    bool timed_out = false;
    const bool ok =
        wire::SendFrame(fd, payload) &&
        wire::ReceiveFrame(fd, static_cast<int>(supervisor.watchdog_ms), &answer, &timed_out);
    *waited_ms = sw.Ms();
    if (ok) return answer;
    if (timed_out) {
      *why = "watchdog: the solver worker gave no answer within " +
             std::to_string(supervisor.watchdog_ms) + " ms; it was killed and restarted";
      Stop(true);
    } else {
      int status = 0;
      const pid_t dead = pid;
      ::close(fd);
      ::waitpid(dead, &status, 0);
      pid = -1;
      fd = -1;
      *why = WIFSIGNALED(status)
                 ? "the solver worker died from signal " + std::to_string(WTERMSIG(status))
                 : "the solver worker exited unexpectedly";
      *why += "; it was restarted";
    }
    ++restarts;
    return std::nullopt;
  }

  void Update(Kind kind, const std::string& body) {
    if (pid <= 0) return;  // the next worker is forked with the current base
    std::string why;
    double ms = 0;
    (void)Call(kind, body, false, &why, &ms);
  }

  CheckResult Check(Kind kind, const std::string& body) {
    std::string why;
    double ms = 0;
    const auto answer = Call(kind, body, true, &why, &ms);
    if (!answer) {
      CheckResult c;
      c.result = Result::kUnknown;
      c.reason = why;
      c.ms = ms;
      return c;
    }
    wire::Reader r(*answer);
    CheckResult c = wire::ReadCheck(r);
    if (!r.ok()) throw std::logic_error("solver worker: malformed answer");
    return c;
  }

  DeadlockResult CheckDeadlock(Kind kind, const std::string& body) {
    std::string why;
    double ms = 0;
    const auto answer = Call(kind, body, true, &why, &ms);
    DeadlockResult d;
    if (!answer) {
      d.check.result = Result::kUnknown;
      d.check.reason = why;
      d.check.ms = ms;
      return d;
    }
    wire::Reader r(*answer);
    d = wire::ReadDeadlock(r);
    if (!r.ok()) throw std::logic_error("solver worker: malformed answer");
    return d;
  }
};

namespace {

std::string RuleBody(const rulebase::Rule& rule) {
  wire::Writer w;
  wire::WriteRule(w, rule);
  return w.bytes();
}

}  // namespace

SupervisedVerifier::SupervisedVerifier(rulebase::Schema schema, VerifierOptions options,
                                       SupervisorOptions supervisor)
    : impl_(std::make_unique<Impl>()) {
  impl_->schema = std::move(schema);
  impl_->options = options;
  impl_->supervisor = supervisor;
}

SupervisedVerifier::~SupervisedVerifier() { impl_->Stop(false); }

void SupervisedVerifier::SetBase(std::vector<rulebase::Rule> rules) {
  impl_->base = std::move(rules);
  wire::Writer w;
  w.U64(impl_->base.size());
  for (const auto& r : impl_->base) wire::WriteRule(w, r);
  impl_->Update(Kind::kSetBase, w.bytes());
}

void SupervisedVerifier::AddRule(const rulebase::Rule& rule) {
  impl_->base.push_back(rule);
  impl_->Update(Kind::kAddRule, RuleBody(rule));
}

void SupervisedVerifier::RetireRule(const std::string& name) {
  auto& b = impl_->base;
  b.erase(
      std::remove_if(b.begin(), b.end(), [&](const rulebase::Rule& r) { return r.name == name; }),
      b.end());
  wire::Writer w;
  w.Str(name);
  impl_->Update(Kind::kRetire, w.bytes());
}

CheckResult SupervisedVerifier::Vacuous(const rulebase::Rule& rule) {
  return impl_->Check(Kind::kVacuous, RuleBody(rule));
}

CheckResult SupervisedVerifier::Tautology(const rulebase::Rule& rule) {
  return impl_->Check(Kind::kTautology, RuleBody(rule));
}

CheckResult SupervisedVerifier::Redundant(const rulebase::Rule& rule) {
  return impl_->Check(Kind::kRedundant, RuleBody(rule));
}

CheckResult SupervisedVerifier::Subsumes(const rulebase::Rule& rule,
                                         const std::vector<std::string>& still_needed) {
  wire::Writer w;
  w.U64(still_needed.size());
  for (const std::string& name : still_needed) w.Str(name);
  return impl_->Check(Kind::kSubsumes, RuleBody(rule) + w.bytes());
}

DeadlockResult SupervisedVerifier::Deadlock(const rulebase::Rule& rule) {
  return impl_->CheckDeadlock(Kind::kDeadlock, RuleBody(rule));
}

DeadlockResult SupervisedVerifier::BaseDeadlock() {
  return impl_->CheckDeadlock(Kind::kBaseDeadlock, "");
}

CheckResult SupervisedVerifier::RedundantInBase(const std::string& name) {
  wire::Writer w;
  w.Str(name);
  return impl_->Check(Kind::kRedundantInBase, w.bytes());
}

CheckResult SupervisedVerifier::Incident(const rulebase::Rule& rule,
                                         std::span<const double> observation, int action) {
  wire::Writer w;
  wire::WriteRule(w, rule);
  wire::WriteDoubles(w, std::vector<double>(observation.begin(), observation.end()));
  w.I64(action);
  return impl_->Check(Kind::kIncident, w.bytes());
}

Limits SupervisedVerifier::limits() const {
  Limits l;
  l.z3_version = Z3Version();
  l.rlimit = impl_->options.rlimit;
  l.fallback_rlimit = impl_->options.fallback_rlimit;
  l.timeout_ms = impl_->options.timeout_ms;
  l.watchdog_ms = impl_->supervisor.watchdog_ms;
  l.symmetry_reduction = impl_->options.symmetry_reduction;
  return l;
}

void SupervisedVerifier::HangNextCheckForTesting() { impl_->hang_next = true; }

int SupervisedVerifier::restarts() const { return impl_->restarts; }

pid_t SupervisedVerifier::worker_pid() const { return impl_->pid; }

}  // namespace rbs::solver
