#include "audit/base_audit.h"

#include <algorithm>
#include <map>
#include <set>

#include "audit/mistake_class.h"
#include "rulebase/strata.h"

namespace rbs::audit {

namespace {

std::vector<ClassSummary> Classes(const std::vector<IncidentSummary>& incidents) {
  std::map<std::string, ClassSummary> by;
  for (const auto& i : incidents) {
    const std::string key = i.explained ? i.mistake_class : std::string();
    ClassSummary& c = by[key];
    c.mistake_class = key;
    ++c.incidents;
    for (const auto& r : i.rules) c.rules.push_back(r);
  }
  std::vector<ClassSummary> out;
  auto take = [&](const std::string& key) {
    auto it = by.find(key);
    if (it == by.end()) return;
    std::set<std::string> unique(it->second.rules.begin(), it->second.rules.end());
    it->second.rules.assign(unique.begin(), unique.end());
    out.push_back(std::move(it->second));
    by.erase(it);
  };
  for (const auto& c : MistakeClasses()) take(std::string(c.name));
  std::vector<std::string> rest;
  for (const auto& [k, v] : by) {
    if (!k.empty()) rest.push_back(k);
  }
  for (const auto& k : rest) take(k);
  take("");
  return out;
}

}  // namespace

BaseAudit AuditBase(const rulebase::Schema& schema, solver::Checker& checker,
                    const AuditInput& input) {
  BaseAudit audit;
  audit.limits = checker.limits();
  checker.SetBase(input.active);
  std::map<std::string, RuleMeta> meta;
  for (const auto& m : input.meta) meta[m.name] = m;
  // Logged states settle part of it: rules shown needed are not redundant, and a state with
  // every action forbidden is the deadlock witness. The solver decides the rest.
  const std::vector<std::string> needed =
      input.log ? FindNeededInBase(schema, input.active, input.log) : std::vector<std::string>{};
  for (const auto& r : input.active) {
    RuleAudit ra;
    ra.rule = r;
    const auto it = meta.find(r.name);
    ra.meta = it != meta.end() ? it->second : RuleMeta{r.name, "", std::nullopt, "", 0, false};
    if (input.log) {
      ra.false_positives =
          ScanFalsePositives(schema, rulebase::FlattenAgainst(r, input.active), *input.log);
    }
    if (std::binary_search(needed.begin(), needed.end(), r.name)) {
      ra.redundant.result = solver::Result::kPass;  // the only rule forbidding an action somewhere
    } else {
      ra.redundant = checker.RedundantInBase(r.name);
    }
    audit.rules.push_back(std::move(ra));
  }
  std::optional<solver::DeadlockResult> observed =
      input.log ? FindObservedBaseDeadlock(schema, input.active, input.log) : std::nullopt;
  audit.deadlock = observed ? std::move(*observed) : checker.BaseDeadlock();
  // Greedy retirement, newest first: each candidate must still be implied by what remains.
  std::vector<const RuleAudit*> candidates;
  for (const auto& ra : audit.rules) {
    if (ra.redundant.result == solver::Result::kFail) candidates.push_back(&ra);
  }
  // Newest first; among equal times, the one listed later first.
  std::reverse(candidates.begin(), candidates.end());
  std::stable_sort(
      candidates.begin(), candidates.end(),
      [](const RuleAudit* a, const RuleAudit* b) { return a->meta.added > b->meta.added; });
  for (const RuleAudit* ra : candidates) {
    if (checker.RedundantInBase(ra->rule.name).result != solver::Result::kFail) continue;
    audit.retirable.push_back(ra->rule.name);
    checker.RetireRule(ra->rule.name);
  }
  if (!audit.retirable.empty()) checker.SetBase(input.active);
  audit.classes = Classes(input.incidents);
  for (auto it = input.incidents.rbegin(); it != input.incidents.rend(); ++it) {
    if (!it->observation.empty()) audit.recent.push_back(*it);
  }
  std::vector<std::string> times;
  for (const auto& ra : audit.rules) times.push_back(ra.meta.added);
  std::sort(times.begin(), times.end());
  for (size_t i = 0; i < times.size(); ++i) {
    if (!audit.over_time.empty() && audit.over_time.back().first == times[i]) {
      audit.over_time.back().second = static_cast<int>(i + 1);
    } else {
      audit.over_time.emplace_back(times[i], static_cast<int>(i + 1));
    }
  }
  return audit;
}

}  // namespace rbs::audit
