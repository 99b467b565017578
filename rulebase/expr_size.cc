// MeasureExpr (expr.h): depth and tree size of a condition without recursion.
#include <algorithm>
#include <unordered_map>
#include <utility>
#include <vector>

#include "rulebase/expr.h"

namespace rbs::rulebase {

ExprSize MeasureExpr(const Expr& root) {
  // Post-order over distinct nodes with an explicit stack; a node's size is computed once and
  // reused wherever it is shared. Saturation keeps the sums small on exponential DAGs.
  constexpr int kDepthCap = kMaxExprDepth + 1;
  constexpr std::int64_t kNodeCap = kMaxExprNodes + 1;
  std::unordered_map<const Expr*, ExprSize> done;
  std::vector<std::pair<const Expr*, std::size_t>> stack;  // node, next argument to visit
  stack.emplace_back(&root, 0);
  while (!stack.empty()) {
    auto& [node, next] = stack.back();
    if (next < node->args.size()) {
      const Expr* child = node->args[next++].get();
      // A path deeper than the cap is already too deep: do not descend further.
      if (!done.count(child) && static_cast<int>(stack.size()) < kDepthCap) {
        stack.emplace_back(child, 0);
      }
      continue;
    }
    ExprSize s{1, 1};
    for (const ExprPtr& a : node->args) {
      const auto it = done.find(a.get());
      const ExprSize c = it != done.end() ? it->second : ExprSize{kDepthCap, kNodeCap};
      s.depth = std::min(kDepthCap, std::max(s.depth, c.depth + 1));
      s.nodes = std::min(kNodeCap, s.nodes + c.nodes);
    }
    done[node] = s;
    stack.pop_back();
  }
  return done.at(&root);
}

}  // namespace rbs::rulebase
