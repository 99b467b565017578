// The real workload of the verifier (issue 15): the expert library examples/rules/highway.rules
// submitted rule by rule into a growing base, the way a training run submits them (and in a
// shuffled order), through the supervised worker, with the full submission report per rule
// (audit::CheckSubmission: duplicate ... false positives) and every rule committed afterwards
// (as `rbs rule add --force` does). Prints each check's answer, time and how it was found.
#include "bench/solver_library.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <random>

#include "audit/report.h"
#include "audit/store_bridge.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"
#include "rulebase/store.h"
#include "solver/supervised.h"

namespace rbs::bench {
namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct Tally {
  std::vector<double> report_ms;
  int checks = 0, unknown = 0;
  std::map<std::string, int> by_method;
};

void PrintCheck(const char* name, const solver::CheckResult& c, Tally* t) {
  if (c.result == solver::Result::kSkipped) {
    std::printf(" %s=skipped", name);
    return;
  }
  ++t->checks;
  if (c.result == solver::Result::kUnknown) ++t->unknown;
  ++t->by_method[c.method.empty() ? "-" : c.method];
  std::printf(" %s=%s/%.1fms/%s", name, solver::ResultName(c.result), c.ms,
              c.method.empty() ? "-" : c.method.c_str());
}

// Orders the library's rules: "file", "shuffle" (with `seed`) or a comma-separated name list
// (rules not named follow in file order).
std::vector<rulebase::Rule> Ordered(std::vector<rulebase::Rule> rules, const std::string& order,
                                    std::uint64_t seed) {
  if (order == "file") return rules;
  if (order == "shuffle") {
    std::mt19937_64 rng(seed);
    for (std::size_t i = rules.size(); i > 1; --i) std::swap(rules[i - 1], rules[rng() % i]);
    return rules;
  }
  std::vector<rulebase::Rule> out;
  for (std::size_t p = 0; p < order.size();) {
    const std::size_t q = std::min(order.find(',', p), order.size());
    const std::string name = order.substr(p, q - p);
    const auto it = std::find_if(rules.begin(), rules.end(),
                                 [&](const rulebase::Rule& r) { return r.name == name; });
    if (it != rules.end()) {
      out.push_back(*it);
      rules.erase(it);
    }
    p = q + 1;
  }
  out.insert(out.end(), rules.begin(), rules.end());
  return out;
}

}  // namespace

int ReplayLibrary(const LibraryReplayOptions& o) {
  std::string error;
  const auto schema = rulebase::LoadSchemaFile(o.schema_path, &error);
  if (!schema) {
    std::fprintf(stderr, "error: %s\n", error.c_str());
    return 2;
  }
  const auto text = rulebase::ReadTextFile(o.library_path, &error);
  if (!text) {
    std::fprintf(stderr, "error: %s\n", error.c_str());
    return 2;
  }
  auto parsed = rulebase::ParseRules(*text, o.library_path, *schema);
  if (!parsed.ok()) {
    std::fprintf(stderr, "error: %s\n", parsed.ErrorText().c_str());
    return 2;
  }
  std::unique_ptr<rulebase::Store> store;
  std::optional<audit::StoreTransitionLog> log;
  audit::SubmissionOptions options;
  options.chain = false;
  if (!o.db_path.empty()) {
    rulebase::StoreOptions so;
    so.read_only = true;
    store = rulebase::Store::Open(o.db_path, *schema, so);
    log.emplace(*store);
    options.log = &*log;
  }
  const std::vector<rulebase::Rule> rules = Ordered(parsed.rules, o.order, o.shuffle_seed);
  std::printf("library replay: %zu rules of %s, order %s, logged transitions: %lld%s\n",
              rules.size(), o.library_path.c_str(), o.order.c_str(),
              static_cast<long long>(log ? log->size() : 0),
              o.db_path.empty() ? " (no log)" : (" from " + o.db_path).c_str());
  solver::VerifierOptions vo;
  vo.search_first = o.search_first;
  solver::SupervisorOptions sup;
  sup.watchdog_ms = o.watchdog_ms;
  solver::SupervisedVerifier checker(*schema, vo, sup);
  std::vector<rulebase::Rule> active;
  Tally t;
  int forced = 0;
  for (std::size_t i = 0; i < rules.size(); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    audit::SubmissionReport rep =
        audit::CheckSubmission(*schema, checker, active, {rules[i]}, options);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    t.report_ms.push_back(ms);
    const audit::RuleReport& rr = rep.rules.at(0);
    std::printf("%2zu %-28s %8.1f ms %-6s", i + 1, rules[i].name.c_str(), ms,
                audit::VerdictName(rr.verdict));
    PrintCheck("vacuous", rr.vacuous, &t);
    PrintCheck("tautology", rr.tautology, &t);
    PrintCheck("redundant", rr.redundant, &t);
    PrintCheck("subsumes", rr.subsumes, &t);
    PrintCheck("deadlock", rr.deadlock.check, &t);
    if (rr.deadlock.existing) std::printf(" (deadlock existed before)");
    if (!rr.false_positives.skipped) {
      std::printf(" fp=%lld/%lld/%.1fms", static_cast<long long>(rr.false_positives.forbidden),
                  static_cast<long long>(rr.false_positives.checked), rr.false_positives.ms);
    }
    std::printf("\n");
    std::fflush(stdout);
    if (rr.verdict != audit::Verdict::kAccept) ++forced;
    checker.AddRule(rules[i]);  // committed as `rule add --force` would
    active.push_back(rules[i]);
  }
  const double worst = *std::max_element(t.report_ms.begin(), t.report_ms.end());
  std::printf(
      "summary (order %s): report median %.1f ms, max %.1f ms; %d checks, %d unknown; "
      "%d of %zu rules not accepted (forced)\n",
      o.order.c_str(), Median(t.report_ms), worst, t.checks, t.unknown, forced, rules.size());
  std::printf("answered by:");
  for (const auto& [m, n] : t.by_method) std::printf(" %s %d", m.c_str(), n);
  std::printf("\n");
  const solver::DeadlockResult base = checker.BaseDeadlock();
  std::printf("whole library, base deadlock: %s (%.1f ms, %s)%s\n",
              solver::ResultName(base.check.result), base.check.ms, base.check.method.c_str(),
              base.witness && base.witness->exact ? ", witness confirmed exactly" : "");
  return 0;
}

}  // namespace rbs::bench
