#include "rulebase/strata.h"

#include <functional>
#include <map>
#include <stdexcept>

namespace rbs::rulebase {
namespace {

// Rules that forbid each action, by index.
std::vector<std::vector<int>> ForbiddersByAction(const std::vector<Rule>& rules) {
  std::vector<std::vector<int>> by(32);
  for (std::size_t i = 0; i < rules.size(); ++i) {
    for (int a : rules[i].actions) {
      if (a >= 0 && a < 32) by[static_cast<std::size_t>(a)].push_back(static_cast<int>(i));
    }
  }
  return by;
}

std::string ActionName(const Schema* schema, int a) {
  if (schema != nullptr && a >= 0 && a < static_cast<int>(schema->actions().size())) {
    return schema->actions()[static_cast<std::size_t>(a)];
  }
  return "action " + std::to_string(a);
}

// A copy of `e` with `forbidden(a)` replaced by `replace(a, &next_var)` and every bound
// variable renumbered by `var_offset`. Subtrees without either are shared.
class Substituter {
 public:
  using Replace = std::function<ExprPtr(int action, int* next_var)>;
  Substituter(Replace replace, int* next_var) : replace_(std::move(replace)), next_var_(next_var) {}

  ExprPtr Copy(const ExprPtr& e, int var_offset) {
    if (e->op == Op::kForbidden) return replace_(e->action, next_var_);
    const bool renumber = var_offset != 0 && e->var >= 0;
    std::vector<ExprPtr> args;
    bool changed = renumber;
    args.reserve(e->args.size());
    for (const ExprPtr& a : e->args) {
      args.push_back(Copy(a, var_offset));
      changed = changed || args.back() != a;
    }
    if (!changed) return e;
    auto out = std::make_shared<Expr>(*e);
    out->args = std::move(args);
    if (renumber) out->var += var_offset;
    return out;
  }

 private:
  Replace replace_;
  int* next_var_;
};

void CheckSize(const Rule& r) {
  const ExprSize size = MeasureExpr(*r.when);
  if (!size.within_limits()) {
    throw std::invalid_argument(
        "rule '" + r.name + "': its condition with the chained rules substituted for forbidden/"
        "allowed exceeds " + std::to_string(kMaxExprDepth) + " levels or " +
        std::to_string(kMaxExprNodes) + " nodes; chain through fewer or smaller rules");
  }
}

}  // namespace

std::uint32_t ActionMask(const Rule& rule) {
  std::uint32_t m = 0;
  for (int a : rule.actions) {
    if (a >= 0 && a < 32) m |= std::uint32_t{1} << a;
  }
  return m;
}

bool AnyTests(const std::vector<Rule>& rules, std::uint32_t actions) {
  for (const Rule& r : rules) {
    if ((r.tests & actions) != 0) return true;
  }
  return false;
}

std::vector<int> FindCycle(const std::vector<Rule>& rules) {
  const auto by = ForbiddersByAction(rules);
  // Iterative DFS colouring: 0 new, 1 on the stack, 2 done.
  std::vector<int> colour(rules.size(), 0);
  // Per rule, the rules it depends on, then a -1 sentinel (computed once, on first visit).
  std::vector<std::vector<int>> succ_cache(rules.size());
  for (std::size_t root = 0; root < rules.size(); ++root) {
    if (colour[root] != 0 || rules[root].tests == 0) continue;
    // Stack of (rule, next successor position) over its successor list.
    std::vector<std::pair<int, std::size_t>> stack;
    auto successors = [&](int r) -> const std::vector<int>& {
      auto& s = succ_cache[static_cast<std::size_t>(r)];
      if (s.empty()) {
        for (int a = 0; a < 32; ++a) {
          if ((rules[static_cast<std::size_t>(r)].tests >> a & 1u) == 0) continue;
          for (int d : by[static_cast<std::size_t>(a)]) s.push_back(d);
        }
        s.push_back(-1);
      }
      return s;
    };
    stack.emplace_back(static_cast<int>(root), 0);
    colour[root] = 1;
    while (!stack.empty()) {
      auto& [r, pos] = stack.back();
      const std::vector<int>& s = successors(r);
      if (s[pos] < 0) {
        colour[static_cast<std::size_t>(r)] = 2;
        stack.pop_back();
        continue;
      }
      const int next = s[pos++];
      if (colour[static_cast<std::size_t>(next)] == 1) {
        std::vector<int> cycle;
        std::size_t k = 0;
        while (stack[k].first != next) ++k;
        for (; k < stack.size(); ++k) cycle.push_back(stack[k].first);
        return cycle;
      }
      if (colour[static_cast<std::size_t>(next)] == 0) {
        colour[static_cast<std::size_t>(next)] = 1;
        stack.emplace_back(next, 0);
      }
    }
  }
  return {};
}

std::optional<Strata> Stratify(const std::vector<Rule>& rules, std::string* cycle,
                               const Schema* schema) {
  if (const std::vector<int> c = FindCycle(rules); !c.empty()) {
    if (cycle != nullptr) {
      std::string text;
      for (std::size_t i = 0; i < c.size(); ++i) {
        const Rule& r = rules[static_cast<std::size_t>(c[i])];
        const Rule& next = rules[static_cast<std::size_t>(c[(i + 1) % c.size()])];
        // The action through which r depends on next.
        int via = -1;
        for (int a : next.actions) {
          if (a < 32 && (r.tests >> a & 1u)) {
            via = a;
            break;
          }
        }
        text += r.name + " (tests " + ActionName(schema, via) + ") -> ";
      }
      *cycle = text + rules[static_cast<std::size_t>(c.front())].name;
    }
    return std::nullopt;
  }
  const auto by = ForbiddersByAction(rules);
  Strata st;
  st.stratum.assign(rules.size(), -1);
  // Longest-path layering over the acyclic dependency relation (memoized DFS, explicit stack).
  std::function<int(int)> level = [&](int r) -> int {
    int& s = st.stratum[static_cast<std::size_t>(r)];
    if (s >= 0) return s;
    int best = 0;
    for (int a = 0; a < 32; ++a) {
      if ((rules[static_cast<std::size_t>(r)].tests >> a & 1u) == 0) continue;
      for (int d : by[static_cast<std::size_t>(a)]) best = std::max(best, level(d) + 1);
    }
    return s = best;
  };
  for (std::size_t i = 0; i < rules.size(); ++i) level(static_cast<int>(i));
  for (std::size_t i = 0; i < rules.size(); ++i) {
    const auto k = static_cast<std::size_t>(st.stratum[i]);
    if (st.order.size() <= k) st.order.resize(k + 1);
    st.order[k].push_back(static_cast<int>(i));
  }
  return st;
}

std::vector<Rule> FlattenRules(const std::vector<Rule>& rules) {
  bool any = false;
  for (const Rule& r : rules) any = any || r.tests != 0;
  if (!any) return rules;
  std::string cycle;
  const std::optional<Strata> st = Stratify(rules, &cycle);
  if (!st) throw std::invalid_argument("rules depend on each other in a cycle: " + cycle);
  const auto by = ForbiddersByAction(rules);
  std::vector<Rule> flat = rules;
  // Lower strata first, so that a substituted rule is already flat.
  for (const std::vector<int>& layer : st->order) {
    for (int i : layer) {
      Rule& r = flat[static_cast<std::size_t>(i)];
      if (r.tests == 0) continue;
      int next_var = r.var_count;
      Substituter sub(
          [&](int action, int* nv) -> ExprPtr {
            std::vector<ExprPtr> parts;
            for (int d : by[static_cast<std::size_t>(action)]) {
              const Rule& lower = flat[static_cast<std::size_t>(d)];
              // Fresh variable ids for the substituted condition: its ids 0..var_count-1 move
              // to next_var.. so they never capture the chained rule's own variables.
              Substituter inner([](int, int*) -> ExprPtr {
                throw std::logic_error("FlattenRules: a lower stratum is not flat");
              }, nv);
              parts.push_back(inner.Copy(lower.when, *nv));
              *nv += lower.var_count;
            }
            auto node = std::make_shared<Expr>();
            node->type = ExprType::kCondition;
            if (parts.empty()) {
              node->op = Op::kBool;
              node->bool_value = false;
            } else if (parts.size() == 1) {
              return parts.front();
            } else {
              node->op = Op::kOr;
              node->args = std::move(parts);
            }
            return node;
          },
          &next_var);
      r.when = sub.Copy(r.when, 0);
      r.var_count = next_var;
      r.tests = 0;
      CheckSize(r);
    }
  }
  return flat;
}

Rule FlattenAgainst(const Rule& candidate, const std::vector<Rule>& base) {
  if (candidate.tests == 0) return candidate;
  std::vector<Rule> set;
  set.reserve(base.size() + 1);
  for (const Rule& r : base) {
    if (r.name != candidate.name) set.push_back(r);
  }
  set.push_back(candidate);
  return FlattenRules(set).back();
}

}  // namespace rbs::rulebase
