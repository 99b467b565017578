#pragma once
// The compiled fast path (rules.md section 7): the shield's per-step evaluation.
//
//   auto shield = CompiledShield::Compile(schema, rules);      // immutable, shareable
//   ShieldEvaluator eval(shield);                               // one per thread (scratch)
//   std::uint32_t forbidden = eval.Forbidden(obs);              // bit a: action a forbidden
//
// Design (reference rule-verification.md section 4.3):
//  * every rule's condition is lowered into one graph of nodes shared by all rules (hash
//    consing): a sub-expression used by many rules ("same lane", "ahead", (ego.vx + 5)^2) is one
//    node, computed at most once per observation, and only when a rule needs it (lazily);
//  * a node depends on nothing (global: computed once) or on one slot variable of a group; slot
//    nodes are computed for all slots at once over a structure-of-arrays copy of the group
//    (loops the compiler vectorizes), and conditions over slots are 32-bit slot masks, so
//    and/or/not are bitwise and `exists` is `(mask & present) != 0`;
//  * rules are indexed by action and grouped by their leading conjunct (a guard such as "a
//    vehicle in the same lane"): a failing guard skips its whole group; an action is skipped
//    once forbidden;
//  * each comparison a < b is tested as fl(a) - fl(b) < eps (or < -eps under `not`), where
//    eps is a static forward-error bound from the schema's ranges, so the compiled shield never
//    forbids less than the exact semantics (it may forbid more within eps of a boundary).
//    That guarantee needs features inside their schema ranges: the evaluator checks every
//    observation and refuses one with a feature outside (or not finite), see BadFeature;
//  * rules whose sub-expressions relate two slot variables (nested quantifiers over pairs) run
//    on a slower tree-walking path with the same margins.
// Compile with -ffp-contract=off (the project does): the margins assume no fused multiply-add.
#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "rulebase/expr.h"
#include "rulebase/schema.h"

namespace rbs::rulebase {

class CompiledShield {
 public:
  // Compiles `rules` (checked against `schema`). Chained rules (forbidden/allowed, strata.h)
  // mean what they mean within `rules`: the set is flattened first. Throws
  // std::invalid_argument naming the rule when a condition exceeds kMaxExprDepth or
  // kMaxExprNodes (expr.h), e.g. one built by hand, or when the rules chain in a cycle.
  static std::shared_ptr<const CompiledShield> Compile(const Schema& schema,
                                                       std::vector<Rule> rules);

  const Schema& schema() const { return schema_; }
  const std::vector<Rule>& rules() const { return rules_; }
  int node_count() const { return static_cast<int>(nodes_.size()); }
  // Rules evaluated by the slow (pairwise) path.
  int slow_rule_count() const;
  // Largest comparison margin used (for reports; about 1e-12 for highway rules).
  double max_margin() const { return max_margin_; }

  struct Node {
    Op op = Op::kConst;
    int scope = -1;             // -1 global, else the row whose slot variable it depends on
    bool condition = false;     // mask node (conditions) or value node (numbers)
    bool relax = true;          // comparisons: true over-approximates, false under-approximates
    std::vector<int> args;
    double constant = 0.0;      // kConst
    int load = -1;              // kFeature/kSlotField/...: index into the loaded buffer
    int exponent = 0;           // kPow
    double eps = 0.0;           // comparisons: margin
    int value_base = -1;        // number nodes: first index of its values in the scratch
    int width = 1;              // 1 (global) or the row's slot count
    int cost = 1;               // rough count of nodes below (for ordering rules)
  };

 private:
  friend class ShieldEvaluator;
  friend class ShieldCompiler;
  CompiledShield() = default;

  // The evaluator's compact copy of a node (the graph above is for compilation and reports).
 public:
  struct Hot {
    Op op = Op::kConst;
    bool relax = true;
    std::int16_t width = 1;
    int scope = -1;
    int load = -1;
    int value_base = -1;
    int arg_begin = 0;          // into hot_args_
    int arg_count = 0;
    int exponent = 0;
    double eps = 0.0;
    double constant = 0.0;
  };

 private:
  struct CompiledRule {
    int root = -1;              // fast path: the condition node
    const Expr* slow = nullptr; // slow path: evaluate this tree (rules_[i].when)
    int cost = 0;
    // A necessary condition: the first conjunct of the condition (global: its mask must be
    // non-zero) or of an `exists` body (over `guard_row`: it must hold on a present slot).
    int guard = -1;
    int guard_row = -1;
  };
  // Rules of one action that share a guard: when the guard fails, all of them are skipped.
  struct Group {
    int guard = -1;
    int guard_row = -1;
    std::vector<int> rules;     // cheapest first
  };

  Schema schema_;
  std::vector<Rule> rules_;
  std::vector<Rule> flat_;  // rules_ flattened (strata.h): what is compiled and slow-evaluated
  std::vector<Node> nodes_;
  std::vector<Hot> hot_;
  std::vector<int> hot_args_;
  std::vector<CompiledRule> compiled_;
  std::vector<std::vector<int>> by_action_;  // rule indices per action, cheapest first
  std::vector<std::vector<Group>> groups_;   // per action: rules grouped by guard
  std::vector<int> load_from_;               // loaded buffer index -> observation index
  std::vector<int> present_load_;            // per row: load index of slot 0's `present`, or -1
  std::vector<int> row_slots_;               // per row
  std::vector<double> lo_, hi_;              // per flat feature: the schema's domain
  int value_count_ = 0;                      // doubles of scratch (loaded + node values)
  double max_margin_ = 0.0;
  // Slow path: margins of comparison nodes in rules_ trees, keyed by node address.
  std::vector<std::pair<const Expr*, double>> slow_eps_;
};

// A feature of an observation outside the schema's domain: not finite, or outside its range
// [lo, hi] (Schema::flat()). The compiled margins are sound only inside the domain, and a NaN
// makes every comparison false, so a shield that evaluated such an observation could allow an
// unsafe action. The evaluator refuses it instead: it answers AllForbidden(), fires no rule and
// reports the first such feature (lowest flat index). Every action forbidden is the case "no
// action allowed" for which the caller already has a fallback (rl: ShieldFallback), so a
// refused observation always ends in the fallback action.
//
// An evaluator that checks invariants too (ShieldEvaluator::set_check_invariants) also refuses
// an observation whose features are all in range but which breaks one of the schema's domain
// invariants (schema.h): the verifier assumed them, so its proofs say nothing there.
struct BadFeature {
  int feature = -1;    // flat index into the observation; -1: no feature is out of range
  double value = 0.0;  // the offending value
  std::string invariant;  // the broken invariant (invariants.h's line); "" when none
  bool valid() const { return feature < 0 && invariant.empty(); }
  // "feature 'vehicles.2.x' is nan, outside its range [-200, 200]", "domain invariant broken:
  // vehicles.3: cos_h^2 + sin_h^2 = 0.25, not 1 within 1e-06"; "" when valid().
  std::string Describe(const Schema& schema) const;
};

// A refused row of a batch (ShieldEvaluator::ForbiddenBatch).
struct BadRow {
  int row = 0;
  BadFeature feature;
};

// The result of one evaluation with details.
struct ShieldResult {
  std::uint32_t forbidden = 0;     // bit a: action a forbidden
  std::vector<int> fired;          // indices into CompiledShield::rules() of the rules that fired
  BadFeature bad_input;            // set when the observation was refused (forbidden is then
                                   // AllForbidden() and fired is empty)
};

// The mask with every action of `schema` forbidden: the answer to a refused observation.
std::uint32_t AllForbidden(const Schema& schema);

// Evaluates a compiled shield; holds per-thread scratch. Not thread-safe: use one per thread.
//
// Every evaluation first checks the observation against the schema's domain (see BadFeature):
// a refused observation gets AllForbidden(), no rule fires, and the refusal is reported through
// the result (ShieldResult::bad_input, ForbiddenBatch's `bad`) and counted (refused(),
// last_refused()), so a caller that only sees masks can still count such steps.
class ShieldEvaluator {
 public:
  explicit ShieldEvaluator(std::shared_ptr<const CompiledShield> shield);

  // The forbidden-action mask (early exit per action). obs.size() == schema().size() (else
  // std::invalid_argument). AllForbidden() for a refused observation.
  std::uint32_t Forbidden(std::span<const double> obs);

  // Mask plus the rules that fired. all_rules false: for each forbidden action, the first rule
  // (in evaluation order) that fired, deduplicated (what firing counts use); true: every rule
  // that fires, ascending. A refused observation: AllForbidden(), no rule, bad_input set.
  ShieldResult Evaluate(std::span<const double> obs, bool all_rules);
  // The same into `out` (cleared first), reusing its storage: no allocation per call.
  void Evaluate(std::span<const double> obs, bool all_rules, ShieldResult* out);

  // Masks for `count` observations stored contiguously (count * schema().size() doubles).
  // Refused rows get AllForbidden(); when `bad` is given it receives them in row order
  // (cleared first).
  void ForbiddenBatch(std::span<const double> obs, int count, std::span<std::uint32_t> out,
                      std::vector<BadRow>* bad = nullptr);

  // Observations refused since this evaluator was constructed (Reset keeps the count), and the
  // most recent refusal (valid() when there was none).
  std::int64_t refused() const { return refused_; }
  const BadFeature& last_refused() const { return last_refused_; }

  // Also refuse observations that break a domain invariant of the schema (off by default: the
  // compiled margins need only the ranges; the shields that face real observations, training's
  // loop::RuleShield and Python's rbs.Shield, turn it on). Costs one CheckInvariants per call.
  void set_check_invariants(bool on) { check_invariants_ = on; }
  bool check_invariants() const { return check_invariants_; }

  // Switches to another compiled set (between steps).
  void Reset(std::shared_ptr<const CompiledShield> shield);
  const std::shared_ptr<const CompiledShield>& shield() const { return shield_; }

 private:
  // Checks the observation's domain, then loads it; returns the first bad feature (counted).
  BadFeature Load(std::span<const double> obs);
  bool Fires(int rule);
  bool GuardHolds(int guard, int guard_row);
  std::uint32_t Mask(int node);
  const double* Values(int node);
  bool SlowCond(const Expr& e, bool relax);
  double SlowNum(const Expr& e);
  double SlowEps(const Expr* e) const;

  std::shared_ptr<const CompiledShield> shield_;
  const CompiledShield* s_ = nullptr;
  std::vector<double> values_;
  std::vector<std::uint32_t> masks_;
  std::vector<std::uint32_t> stamp_;
  std::vector<std::uint32_t> present_;
  std::vector<int> slot_;  // slow path: variable -> slot
  std::span<const double> obs_;
  std::uint32_t epoch_ = 0;
  std::uint32_t all_forbidden_ = 0;
  std::int64_t refused_ = 0;
  bool check_invariants_ = false;
  BadFeature last_refused_;
};

// Holds the current compiled set for many agents: Publish() swaps atomically; each agent's
// evaluator picks the new set up between steps with Refresh(). Thread-safe.
class ShieldHolder {
 public:
  explicit ShieldHolder(std::shared_ptr<const CompiledShield> initial);

  void Publish(std::shared_ptr<const CompiledShield> next);
  std::shared_ptr<const CompiledShield> Current() const;
  // Increases by one on every Publish().
  std::uint64_t generation() const { return generation_.load(std::memory_order_acquire); }

  // Points `eval` at the current set if it changed since `*seen_generation`; returns true when
  // it switched. Cheap when nothing changed (one atomic load).
  bool Refresh(ShieldEvaluator* eval, std::uint64_t* seen_generation) const;

 private:
  std::atomic<std::shared_ptr<const CompiledShield>> current_;
  std::atomic<std::uint64_t> generation_{0};
};

}  // namespace rbs::rulebase
