#pragma once
// Internals of Verifier (solver/ only; includes z3++.h).
#include <z3++.h>

#include <chrono>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "solver/encoder.h"
#include "solver/search.h"
#include "solver/slot_needs.h"
#include "solver/verifier.h"

namespace rbs::solver {

// One rule of the base with what the encoding needs to know about it.
struct BaseEntry {
  rulebase::Rule rule;
  SlotNeeds pos;  // witnesses when the condition is asserted
  SlotNeeds neg;  // witnesses when it is negated
  bool nonlinear = false;
  bool order_dependent = false;
};

// The rules forbidding one action, each negated behind an assumption literal p!<base index>:
// p -> not C. A query asserts the new condition (inside push/pop) and assumes every literal;
// an unsat core names the implying rules.
struct ActionSolver {
  std::unique_ptr<z3::solver> solver;
  std::vector<int> world;
  std::vector<int> members;      // base indices
  std::vector<z3::expr> guards;  // parallel to members
};

// How the deadlock solver lays out slots. Pinned: action b's rules have their witnesses in
// their own block of slots [b*K, (b+1)*K) and a new rule in block A (= action count); exact
// when every rule is monotone in the present slots (no effective universal) since a deadlock
// needs one firing rule per action. Otherwise every rule ranges over the whole world.
struct DeadlockLayout {
  bool pinned = false;
  std::vector<int> block;  // slots per block, per row (pinned)
  std::vector<int> world;  // slots encoded per row
  bool operator==(const DeadlockLayout&) const = default;
};

// The long-lived deadlock solver: d!<i>!<b> -> C_i (on b's block) for every base rule i and
// action b it forbids. A new rule's delta is push; C_new; for each other action b:
// OR_{i in R_b} d!i!b; check; pop.
struct DeadlockSolver {
  std::unique_ptr<z3::solver> solver;
  DeadlockLayout layout;
  std::vector<std::vector<z3::expr>> fire;  // [base index][action]; false where not forbidden
};

class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double Ms() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_)
        .count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

struct Verifier::Impl {
  Impl(rulebase::Schema s, VerifierOptions o);

  std::vector<rulebase::Rule> originals;

  // Base management. `originals` is the base as given; `base` holds the entries of its
  // flattened rules (rulebase/strata.h), so every query below sees unchained conditions only.
  BaseEntry MakeEntry(const rulebase::Rule& rule) const;
  void SetFlatBase(const std::vector<rulebase::Rule>& flat);
  // `rule` flattened within the base plus itself (rulebase::FlattenAgainst).
  rulebase::Rule Flat(const rulebase::Rule& rule) const;
  // Whether adding or removing `rule` changes the meaning of a chained base rule (one that
  // tests an action of `rule`); then the flattened base entries are not reusable.
  bool Affects(const rulebase::Rule& rule) const;
  // A verifier whose base is `rules` already flattened (for the checks that must see the base
  // as it would be with a candidate added or a rule removed).
  std::unique_ptr<Verifier> WithFlatBase(const std::vector<rulebase::Rule>& flat) const;
  void Invalidate();
  std::vector<int> Members(int action) const;

  // Worlds.
  std::vector<int> WorldFor(const SlotNeeds& needs, bool order_dependent) const;
  static bool Covers(const std::vector<int>& have, const std::vector<int>& need);
  ActionSolver& ActionFor(int action, const std::vector<int>& world);
  DeadlockSolver& DeadlockFor(const DeadlockLayout& layout);
  DeadlockLayout LayoutFor(const BaseEntry* extra) const;
  // C of `e` for action `block` (the action index, or action_count for a new rule).
  z3::expr DeadlockCondition(const BaseEntry& e, const DeadlockLayout& layout, int block);
  void AddToDeadlock(DeadlockSolver& d, int index);

  // Solving.
  void Configure(z3::solver& s, std::uint64_t rlimit) const;
  z3::check_result Run(z3::solver& s, const z3::expr_vector& assumptions, CheckResult* out);
  // A fresh solver over Domain(world) (and SlotOrder(world) when `slot_order`).
  z3::check_result Fresh(const std::vector<z3::expr>& formulas, bool nonlinear,
                         const std::vector<int>& world, bool slot_order, CheckResult* out,
                         std::optional<z3::model>* model = nullptr);
  std::vector<int> ShrinkCore(z3::solver& s, const ActionSolver& as, z3::expr_vector core,
                              CheckResult* out);
  int GuardIndex(const z3::expr& literal) const;

  // The concrete-state search (search.h): a confirmed state satisfying `goal`, or nullopt.
  // `salt` varies the seed per question. `effort`: 0 one climb, 1 VerifierOptions::search_restarts
  // climbs, 2 four times as many. `start`: a rule whose known firing state (fires_at, found on
  // demand) is climbed from first.
  std::optional<std::vector<double>> Search(const std::vector<Clause>& goal, std::uint64_t salt,
                                            int effort, const rulebase::Rule* start = nullptr);
  // The deadlock witness at a concrete observation: per action a rule that fires on it exactly
  // (`extra` first), exact = every action has one.
  DeadlockWitness WitnessAt(std::vector<double> observation, const BaseEntry* extra);
  // Clauses: every action of `skip` excluded, each other action forbidden by some base rule.
  std::vector<Clause> ForbidAll(const std::vector<int>& skip) const;

  // Witnesses.
  std::vector<double> ObservationFromModel(const z3::model& m, const std::vector<int>& world);
  DeadlockWitness MakeWitness(const z3::model& m, const std::vector<int>& world,
                              const BaseEntry* extra);
  bool FiresExact(const rulebase::Expr& when, const std::vector<z3::expr>& values);
  std::vector<z3::expr> GroundValues(std::span<const double> observation);

  // Checks.
  CheckResult Satisfiable(const BaseEntry& e, bool positive);
  CheckResult RedundantFor(const BaseEntry& e, int action, std::vector<int>* core_rules);
  // `core_rules`, when given, receives the implying base indices on kFail.
  Result RuleSubsumedFor(const BaseEntry& e, int victim, int action, CheckResult* out,
                         std::vector<int>* core_rules = nullptr);
  DeadlockResult DeadlockQuery(const BaseEntry* extra);
  // Sets res->resolution for a new rule's deadlock (verifier.h): whether the declared semantics
  // resolve every new deadlock state; an unresolved state found replaces the witness.
  void JudgeResolution(const BaseEntry& extra, DeadlockResult* res);
  // The Z3 part of DeadlockQuery: with `extra`, only states where some action of extra's was
  // allowed by the base (a new deadlock).
  z3::check_result DeadlockZ3(const BaseEntry* extra, CheckResult* out,
                              std::optional<z3::model>* model, std::vector<int>* world);
  // A proof that `extra` creates no deadlock from one necessary condition at a time: for each
  // of its actions a, some single clause (the new rule, or "action b is forbidden") cannot hold
  // on any one slot together with "no rule forbidding a fires" there. Exact projections when
  // every rule involved is monotone in the present slots; false when nothing was proven.
  // `exact`: the exact formulas instead of their linear abstraction.
  bool DeadlockProjectedUnsat(const BaseEntry& extra, bool exact, CheckResult* out);
  // Whether some rule of `any_of` fires while none of `none_of` does, over `world`: on the
  // linear abstraction of the feature products (Encoder::SetAbstractProducts; unsat there is a
  // proof), or exactly when `exact`; under Z3 resource limit `rlimit`. unsat = proven
  // impossible.
  z3::check_result ProveUnsat(const std::vector<const BaseEntry*>& any_of,
                              const std::vector<const BaseEntry*>& none_of,
                              const std::vector<int>& world, bool nonlinear, bool exact,
                              std::uint64_t rlimit, CheckResult* out);

  rulebase::Schema schema;
  VerifierOptions options;
  z3::context ctx;
  Encoder enc;
  std::vector<BaseEntry> base;
  std::vector<std::optional<ActionSolver>> actions;
  std::optional<DeadlockSolver> deadlock;
  std::unique_ptr<z3::solver> scratch;  // vacuity / tautology
  // A state where each rule fires, found by the vacuity search: deadlock searches start there.
  std::map<std::string, std::vector<double>> fires_at;
};

}  // namespace rbs::solver
