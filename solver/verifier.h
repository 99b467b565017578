#pragma once
// The Z3 checks on a submitted rule (rules.md section 4), against a base of active rules.
//
// Every check is a satisfiability question over the schema's domain (each feature in its range
// [lo, hi], bool features 0 or 1), encoded exactly: reals, exact rationals, abs/min/max as
// if-then-else, quantifiers over the present slots of a group. "Exists a vehicle" rules are
// checked on a reduced world with one symbolic slot per needed witness instead of every slot
// (slot symmetry, rule-verification.md 3.3); `VerifierOptions::symmetry_reduction = false`
// encodes every slot (the reference for the differential test).
//
// Results are values: `unknown` (the solver gave up: rlimit, timeout, a nonlinear problem it
// could not decide, or a killed worker) is never a pass. Z3 stays behind the pimpl; this header
// speaks rulebase types only.
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "rulebase/expr.h"
#include "rulebase/schema.h"

namespace rbs::solver {

enum class Result : std::uint8_t { kPass, kFail, kUnknown, kSkipped };

// "pass", "fail", "unknown", "skipped" (the words of the JSON report).
const char* ResultName(Result result);

struct VerifierOptions {
  // One symbolic slot per needed witness instead of every slot of a group. Exact whenever no
  // existential slot quantifier sits under a universal one (checked; otherwise every slot).
  bool symmetry_reduction = true;
  // Deterministic Z3 resource limit per check of the incremental per-action solvers, in Z3's
  // rlimit units (about 10^5-10^6 per second on this machine). 0 = no limit.
  std::uint64_t rlimit = 20'000'000;
  // rlimit of each proof attempt on a necessary condition (the deadlock projections): on the
  // linear abstraction of the feature products (fast to refute or prove), then exactly.
  std::uint64_t abstraction_rlimit = 500'000;
  std::uint64_t proof_rlimit = 3'000'000;
  // rlimit of the fresh nonlinear (QF_NRA, nlsat) solver used when the incremental one answers
  // unknown. 0 disables the fallback.
  std::uint64_t fallback_rlimit = 50'000'000;
  // Z3's own soft timeout per solver call, in ms (Z3 4.8.12 may overrun it; the supervised
  // worker's watchdog is the hard bound). 0 = none.
  unsigned timeout_ms = 10'000;
  // Shrink an unsat core with more than this many rule literals by deletion (drop one, re-check).
  int core_shrink_above = 2;
  // Look for a concrete state first (search.h): a confirmed state answers a check at once
  // (vacuous, tautology, redundant, subsumes: pass; deadlock: fail), so that Z3 is only asked
  // to prove that no such state exists. false = Z3 only (the reference).
  bool search_first = true;
  int search_restarts = 6;  // SearchOptions::restarts of a full search (a long one: 4x)
  int search_steps = 600;   // SearchOptions::steps
  std::uint64_t search_seed = 1;
};

// The limits a result was obtained under (stored with every result).
struct Limits {
  std::string z3_version;  // "4.8.12.0"
  std::uint64_t rlimit = 0;
  std::uint64_t fallback_rlimit = 0;
  unsigned timeout_ms = 0;
  unsigned watchdog_ms = 0;  // 0 when run in-process
  bool symmetry_reduction = true;
};

// The outcome of one check.
struct CheckResult {
  Result result = Result::kSkipped;
  double ms = 0.0;                 // wall time of the check
  std::string reason;              // why it failed / is unknown ("" on pass)
  std::vector<std::string> rules;  // redundant: implied_by; subsumes: the subsumed rules
  std::uint64_t rlimit_used = 0;   // Z3 resource units spent
  bool fallback_used = false;      // the fresh nonlinear solver was needed
  // How the answer was found: "search" (a concrete state, exactly confirmed), "z3" (the
  // incremental solver), "z3-fresh" (the fresh fallback solver), "observed" (a logged or
  // incident state), "trivial" (no query needed), "" (not run).
  std::string method;
};

// A state where every action is forbidden, as a full observation (schema.size() doubles; slots
// the witness does not use are absent), and per action (schema order) a rule that fires on it.
struct DeadlockWitness {
  std::vector<double> observation;
  std::vector<std::string> fired;  // fired[a] = name of a rule forbidding action a
  bool exact = false;              // the double observation re-checked exactly: every action fires
};

// The deadlock check asks whether a new rule creates states where every action is forbidden
// that were not so before (adding a rule only shrinks the allowed set, so any new such state has
// the new rule firing and one of its actions allowed by the base). States that were already
// fully forbidden are information, not a failure: `existing` shows one where the new rule fires.
struct DeadlockResult {
  CheckResult check;  // kFail = the rule creates a deadlock state (`witness`)
  std::optional<DeadlockWitness> witness;
  std::optional<DeadlockWitness> existing;  // pass: a state every action was forbidden in before
  // Deadlock (kFail) of a new rule: whether the base's declared semantics (the rules'
  // severities, rulebase/deadlock.h) resolve every new deadlock state, not only the witness.
  // kPass: proven for every state; kFail: `witness` is a state they do not resolve; kUnknown:
  // undecided (treat as kFail); kSkipped: not asked (no deadlock, or the base check).
  Result resolution = Result::kSkipped;
};

// The check interface, implemented in-process (Verifier) and in a supervised worker
// (SupervisedVerifier). Rules must be checked against the schema given at construction.
class Checker {
 public:
  virtual ~Checker() = default;

  // The active base. Rules are referred to by name; names are unique.
  virtual void SetBase(std::vector<rulebase::Rule> rules) = 0;
  virtual void AddRule(const rulebase::Rule& rule) = 0;
  // Removes a rule from the base (solver state is rebuilt); unknown names are ignored.
  virtual void RetireRule(const std::string& name) = 0;

  // fail = the condition holds in no state of the domain.
  virtual CheckResult Vacuous(const rulebase::Rule& rule) = 0;
  // fail = the condition holds in every state of the domain.
  virtual CheckResult Tautology(const rulebase::Rule& rule) = 0;
  // fail = for every action of the rule, the active rules already forbid it wherever the rule
  // fires; `rules` = the implying rules (union of the unsat cores over the rule's actions).
  virtual CheckResult Redundant(const rulebase::Rule& rule) = 0;
  // Informational: `rules` = active rules that are redundant once `rule` is added (result kPass
  // when none, kFail when some, kUnknown when a query was undecided). `still_needed`: active
  // rules known to stay needed (a concrete state shows it), which are not queried.
  virtual CheckResult Subsumes(const rulebase::Rule& rule,
                               const std::vector<std::string>& still_needed = {}) = 0;
  // fail = with `rule` added there is a state where every action is forbidden that the base
  // alone left some action in (see DeadlockResult).
  virtual DeadlockResult Deadlock(const rulebase::Rule& rule) = 0;
  // Whether the whole active base leaves some state with every action forbidden.
  virtual DeadlockResult BaseDeadlock() = 0;
  // Whether active rule `name` is redundant given the other active rules (fail = redundant,
  // `rules` = the implying rules); kSkipped for an unknown name. For the audit.
  virtual CheckResult RedundantInBase(const std::string& name) = 0;
  // pass = `rule` forbids `action` on `observation` (exact arithmetic on the double values).
  virtual CheckResult Incident(const rulebase::Rule& rule, std::span<const double> observation,
                               int action) = 0;

  virtual Limits limits() const = 0;
};

// In-process verifier: one Z3 context, per-action incremental solvers with assumption literals,
// a long-lived deadlock solver that checks only a new rule's delta. Not thread-safe; use one per
// thread. Prefer SupervisedVerifier in programs: Z3 4.8.12 can hang (rule-verification.md 3.4).
class Verifier final : public Checker {
 public:
  Verifier(rulebase::Schema schema, VerifierOptions options = {});
  ~Verifier() override;
  Verifier(const Verifier&) = delete;
  Verifier& operator=(const Verifier&) = delete;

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

  // Exact evaluation of a rule's condition on an observation (every double taken as the exact
  // rational it is). Precondition: observation.size() == schema.size().
  bool Fires(const rulebase::Rule& rule, std::span<const double> observation);

  const rulebase::Schema& schema() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rbs::solver
