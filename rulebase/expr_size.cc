// MeasureExpr (expr.h): depth and tree size of a condition without recursion; and Expr's
// destructor, which frees a tree of any depth without recursion.
#include <algorithm>
#include <unordered_map>
#include <utility>
#include <vector>

#include "rulebase/expr.h"
#include "rulebase/syntax.h"

namespace rbs::rulebase {

Expr::~Expr() {
  // The children this node owns alone are moved to a work list before they die, and their own
  // children in turn, so each destructor frees at most the shared children (only a count
  // decrement) itself: the recursion is two levels deep whatever the tree's depth. A node with
  // a use count of 1 is owned by this thread alone, so moving its children out is safe; the
  // nodes were created non-const (make_shared<Expr>), so casting away const is allowed.
  std::vector<ExprPtr> pending;
  auto adopt = [&pending](std::vector<ExprPtr>& children) {
    for (ExprPtr& c : children) {
      if (c != nullptr && c.use_count() == 1) pending.push_back(std::move(c));
    }
  };
  adopt(args);
  while (!pending.empty()) {
    ExprPtr node = std::move(pending.back());
    pending.pop_back();
    adopt(const_cast<Expr&>(*node).args);
  }  // `node` is freed here with no child it owns alone
}

SynExpr::~SynExpr() {
  // As ~Expr above.
  std::vector<SynPtr> pending;
  auto adopt = [&pending](std::vector<SynPtr>& children) {
    for (SynPtr& c : children) {
      if (c != nullptr && c.use_count() == 1) pending.push_back(std::move(c));
    }
  };
  adopt(args);
  while (!pending.empty()) {
    SynPtr node = std::move(pending.back());
    pending.pop_back();
    adopt(node->args);
  }
}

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
