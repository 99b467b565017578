#include "audit/transitions.h"

#include <algorithm>
#include <chrono>
#include <stdexcept>

#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"

namespace rbs::audit {

MemoryTransitionLog::MemoryTransitionLog(int observation_size, int batch_rows)
    : observation_size_(observation_size), batch_rows_(std::max(1, batch_rows)) {}

void MemoryTransitionLog::Add(std::span<const double> observation, int action, TransitionRef ref) {
  if (static_cast<int>(observation.size()) != observation_size_) {
    throw std::invalid_argument("transition has " + std::to_string(observation.size()) +
                                " features, the log " + std::to_string(observation_size_));
  }
  observations_.insert(observations_.end(), observation.begin(), observation.end());
  actions_.push_back(action);
  refs_.push_back(std::move(ref));
}

void MemoryTransitionLog::ForEachBatch(
    const std::function<void(const TransitionBatch&)>& visit) const {
  const int n = static_cast<int>(actions_.size());
  for (int begin = 0; begin < n; begin += batch_rows_) {
    const int count = std::min(batch_rows_, n - begin);
    TransitionBatch b;
    b.count = count;
    b.observations = std::span<const double>(observations_)
                         .subspan(static_cast<size_t>(begin) * observation_size_,
                                  static_cast<size_t>(count) * observation_size_);
    b.actions = std::span<const int>(actions_).subspan(begin, count);
    b.ref = [this, begin](int i) { return refs_.at(begin + i); };
    visit(b);
  }
}

FalsePositiveResult ScanFalsePositives(const rulebase::Schema& schema, const rulebase::Rule& rule,
                                       const TransitionLog& log, int max_examples) {
  const auto t0 = std::chrono::steady_clock::now();
  FalsePositiveResult out;
  out.skipped = false;
  std::uint32_t rule_mask = 0;
  for (int a : rule.actions) rule_mask |= 1u << a;
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(schema, {rule}));
  const size_t width = static_cast<size_t>(schema.size());
  log.ForEachBatch([&](const TransitionBatch& b) {
    for (int i = 0; i < b.count; ++i) {
      const int action = b.actions[i];
      if (action < 0 || action >= 32 || !(rule_mask & (1u << action))) continue;
      ++out.checked;
      const auto obs = b.observations.subspan(i * width, width);
      if (!(eval.Forbidden(obs) & (1u << action))) continue;
      if (!rulebase::EvaluateExact(rule, schema, obs)) {
        ++out.unconfirmed;  // within the compiled margin of a boundary, not really forbidden
        continue;
      }
      ++out.forbidden;
      if (static_cast<int>(out.examples.size()) < max_examples) {
        out.examples.push_back({b.ref ? b.ref(i) : TransitionRef{}, action,
                                std::vector<double>(obs.begin(), obs.end())});
      }
    }
  });
  out.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace rbs::audit
