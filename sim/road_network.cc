#include "sim/road_network.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <limits>

namespace rbs::sim {

int RoadNetwork::Node(std::string_view name) const {
  for (int i = 0; i < NodeCount(); ++i) {
    if (node_names_[i] == name) return i;
  }
  return -1;
}

int RoadNetwork::EnsureNode(std::string_view name) {
  const int n = Node(name);
  if (n >= 0) return n;
  if (NodeCount() >= kMaxNodes) std::abort();  // programmer error: network too large
  node_names_.emplace_back(name);
  next_nodes_.emplace_back();
  for (auto& row : edge_first_) row[NodeCount() - 1] = -1;
  for (int j = 0; j < kMaxNodes; ++j) edge_first_[NodeCount() - 1][j] = -1;
  return NodeCount() - 1;
}

void RoadNetwork::AddLane(std::string_view from, std::string_view to, const Lane& lane) {
  const int f = EnsureNode(from);
  const int t = EnsureNode(to);
  bool known_from = false;
  for (int x : from_order_) known_from |= (x == f);
  if (!known_from) from_order_.push_back(f);
  bool known_edge = false;
  for (int x : next_nodes_[f]) known_edge |= (x == t);
  if (!known_edge) next_nodes_[f].push_back(t);
  lanes_.push_back(lane);
  all_straight_ = all_straight_ && lane.kind() == LaneKind::kStraight;
  lane_index_.push_back({f, t, edge_count_[f][t]});
  ++edge_count_[f][t];
  Reorder();
}

// Keeps lanes_ in highway-env's dict iteration order (from-nodes by first insertion, then their
// to-nodes by insertion, then lane id), which decides ties in ClosestLane.
void RoadNetwork::Reorder() {
  std::vector<Lane> lanes;
  std::vector<LaneIndex> index;
  lanes.reserve(lanes_.size());
  for (int f : from_order_) {
    for (int t : next_nodes_[f]) {
      edge_first_[f][t] = static_cast<int>(lanes.size());
      for (int id = 0; id < edge_count_[f][t]; ++id) {
        for (size_t k = 0; k < lanes_.size(); ++k) {
          if (lane_index_[k] == LaneIndex{f, t, id}) {
            lanes.push_back(lanes_[k]);
            index.push_back(lane_index_[k]);
          }
        }
      }
    }
  }
  lanes_ = std::move(lanes);
  lane_index_ = std::move(index);
}

const Lane& RoadNetwork::GetLane(LaneIndex index) const {
  const int flat = Flat(index);
  if (flat < 0) std::abort();  // programmer error: lane does not exist
  return lanes_[flat];
}

// ClosestLane for a network of straight lanes only (the same arithmetic as the general loop).
int RoadNetwork::ClosestStraightLane(const Lane* lanes, int n, Vec2 position, double heading,
                                     LaneCoordinates* coords) {
  int best = 0;
  double best_d = 0.0;
  LaneCoordinates best_c;
  double cached_lane_heading = 0.0, cached_angle = 0.0;
  for (int i = 0; i < n; ++i) {
    const Lane& lane = lanes[i];
    const LaneCoordinates lc = lane.LocalCoordinates(position);
    const double lh = lane.HeadingAt(0.0);
    if (i == 0 || lh != cached_lane_heading) {
      cached_lane_heading = lh;
      cached_angle = std::fabs(WrapToPi(heading - lh));
    }
    const double d = std::fabs(lc.r) + std::max(lc.s - lane.length(), 0.0) +
                     std::max(0.0 - lc.s, 0.0) + cached_angle;
    if (i == 0 || d < best_d) {
      best = i;
      best_d = d;
      best_c = lc;
    }
  }
  if (coords != nullptr) *coords = best_c;
  return best;
}

int RoadNetwork::ClosestLane(Vec2 position, double heading, bool use_heading, int hint,
                             LaneCoordinates* coords, PolarCache* polar) const {
  const Lane* lanes = lanes_.data();
  const int n = LaneCount();
  if (all_straight_ && use_heading) return ClosestStraightLane(lanes, n, position, heading, coords);
  PolarCache local;
  if (polar == nullptr) polar = &local;
  // Straight lanes have one heading: the angle term is computed once per distinct heading.
  double cached_lane_heading = 0.0, cached_angle = 0.0;
  bool cached = false;
  auto distance = [&](const Lane& lane, LaneCoordinates* lc) {
    if (!use_heading) {
      *lc = lane.LocalCoordinates(position, polar);
      return lane.Distance(*lc);
    }
    if (lane.kind() != LaneKind::kStraight) {
      *lc = lane.LocalCoordinates(position, polar);
      return lane.DistanceWithHeading(*lc, heading);
    }
    *lc = lane.LocalCoordinates(position);
    const double lh = lane.HeadingAt(0.0);
    if (!cached || lh != cached_lane_heading) {
      cached_lane_heading = lh;
      cached_angle = std::fabs(WrapToPi(heading - lh));
      cached = true;
    }
    return std::fabs(lc->r) + std::max(lc->s - lane.length(), 0.0) + std::max(0.0 - lc->s, 0.0) +
           cached_angle;
  };
  // The answer is the smallest (distance, lane number). The hint (usually the answer) is
  // evaluated first; then every distance term is >= 0 and rounding is monotone, so a lane
  // whose |r| alone exceeds the best distance (or equals it, with a larger number) cannot win:
  // its s, heading and atan2 are skipped. A NaN hint distance falls back to the plain scan.
  int best = 0;
  double best_d = 0.0;
  LaneCoordinates best_c;
  bool have_best = false;
  int first = -1;
  if (use_heading && hint >= 0 && hint < n) {
    best_d = distance(lanes[hint], &best_c);
    if (!std::isnan(best_d)) {
      best = first = hint;
      have_best = true;
    }
  }
  for (int i = 0; i < n; ++i) {
    if (i == first) continue;
    const Lane& lane = lanes[i];
    if (have_best) {
      const double lb = lane.AbsLateral(position, polar);  // 0 for sine lanes
      if (lb > best_d || (lb == best_d && i > best)) continue;
    }
    LaneCoordinates lc;
    const double d = distance(lane, &lc);
    if (!have_best || d < best_d || (d == best_d && i < best)) {
      have_best = true;
      best = i;
      best_d = d;
      best_c = lc;
    }
  }
  if (coords != nullptr) *coords = best_c;
  return best;
}

std::vector<int> RoadNetwork::ShortestPath(int start, int goal) const {
  // bfs_paths: queue of paths; the first path reaching the goal is returned.
  std::deque<std::vector<int>> queue;
  queue.push_back({start});
  while (!queue.empty()) {
    std::vector<int> path = std::move(queue.front());
    queue.pop_front();
    const int node = path.back();
    if (node < 0 || node >= NodeCount()) continue;
    for (int next : next_nodes_[node]) {
      bool seen = false;
      for (int p : path) seen |= (p == next);
      if (seen) continue;
      std::vector<int> extended = path;
      extended.push_back(next);
      if (next == goal) return extended;
      queue.push_back(std::move(extended));
    }
  }
  return {};
}

int RoadNetwork::SideLanes(LaneIndex index, std::array<LaneIndex, 2>* out) const {
  int n = 0;
  const int count = EdgeLaneCount(index.from, index.to);
  if (index.id > 0) (*out)[n++] = {index.from, index.to, index.id - 1};
  if (index.id < count - 1) (*out)[n++] = {index.from, index.to, index.id + 1};
  return n;
}

std::string RoadNetwork::Describe(LaneIndex index) const {
  auto name = [&](int n) { return n >= 0 && n < NodeCount() ? node_names_[n] : std::string("?"); };
  return name(index.from) + "," + name(index.to) + "," + std::to_string(index.id);
}

}  // namespace rbs::sim
