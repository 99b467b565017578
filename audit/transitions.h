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
};

struct FalsePositiveResult {
  bool skipped = true;           // no log given
  std::int64_t checked = 0;      // logged transitions whose action the rule forbids
  std::int64_t forbidden = 0;    // of those, how many the rule forbids (exactly confirmed)
  std::int64_t unconfirmed = 0;  // compiled hits the exact evaluation did not confirm
  std::vector<FalsePositiveExample> examples;  // at most `max_examples`
  double ms = 0.0;
};

// Scans `log` for transitions `rule` would have blocked. Compiled evaluation first (it never
// forbids less than the exact semantics), each hit confirmed by the exact reference evaluator.
FalsePositiveResult ScanFalsePositives(const rulebase::Schema& schema, const rulebase::Rule& rule,
                                       const TransitionLog& log, int max_examples = 5);

// A concrete answer to the deadlock check before the solver is asked: an observed state (the
// incident's, then the logged ones) inside the schema's ranges where `rule` fires and `base`
// together with `rule` forbids every action, confirmed by the exact evaluator. Such a state is
// a witness of the same question the solver answers (solver::Checker::Deadlock), found in
// milliseconds instead of seconds. nullopt when none is found (the solver decides then).
std::optional<solver::DeadlockResult> FindObservedDeadlock(
    const rulebase::Schema& schema, const std::vector<rulebase::Rule>& base,
    const rulebase::Rule& rule, const TransitionLog* log, std::span<const double> incident);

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
