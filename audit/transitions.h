#pragma once
// Logged safe transitions as the false-positive check sees them (rules.md section 5), and the
// check itself: the compiled evaluator scans every transition whose action the rule forbids,
// and the exact reference evaluator confirms each hit.
//
// The store lives in rulebase/ and may change its layout; the audit reads transitions through
// the small TransitionLog interface (cli/ adapts the store; tests and benchmarks use
// MemoryTransitionLog).
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include <optional>

#include "rulebase/expr.h"
#include "rulebase/schema.h"
#include "solver/verifier.h"

namespace rbs::audit {

// Where a logged transition came from.
struct TransitionRef {
  std::string run;  // run id
  std::int64_t episode = 0;
  std::int64_t step = 0;
  std::string task;  // task name ("highway", "merge", ...)
};

// A contiguous batch: `count` observations of schema.size() doubles each, and their actions.
struct TransitionBatch {
  int count = 0;
  std::span<const double> observations;  // count * schema.size()
  std::span<const int> actions;          // count
  // Provenance of row i of this batch (called only for the few reported examples).
  std::function<TransitionRef(int)> ref;
};

class TransitionLog {
 public:
  virtual ~TransitionLog() = default;
  // Calls `visit` with consecutive batches that together hold every logged transition.
  virtual void ForEachBatch(const std::function<void(const TransitionBatch&)>& visit) const = 0;
  virtual std::int64_t size() const = 0;
};

// Transitions held in memory (row-major observations).
class MemoryTransitionLog final : public TransitionLog {
 public:
  explicit MemoryTransitionLog(int observation_size, int batch_rows = 4096);
  // Precondition: observation.size() == observation_size.
  void Add(std::span<const double> observation, int action, TransitionRef ref);
  void ForEachBatch(const std::function<void(const TransitionBatch&)>& visit) const override;
  std::int64_t size() const override { return static_cast<std::int64_t>(actions_.size()); }

 private:
  int observation_size_;
  int batch_rows_;
  std::vector<double> observations_;
  std::vector<int> actions_;
  std::vector<TransitionRef> refs_;
};

struct FalsePositiveExample {
  TransitionRef ref;
  int action = -1;  // schema action index
  std::vector<double> observation;
  double depth = 0.0;  // robustness of the condition there (solver::Robustness): how deep inside
};

// When the false positives send a rule to review: its rate among the logged safe transitions of
// its actions exceeds `max_rate`, on at least `min_sample` such transitions. A conservative
// but right rule (an RSS braking distance) forbids a few safe transitions; a rule that blocks a
// large share of what the agent did safely is suspect. Below `min_sample` the rate is reported
// but never decides.
struct FalsePositivePolicy {
  double max_rate = 0.05;
  std::int64_t min_sample = 30;
};

struct FalsePositiveResult {
  bool skipped = true;           // no log given
  std::int64_t logged = 0;       // logged transitions scanned (every action)
  std::int64_t fires_on = 0;     // of those, states where the rule's condition holds: how often
                                 // it would have intervened on the logged data (exact for the
                                 // rule's actions, the compiled answer for the others)
  std::int64_t checked = 0;      // logged transitions whose action the rule forbids
  std::int64_t forbidden = 0;    // of those, how many the rule forbids (exactly confirmed)
  std::int64_t unconfirmed = 0;  // compiled hits the exact evaluation did not confirm
  double rate = 0.0;             // forbidden / checked (0 when checked == 0)
  double rate_lo = 0.0;          // 95% Wilson score interval of the rate
  double rate_hi = 0.0;
  bool exceeds = false;          // the policy sends the rule to review
  FalsePositivePolicy policy;    // the policy it was judged by
  // The worst examples: the forbidden safe transitions deepest inside the rule, at most
  // `max_examples`, deepest first.
  std::vector<FalsePositiveExample> examples;
  double ms = 0.0;
};

// The 95% Wilson score interval of `k` successes in `n` trials ([0, 0] when n == 0).
void WilsonInterval(std::int64_t k, std::int64_t n, double* lo, double* hi);

// Scans `log` for transitions `rule` would have blocked. Compiled evaluation first (it never
// forbids less than the exact semantics), each hit confirmed by the exact reference evaluator.
FalsePositiveResult ScanFalsePositives(const rulebase::Schema& schema, const rulebase::Rule& rule,
                                       const TransitionLog& log, int max_examples = 5,
                                       const FalsePositivePolicy& policy = {});

// A concrete answer to the deadlock check before the solver is asked: an observed state (the
// incident's, then the logged ones) inside the schema's domain (ranges and invariants) where
// `rule` fires, `base` together with `rule` forbids every action and `base` alone did not (a
// new deadlock, as solver::Checker::Deadlock asks), confirmed by the exact evaluator. Such a state
// is a witness of the same question the solver answers (solver::Checker::Deadlock), found in
// milliseconds instead of seconds. nullopt when none is found (the solver decides then).
// `count`, when given, receives how many observed states show such a deadlock, counting on
// past the first up to `want`.
std::optional<solver::DeadlockResult> FindObservedDeadlock(
    const rulebase::Schema& schema, const std::vector<rulebase::Rule>& base,
    const rulebase::Rule& rule, const TransitionLog* log, std::span<const double> incident,
    int want = 1, int* count = nullptr);

// The same questions for a whole base (the audit): a state where `rules` forbid every action,
// and the rules that are the only one forbidding one of their actions somewhere (so not
// redundant), from the logged states.
std::optional<solver::DeadlockResult> FindObservedBaseDeadlock(
    const rulebase::Schema& schema, const std::vector<rulebase::Rule>& rules,
    const TransitionLog* log);
std::vector<std::string> FindNeededInBase(const rulebase::Schema& schema,
                                          const std::vector<rulebase::Rule>& rules,
                                          const TransitionLog* log);

// Active rules of `base` that share an action with `rule` and stay needed once `rule` is
// added, shown by an observed state (the incident's or a logged one, inside the schema's ranges)
// where the rule fires and is the only one, `rule` included, forbidding one of its actions. The
// subsumption check need not ask the solver about them (solver::Checker::Subsumes).
std::vector<std::string> FindStillNeeded(const rulebase::Schema& schema,
                                         const std::vector<rulebase::Rule>& base,
                                         const rulebase::Rule& rule, const TransitionLog* log,
                                         std::span<const double> incident);

}  // namespace rbs::audit
