#include "audit/transitions.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "rulebase/invariants.h"
#include "rulebase/strata.h"
#include "solver/search.h"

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

void WilsonInterval(std::int64_t k, std::int64_t n, double* lo, double* hi) {
  if (n <= 0) {
    *lo = *hi = 0.0;
    return;
  }
  const double z = 1.959963984540054, z2 = z * z;
  const double nn = static_cast<double>(n), p = static_cast<double>(k) / nn;
  const double centre = (p + z2 / (2 * nn)) / (1 + z2 / nn);
  const double half = z * std::sqrt(p * (1 - p) / nn + z2 / (4 * nn * nn)) / (1 + z2 / nn);
  *lo = std::max(0.0, centre - half);
  *hi = std::min(1.0, centre + half);
}

FalsePositiveResult ScanFalsePositives(const rulebase::Schema& schema, const rulebase::Rule& rule,
                                       const TransitionLog& log, int max_examples,
                                       const FalsePositivePolicy& policy) {
  const auto t0 = std::chrono::steady_clock::now();
  FalsePositiveResult out;
  out.skipped = false;
  out.policy = policy;
  if (rule.tests != 0) {
    throw std::invalid_argument("ScanFalsePositives: rule '" + rule.name +
                                "' is chained; flatten it against its base first (strata.h)");
  }
  std::uint32_t rule_mask = 0;
  for (int a : rule.actions) rule_mask |= 1u << a;
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(schema, {rule}));
  const size_t width = static_cast<size_t>(schema.size());
  log.ForEachBatch([&](const TransitionBatch& b) {
    for (int i = 0; i < b.count; ++i) {
      const int action = b.actions[i];
      ++out.logged;
      const auto obs = b.observations.subspan(i * width, width);
      const bool own = action >= 0 && action < 32 && (rule_mask & (1u << action));
      if (own) ++out.checked;
      if (eval.Forbidden(obs) == 0) continue;
      if (!own) {
        ++out.fires_on;  // the compiled answer: exact up to its rounding margins
        continue;
      }
      if (!rulebase::EvaluateExact(rule, schema, obs)) {
        ++out.unconfirmed;  // within the compiled margin of a boundary
        continue;
      }
      ++out.fires_on;
      ++out.forbidden;
      FalsePositiveExample e{b.ref ? b.ref(i) : TransitionRef{}, action,
                             std::vector<double>(obs.begin(), obs.end()),
                             solver::Robustness(schema, rule, obs)};
      // Keep the deepest `max_examples`, deepest first.
      auto at = std::find_if(out.examples.begin(), out.examples.end(),
                             [&](const FalsePositiveExample& x) { return x.depth < e.depth; });
      if (static_cast<int>(at - out.examples.begin()) < max_examples) {
        out.examples.insert(at, std::move(e));
        if (static_cast<int>(out.examples.size()) > max_examples) out.examples.pop_back();
      }
    }
  });
  out.rate = out.checked > 0 ? static_cast<double>(out.forbidden) / out.checked : 0.0;
  WilsonInterval(out.forbidden, out.checked, &out.rate_lo, &out.rate_hi);
  out.exceeds = out.checked >= policy.min_sample && out.rate > policy.max_rate;
  out.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

namespace {

// Inside the solver's domain: every feature within its range, bools 0 or 1, the schema's
// invariants holding (the verifier reasons about exactly these states).
bool InDomain(const rulebase::Schema& schema, std::span<const double> obs) {
  return !rulebase::CheckObservation(schema, obs);
}

// A state where `rules` forbid every action, and `must_fire` (when given) fires.
// `given`: the rules as stored (chained ones unflattened); `must_fire_last`: the last of them
// is the new rule, which must fire.
std::optional<solver::DeadlockResult> ObservedDeadlock(const rulebase::Schema& schema,
                                                       const std::vector<rulebase::Rule>& given,
                                                       bool must_fire_last,
                                                       const TransitionLog* log,
                                                       std::span<const double> incident,
                                                       int want = 1, int* count = nullptr) {
  const auto t0 = std::chrono::steady_clock::now();
  int seen = 0;  // observed deadlock states, up to `want`
  const int actions = schema.action_count();
  const std::uint32_t all = actions >= 32 ? ~0u : (1u << actions) - 1u;
  if (given.empty()) return std::nullopt;
  // Exact evaluation one rule at a time needs the flattened forms (strata.h).
  const std::vector<rulebase::Rule> rules = rulebase::FlattenRules(given);
  const rulebase::Rule* must_fire = must_fire_last ? &rules.back() : nullptr;
  rulebase::ShieldEvaluator with_rule(rulebase::CompiledShield::Compile(schema, rules));
  std::optional<rulebase::ShieldEvaluator> only_rule, base_only;
  if (must_fire != nullptr) {
    only_rule.emplace(rulebase::CompiledShield::Compile(schema, {*must_fire}));
    // A new deadlock only: the base without the rule left some action allowed there (the
    // compiled base never forbids less than the exact semantics, so "not all" is exact).
    std::vector<rulebase::Rule> base(given.begin(), given.end() - 1);
    if (!base.empty()) base_only.emplace(rulebase::CompiledShield::Compile(schema, base));
  }
  const size_t width = static_cast<size_t>(schema.size());
  std::optional<solver::DeadlockResult> found;
  std::string where;
  // Compiled evaluation never forbids less than the exact semantics: a candidate is confirmed
  // exactly, action by action.
  auto consider = [&](std::span<const double> obs) {
    if (seen >= want || obs.size() != width) return false;
    // The new rule alone first: it fires on few states, the whole base is costlier.
    if (must_fire != nullptr && only_rule->Forbidden(obs) == 0) return false;
    if ((with_rule.Forbidden(obs) & all) != all) return false;
    if (base_only && (base_only->Forbidden(obs) & all) == all) return false;
    if (!InDomain(schema, obs)) return false;
    if (must_fire != nullptr && !rulebase::EvaluateExact(*must_fire, schema, obs)) return false;
    solver::DeadlockWitness w;
    w.observation.assign(obs.begin(), obs.end());
    w.fired.resize(static_cast<size_t>(actions));
    for (int a = 0; a < actions; ++a) {
      for (const rulebase::Rule* r = &rules.back(); w.fired[a].empty(); --r) {
        if (std::find(r->actions.begin(), r->actions.end(), a) != r->actions.end() &&
            rulebase::EvaluateExact(*r, schema, obs)) {
          w.fired[a] = r->name;
        }
        if (r == &rules.front()) break;
      }
      if (w.fired[a].empty()) return false;  // within a compiled margin only
    }
    ++seen;
    if (found) return false;  // counted; the first one is the witness
    w.exact = true;
    found.emplace();
    found->check.result = solver::Result::kFail;
    found->witness = std::move(w);
    return true;
  };
  if (consider(incident)) where = "the incident's observation";
  if (seen < want && log != nullptr) {
    log->ForEachBatch([&](const TransitionBatch& b) {
      for (int i = 0; i < b.count && seen < want; ++i) {
        if (consider(b.observations.subspan(i * width, width))) {
          const TransitionRef ref = b.ref ? b.ref(i) : TransitionRef{};
          where = "a logged state";
          if (!ref.run.empty()) {
            where += " (run " + ref.run + ", episode " + std::to_string(ref.episode) + ", step " +
                     std::to_string(ref.step) + (ref.task.empty() ? "" : ", task " + ref.task) +
                     ")";
          }
        }
      }
    });
  }
  if (count != nullptr) *count = seen;
  if (!found) return std::nullopt;
  found->check.method = "observed";
  found->check.reason = (must_fire != nullptr ? "it creates a state where every action is "
                                                "forbidden: "
                                              : "there is a state where every action is "
                                                "forbidden: ") +
                        where;
  found->check.ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return found;
}

// Rules (flagged in `open`) that are the only one of `rules` forbidding one of their actions in
// an observed state; their names, sorted.
std::vector<std::string> SoleForbidders(const rulebase::Schema& schema,
                                        const std::vector<rulebase::Rule>& given,
                                        std::vector<char> open, const TransitionLog* log,
                                        std::span<const double> incident) {
  std::vector<std::string> out;
  int remaining = static_cast<int>(std::count(open.begin(), open.end(), 1));
  if (remaining == 0) return out;
  const std::vector<rulebase::Rule> rules = rulebase::FlattenRules(given);
  std::vector<std::uint32_t> masks(rules.size(), 0);
  for (size_t i = 0; i < rules.size(); ++i) {
    for (int a : rules[i].actions) masks[i] |= 1u << a;
  }
  rulebase::ShieldEvaluator eval(rulebase::CompiledShield::Compile(schema, rules));
  rulebase::ShieldResult fired;
  const size_t width = static_cast<size_t>(schema.size());
  auto consider = [&](std::span<const double> obs) {
    if (obs.size() != width) return;
    // Compiled evaluation fires at least wherever the exact semantics does: a rule that is the
    // only one fired for an action is exactly the only one there, once it is confirmed to fire.
    eval.Evaluate(obs, true, &fired);
    std::uint32_t once = 0, twice = 0;
    for (int i : fired.fired) {
      twice |= once & masks[i];
      once |= masks[i];
    }
    const std::uint32_t sole = once & ~twice;
    if (sole == 0) return;
    bool in_ranges = false, checked = false;
    for (int i : fired.fired) {
      if (!open[i] || (masks[i] & sole) == 0) continue;
      if (!checked) in_ranges = InDomain(schema, obs), checked = true;
      if (!in_ranges || !rulebase::EvaluateExact(rules[i], schema, obs)) continue;
      open[i] = 0;
      --remaining;
      out.push_back(rules[i].name);
    }
  };
  consider(incident);
  if (log != nullptr && remaining > 0) {
    log->ForEachBatch([&](const TransitionBatch& b) {
      for (int i = 0; i < b.count && remaining > 0; ++i) {
        consider(b.observations.subspan(i * width, width));
      }
    });
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

std::optional<solver::DeadlockResult> FindObservedDeadlock(
    const rulebase::Schema& schema, const std::vector<rulebase::Rule>& base,
    const rulebase::Rule& rule, const TransitionLog* log, std::span<const double> incident,
    int want, int* count) {
  std::vector<rulebase::Rule> rules = base;
  rules.push_back(rule);
  return ObservedDeadlock(schema, rules, true, log, incident, std::max(want, 1), count);
}

std::optional<solver::DeadlockResult> FindObservedBaseDeadlock(
    const rulebase::Schema& schema, const std::vector<rulebase::Rule>& rules,
    const TransitionLog* log) {
  return ObservedDeadlock(schema, rules, false, log, {});
}

std::vector<std::string> FindNeededInBase(const rulebase::Schema& schema,
                                          const std::vector<rulebase::Rule>& rules,
                                          const TransitionLog* log) {
  return SoleForbidders(schema, rules, std::vector<char>(rules.size(), 1), log, {});
}

std::vector<std::string> FindStillNeeded(const rulebase::Schema& schema,
                                         const std::vector<rulebase::Rule>& base,
                                         const rulebase::Rule& rule, const TransitionLog* log,
                                         std::span<const double> incident) {
  std::uint32_t rule_mask = 0;
  for (int a : rule.actions) rule_mask |= 1u << a;
  std::vector<rulebase::Rule> rules = base;
  rules.push_back(rule);
  std::vector<char> open(rules.size(), 0);  // base rules sharing an action with `rule`
  for (size_t i = 0; i < base.size(); ++i) {
    for (int a : base[i].actions) open[i] |= (rule_mask >> a & 1u) ? 1 : 0;
  }
  return SoleForbidders(schema, rules, std::move(open), log, incident);
}

}  // namespace rbs::audit
