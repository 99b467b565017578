// The supervised worker: answers like the in-process verifier, and the watchdog kills a worker
// that never answers.
#include <signal.h>

#include <catch2/catch.hpp>
#include <cerrno>

#include "solver/supervised.h"
#include "tests/solver_fixtures.h"

namespace rbs::solver {
namespace {

using testing::One;
using testing::Parse;
using testing::ToySchema;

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

}  // namespace
}  // namespace rbs::solver
