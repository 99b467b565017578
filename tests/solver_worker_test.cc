// The supervised worker: answers like the in-process verifier, and the watchdog kills a worker
// that never answers.
#include <signal.h>

#include <unistd.h>

#include <catch2/catch.hpp>
#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "solver/supervised.h"
#include "tests/solver_fixtures.h"

namespace rbs::solver {
namespace {

using testing::One;
using testing::Parse;
using testing::ToySchema;

// Children of this process that are zombies (state Z in /proc/PID/stat, parent us).
std::vector<pid_t> DefunctChildren() {
  std::vector<pid_t> out;
  const pid_t me = ::getpid();
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream in(entry.path() / "stat");
    std::string line;
    if (!std::getline(in, line)) continue;
    // "pid (comm) S ppid ...": comm may hold spaces and parentheses; the last ')' ends it.
    const auto close = line.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(line.substr(close + 1));
    char state = '?';
    long ppid = 0;
    rest >> state >> ppid;
    if (state == 'Z' && ppid == me) out.push_back(static_cast<pid_t>(std::stol(name)));
  }
  return out;
}

TEST_CASE("the supervised worker gives the in-process verifier's answers") {
  SupervisedVerifier sv(ToySchema());
  Verifier v(ToySchema());
  const auto base = Parse(R"(
rule origin: forbid faster when exists v in vehicles: v.x > 0 and v.x < 30 and abs(v.y) < 2
rule other: forbid idle when ego.vx > 30
)");
  sv.SetBase(base);
  v.SetBase(base);
  const auto tight =
      One("rule tight: forbid faster when exists v in vehicles: v.x > 1 and "
          "v.x < 29 and abs(v.y) < 1");
  const CheckResult a = sv.Redundant(tight);
  const CheckResult b = v.Redundant(tight);
  CHECK(a.result == Result::kFail);
  CHECK(a.result == b.result);
  CHECK(a.rules == b.rules);
  CHECK(a.rlimit_used == b.rlimit_used);  // deterministic: same work in both processes
  CHECK(sv.Vacuous(tight).result == Result::kPass);
  sv.AddRule(tight);
  CHECK(sv.Redundant(tight).result == Result::kFail);
  sv.RetireRule("origin");
  sv.RetireRule("tight");
  CHECK(sv.Redundant(tight).result == Result::kPass);
  std::vector<double> obs(ToySchema().size(), 0.0);
  obs[2] = 1;   // vehicles.0.present
  obs[3] = 10;  // vehicles.0.x
  CHECK(sv.Incident(tight, obs, 3).result == Result::kPass);
  CHECK(sv.limits().watchdog_ms == 30'000);
  CHECK(sv.restarts() == 0);
}

TEST_CASE("the watchdog kills a worker that never answers and the next check works") {
  SupervisorOptions so;
  // Long enough that a normal check on a loaded 2-core machine (fork, Z3 start, the base)
  // never reaches it; a hung worker always does.
  so.watchdog_ms = 2000;
  SupervisedVerifier sv(ToySchema(), {}, so);
  const auto rule = One("rule r: forbid faster when ego.vx > 10");
  CHECK(sv.Vacuous(rule).result == Result::kPass);
  const pid_t first = sv.worker_pid();
  REQUIRE(first > 0);
  sv.HangNextCheckForTesting();
  const CheckResult hung = sv.Vacuous(rule);
  CHECK(hung.result == Result::kUnknown);
  CHECK(hung.reason.find("watchdog") != std::string::npos);
  CHECK(hung.ms >= 2000);
  CHECK(hung.ms < 20000);
  CHECK(sv.restarts() == 1);
  CHECK(sv.worker_pid() == -1);
  errno = 0;
  CHECK(::kill(first, 0) == -1);  // killed and reaped
  CHECK(errno == ESRCH);
  // A fresh worker is forked with the base and answers again.
  CHECK(sv.Vacuous(rule).result == Result::kPass);
  CHECK(sv.worker_pid() > 0);
  CHECK(sv.worker_pid() != first);
  const DeadlockResult d = [&] {
    sv.HangNextCheckForTesting();
    return sv.BaseDeadlock();
  }();
  CHECK(d.check.result == Result::kUnknown);
  CHECK(sv.restarts() == 2);
}

TEST_CASE("a worker that dies is reported as unknown and replaced") {
  SupervisedVerifier sv(ToySchema());
  const auto rule = One("rule r: forbid faster when ego.vx > 10");
  CHECK(sv.Tautology(rule).result == Result::kPass);
  ::kill(sv.worker_pid(), SIGKILL);
  const CheckResult r = sv.Tautology(rule);
  CHECK(r.result == Result::kUnknown);
  CHECK(r.reason.find("signal 9") != std::string::npos);
  CHECK(sv.Tautology(rule).result == Result::kPass);
}

TEST_CASE("a worker that never answers leaves no zombie, over several restarts") {
  SupervisorOptions so;
  so.watchdog_ms = 1500;
  SupervisedVerifier sv(ToySchema(), {}, so);
  const auto rule = One("rule r: forbid faster when ego.vx > 10");
  std::vector<pid_t> killed;
  for (int round = 0; round < 3; ++round) {
    REQUIRE(sv.Vacuous(rule).result == Result::kPass);
    killed.push_back(sv.worker_pid());
    sv.HangNextCheckForTesting();
    const CheckResult hung = sv.Vacuous(rule);
    CHECK(hung.result == Result::kUnknown);
    CHECK(hung.ms < 1500 + 5000);  // within the bound (plus the kill and reap)
    CHECK(DefunctChildren().empty());
  }
  CHECK(sv.restarts() == 3);
  for (const pid_t p : killed) {
    errno = 0;
    CHECK(::kill(p, 0) == -1);
    CHECK(errno == ESRCH);
  }
  // A crash (the worker killed from outside) is reaped too.
  REQUIRE(sv.Vacuous(rule).result == Result::kPass);
  ::kill(sv.worker_pid(), SIGKILL);
  CHECK(sv.Vacuous(rule).result == Result::kUnknown);
  CHECK(DefunctChildren().empty());
  CHECK(sv.Vacuous(rule).result == Result::kPass);
  CHECK(sv.restarts() == 4);
}

TEST_CASE("RBS_TEST_SOLVER_HANG makes the N-th check hang; the watchdog answers unknown") {
  ::setenv("RBS_TEST_SOLVER_HANG", "2", 1);
  SupervisorOptions so;
  so.watchdog_ms = 1500;
  SupervisedVerifier sv(ToySchema(), {}, so);
  ::unsetenv("RBS_TEST_SOLVER_HANG");
  const auto rule = One("rule r: forbid faster when ego.vx > 10");
  CHECK(sv.Vacuous(rule).result == Result::kPass);
  const CheckResult second = sv.Tautology(rule);
  CHECK(second.result == Result::kUnknown);
  CHECK(second.reason.find("watchdog") != std::string::npos);
  CHECK(sv.Tautology(rule).result == Result::kPass);
  CHECK(sv.restarts() == 1);
  CHECK(DefunctChildren().empty());
}

TEST_CASE("a rule that drives Z3 past its bound gives unknown in time; the worker goes on") {
  VerifierOptions o;
  o.rlimit = 1;             // every Z3 call runs out at once
  o.fallback_rlimit = 1;
  SupervisorOptions so;
  so.watchdog_ms = 20000;
  SupervisedVerifier sv(ToySchema(), o, so);
  sv.SetBase(Parse(R"(
rule q1: forbid faster when exists v in vehicles: v.x * v.x + v.vx * ego.vx < 50 and v.x > 0
rule q2: forbid faster when exists v in vehicles: v.x * v.vx - ego.vx * ego.vx > 10
)"));
  const auto hard =
      One("rule q3: forbid faster when exists v in vehicles: v.x * v.x + v.vx * ego.vx < 20 and "
          "v.x > 1 and v.x * v.vx > 3");
  const CheckResult r = sv.Redundant(hard);
  CHECK(r.result == Result::kUnknown);
  CHECK(!r.reason.empty());
  CHECK(r.reason.find("watchdog") == std::string::npos);  // Z3's own bound, not the watchdog
  CHECK(r.ms < so.watchdog_ms);
  const pid_t worker = sv.worker_pid();
  CHECK(worker > 0);
  // The same worker answers the next check (found by the state search, no Z3 needed).
  CHECK(sv.Vacuous(hard).result == Result::kPass);
  CHECK(sv.worker_pid() == worker);
  CHECK(sv.restarts() == 0);
  CHECK(DefunctChildren().empty());
}

}  // namespace
}  // namespace rbs::solver
