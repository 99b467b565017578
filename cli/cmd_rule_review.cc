// The review step of `rbs rule check|add` (see cmd_rule_common.h).
#include "cli/cmd_rule_common.h"
#include "json/json.h"
#include "rulebase/rules.h"

namespace rbs::cli {

namespace {
// Checks of rules.md section 4 that this build does not run yet (reported as skipped).
const char* const kSolverChecks[] = {"vacuous", "tautology", "incident", "redundant",
                                     "subsumes", "deadlock", "false_positives"};
}  // namespace

std::vector<RuleReview> ReviewRules(const rulebase::Schema& schema,
                                    const std::vector<rulebase::RuleRecord>& active,
                                    const std::vector<rulebase::Rule>& candidates) {
  std::vector<RuleReview> out;
  std::vector<std::string> accepted_keys;
  for (const rulebase::Rule& rule : candidates) {
    RuleReview r;
    r.rule = rule;
    const std::string key = rulebase::RuleKey(rule, schema);
    std::string fail;
    for (const rulebase::RuleRecord& a : active) {
      if (a.name == rule.name) {
        fail = "name '" + rule.name + "' is already active (retire it first to replace it)";
      } else if (a.key == key) {
        fail = "duplicates the active rule '" + a.name + "' (same actions and condition)";
      }
      if (!fail.empty()) break;
    }
    for (std::size_t k = 0; fail.empty() && k < out.size(); ++k) {
      if (rulebase::RuleKey(out[k].rule, schema) == key) {
        fail = "duplicates rule '" + out[k].rule.name + "' earlier in the file";
      }
    }
    rulebase::CheckRecord dup;
    dup.kind = "duplicate";
    dup.result = fail.empty() ? "pass" : "fail";
    dup.evidence_json = fail.empty() ? "{}" : "{\"reason\": " + json::Quote(fail) + "}";
    r.checks.push_back(dup);
    if (!fail.empty()) {
      r.verdict = "reject";
      r.reasons.push_back("duplicate: " + fail);
    }
    out.push_back(std::move(r));
  }
  return out;
}

std::string ReviewText(const std::vector<RuleReview>& reviews, const rulebase::Schema& schema) {
  std::string out;
  for (const RuleReview& r : reviews) {
    out += r.verdict + "  " + r.rule.name + "  (forbid " + ActionNames(r.rule, schema) + ")\n";
    for (const std::string& why : r.reasons) out += "    " + why + "\n";
  }
  return out;
}

std::string ReviewJson(const std::vector<RuleReview>& reviews, const rulebase::Schema& schema) {
  using json::Json;
  Json rules = Json::array();
  for (const RuleReview& r : reviews) {
    Json actions = Json::array();
    for (int a : r.rule.actions) actions.push_back(schema.actions().at(static_cast<std::size_t>(a)));
    Json checks = Json::object();
    for (const rulebase::CheckRecord& c : r.checks) {
      Json check = {{"result", c.result}};
      if (auto ev = json::Parse(c.evidence_json, nullptr); ev && ev->is_object()) {
        for (const auto& [k, v] : ev->items()) check[k] = v;
      }
      checks[c.kind] = std::move(check);
    }
    for (const char* kind : kSolverChecks) {
      if (checks.contains(kind)) continue;
      checks[kind] = {{"result", "skipped"}, {"reason", "not run by this build"}};
    }
    rules.push_back({{"name", r.rule.name}, {"actions", std::move(actions)},
                     {"verdict", r.verdict}, {"reasons", r.reasons},
                     {"checks", std::move(checks)}});
  }
  return json::Dump(Json{{"rules", std::move(rules)}}) + "\n";
}

}  // namespace rbs::cli
