// Name and type checking of a parsed rule file against a schema; produces expr.h Rules.
// The expression checks are in checker_expr.cc.
#include "rulebase/checker_impl.h"
#include "rulebase/ranges.h"

namespace rbs::rulebase {

int EditDistance(const std::string& a, const std::string& b) {
  std::vector<int> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = static_cast<int>(j);
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = static_cast<int>(i);
    for (std::size_t j = 1; j <= b.size(); ++j) {
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] != b[j - 1])});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string RuleParseResult::ErrorText() const {
  std::string out;
  for (const Diagnostic& d : diagnostics) out += d.ToString() + "\n";
  return out;
}


namespace check_internal {

std::string Suggest(const std::string& name, const std::vector<std::string>& candidates) {
  std::string best;
  int best_d = 1 << 30;
  for (const std::string& c : candidates) {
    const int d = EditDistance(name, c);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  const int limit = std::max(1, static_cast<int>(std::min(name.size(), best.size())) / 3);
  if (best.empty() || best_d > std::min(limit, 3)) return "";
  return " (did you mean '" + best + "'?)";
}

std::string NotDefinedHint(const std::string& example) {
  return ": it is not a feature, a built-in or a def of this file; define it before its use ('" +
         example + "'), or read another file's consts and defs first with --prelude FILE "
         "(rbs rule check|add; docs/rules.md)";
}

std::string JoinNames(const std::vector<std::string>& v) {
  std::string out;
  for (std::size_t i = 0; i < v.size(); ++i) out += (i > 0 ? ", " : "") + v[i];
  return out;
}

Rule Checker::CheckRule(const SynRule& r) {
  Rule rule;
  rule.name = r.name;
  rule.doc = r.doc;
  rule.mistake_class = r.mistake_class;
  rule.severity = r.severity >= 0 ? r.severity : kDefaultSeverity;
  bool bad = false;
  for (const SynAction& a : r.actions) {
    const int idx = schema_.ActionIndex(a.name);
    if (idx < 0) {
      Error(a.loc, "unknown action '" + a.name + "'" + Suggest(a.name, schema_.actions()) +
                       " (actions: " + JoinNames(schema_.actions()) + ")");
      bad = true;
      continue;
    }
    if (std::find(rule.actions.begin(), rule.actions.end(), idx) != rule.actions.end()) {
      Error(a.loc, "action '" + a.name + "' is listed twice");
      bad = true;
    }
    rule.actions.push_back(idx);
  }
  next_var_ = 0;
  tested_ = 0;
  std::vector<Binding> env;
  rule.when = Want(*r.when, env, ExprType::kCondition, "'when'");
  if (bad) throw Failed{};
  // The compiled shield computes in doubles: a condition whose values overflow, or whose
  // comparisons rounding decides, would not be the rule the verifier proves (ranges.h).
  if (std::optional<RangeProblem> p = FindRangeProblem(schema_, *rule.when)) {
    Fail(r.when->loc, "rule '" + r.name + "': '" + p->expr + "' " + p->message);
  }
  rule.var_count = next_var_;
  rule.tests = tested_;
  std::sort(rule.actions.begin(), rule.actions.end());
  std::vector<std::string> names;
  for (int a : rule.actions) names.push_back(schema_.actions()[static_cast<std::size_t>(a)]);
  rule.canonical = PrintRuleStandalone(file_, r, names);
  return rule;
}


}  // namespace check_internal

RuleParseResult ParseRules(const std::string& text, const std::string& file_name,
                           const Schema& schema) {
  RuleParseResult result;
  SynFile file = ParseSyntax(text, file_name, &result.diagnostics);
  if (!result.diagnostics.empty()) return result;  // names in a broken file are not checked
  std::vector<Diagnostic> check_diags;
  std::vector<Rule> rules = check_internal::Checker(file, schema, &check_diags).Run();
  result.diagnostics.insert(result.diagnostics.end(), check_diags.begin(), check_diags.end());
  std::stable_sort(result.diagnostics.begin(), result.diagnostics.end(),
                   [](const Diagnostic& a, const Diagnostic& b) {
                     return a.loc.line != b.loc.line ? a.loc.line < b.loc.line
                                                     : a.loc.col < b.loc.col;
                   });
  if (result.diagnostics.empty()) result.rules = std::move(rules);
  return result;
}


}  // namespace rbs::rulebase
