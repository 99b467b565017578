// The review step of `rbs rule check|add` (see cmd_rule_common.h).
#include "cli/cmd_rule_common.h"
#include "rulebase/json.h"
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
    dup.evidence_json = fail.empty() ? "{}" : "{\"reason\": " + rulebase::JsonQuote(fail) + "}";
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
  using rulebase::Json;
  Json rules = Json::Array();
  for (const RuleReview& r : reviews) {
    Json o = Json::Object();
    o.Set("name", Json::String(r.rule.name));
    Json actions = Json::Array();
    for (int a : r.rule.actions) {
      actions.Push(Json::String(schema.actions().at(static_cast<std::size_t>(a))));
    }
    o.Set("actions", actions);
    o.Set("verdict", Json::String(r.verdict));
    Json reasons = Json::Array();
    for (const std::string& why : r.reasons) reasons.Push(Json::String(why));
    o.Set("reasons", reasons);
    Json checks = Json::Object();
    for (const rulebase::CheckRecord& c : r.checks) {
      Json check = Json::Object();
      check.Set("result", Json::String(c.result));
      std::string error;
      if (auto ev = rulebase::ParseJson(c.evidence_json, &error)) {
        for (const auto& [k, v] : ev->members()) check.Set(k, v);
      }
      checks.Set(c.kind, check);
    }
    for (const char* kind : kSolverChecks) {
      if (checks.Find(kind) != nullptr) continue;
      Json check = Json::Object();
      check.Set("result", Json::String("skipped"));
      check.Set("reason", Json::String("not run by this build"));
      checks.Set(kind, check);
    }
    o.Set("checks", checks);
    rules.Push(o);
  }
  Json doc = Json::Object();
  doc.Set("rules", rules);
  return doc.Dump() + "\n";
}

}  // namespace rbs::cli
