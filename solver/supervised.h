#pragma once
// A Checker whose Z3 work runs in a forked worker process under a watchdog.
//
// Z3 4.8.12 can overrun its own timeout and can deadlock in its timer thread pool
// (rule-verification.md 3.4), so no Z3 call runs in the caller's process. Each request is sent
// to the worker over a socket; if no answer arrives within `watchdog_ms` of wall time the worker
// is killed (SIGKILL) and the check reports `unknown` with the reason. The next request forks a
// fresh worker from the current base (the parent keeps the base). A worker that crashes is
// treated the same way.
//
// Fork: the worker is forked from the calling process, which never creates a Z3 context itself.
// Create and use a SupervisedVerifier from one thread; it is not thread-safe.
#include <sys/types.h>

#include <memory>
#include <string>
#include <vector>

#include "solver/verifier.h"

namespace rbs::solver {

struct SupervisorOptions {
  // Wall-clock bound per request, in ms. Must exceed the slowest legitimate check.
  unsigned watchdog_ms = 30'000;
};

class SupervisedVerifier final : public Checker {
 public:
  SupervisedVerifier(rulebase::Schema schema, VerifierOptions options = {},
                     SupervisorOptions supervisor = {});
  ~SupervisedVerifier() override;  // ends the worker
  SupervisedVerifier(const SupervisedVerifier&) = delete;
  SupervisedVerifier& operator=(const SupervisedVerifier&) = delete;

  void SetBase(std::vector<rulebase::Rule> rules) override;
  void AddRule(const rulebase::Rule& rule) override;
  void RetireRule(const std::string& name) override;

  CheckResult Vacuous(const rulebase::Rule& rule) override;
  CheckResult Tautology(const rulebase::Rule& rule) override;
  CheckResult Redundant(const rulebase::Rule& rule) override;
  CheckResult Subsumes(const rulebase::Rule& rule,
                       const std::vector<std::string>& still_needed = {}) override;
  DeadlockResult Deadlock(const rulebase::Rule& rule) override;
  DeadlockResult BaseDeadlock() override;
  CheckResult RedundantInBase(const std::string& name) override;
  CheckResult Incident(const rulebase::Rule& rule, std::span<const double> observation,
                       int action) override;
  Limits limits() const override;

  // Fault injection for tests: the worker stops answering (it sleeps) on the next check. The
  // environment variable RBS_TEST_SOLVER_HANG=N does the same for the N-th check (1-based).
  void HangNextCheckForTesting();
  // How many times a worker was killed or found dead and replaced.
  int restarts() const;
  // The current worker's pid, or -1 when none is running.
  pid_t worker_pid() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rbs::solver
