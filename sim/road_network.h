#pragma once
// The road graph of highway_env/road/road.py (RoadNetwork, v1.5): nodes named by strings as in
// highway-env ("a", "b", "o0", "ir0", ...), edges from -> to holding lanes 0..n-1 (id 0 is the
// left-most lane). Internally nodes are small integers and every lane has a flat number, so a
// lane lookup is an array access. A RoadNetwork is immutable once built and shared by the worlds
// that use it.
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "sim/lane.h"

namespace rbs::sim {

// (from, to, id) with node numbers of the network; id -1 means "any lane" (a route step with
// id None). from == -1 is "no lane".
struct LaneIndex {
  int from = -1;
  int to = -1;
  int id = -1;
  bool valid() const { return from >= 0; }
  bool SameRoad(const LaneIndex& o) const { return from == o.from && to == o.to; }
  bool operator==(const LaneIndex&) const = default;
};

// A planned route: lane indices from the current road on (ids may be -1).
using Route = std::vector<LaneIndex>;

class RoadNetwork {
 public:
  static constexpr int kMaxNodes = 32;

  // Adds a lane on edge from -> to (nodes created on first use), as RoadNetwork.add_lane.
  void AddLane(std::string_view from, std::string_view to, const Lane& lane);

  int NodeCount() const { return static_cast<int>(node_names_.size()); }
  int LaneCount() const { return static_cast<int>(lanes_.size()); }
  int Node(std::string_view name) const;  // -1 when absent
  const std::string& NodeName(int node) const { return node_names_[node]; }

  // Lanes on edge from -> to (0 when there is no such edge).
  int EdgeLaneCount(int from, int to) const {
    if (from < 0 || to < 0 || from >= NodeCount() || to >= NodeCount()) return 0;
    return edge_count_[from][to];
  }
  // Flat lane number of `index`, -1 when the lane does not exist. id -1 resolves to 0 when the
  // edge has one lane (get_lane with id None).
  int Flat(LaneIndex index) const {
    const int n = EdgeLaneCount(index.from, index.to);
    if (n == 0) return -1;
    int id = index.id;
    if (id < 0 && n == 1) id = 0;
    if (id < 0 || id >= n) return -1;
    return edge_first_[index.from][index.to] + id;
  }
  const Lane& lane(int flat) const { return lanes_[flat]; }
  const Lane& GetLane(LaneIndex index) const;  // precondition: Flat(index) >= 0
  LaneIndex IndexOf(int flat) const { return lane_index_[flat]; }

  // get_closest_lane_index: argmin over all lanes, in highway-env's graph order, of
  // distance_with_heading (or distance when !use_heading). Returns the flat lane number.
  // `hint` (a flat lane, e.g. the previous one, or -1) only speeds the search up: it gives an
  // early bound; the result is the same.
  // `coords` (optional) receives LocalCoordinates(position) on the chosen lane. `polar`
  // (optional) is the position's cache of circular-lane terms (read and updated).
  int ClosestLane(Vec2 position, double heading, bool use_heading = true, int hint = -1,
                  LaneCoordinates* coords = nullptr, PolarCache* polar = nullptr) const;

  // Roads leaving node `node`, in insertion order.
  const std::vector<int>& NextNodes(int node) const { return next_nodes_[node]; }

  // next_lane: the lane after `current` following `route` (the first step is dropped when it is
  // the current road), else a road drawn by `pick(n)` in [0, n); same id when the lane counts
  // agree, else the closest lane to `position`. Returns `current` at a dead end.
  template <typename Pick>
  LaneIndex NextLane(LaneIndex current, Route* route, Vec2 position, Pick&& pick) const;

  // shortest_path (breadth-first, graph order) from node `start` to node `goal`; empty if none.
  std::vector<int> ShortestPath(int start, int goal) const;

  // Side lanes (id - 1, id + 1) that exist on the same road.
  int SideLanes(LaneIndex index, std::array<LaneIndex, 2>* out) const;

  // String form "a,b,0" for messages.
  std::string Describe(LaneIndex index) const;

 private:
  int EnsureNode(std::string_view name);
  void Reorder();
  static int ClosestStraightLane(const Lane* lanes, int n, Vec2 position, double heading,
                                 LaneCoordinates* coords);

  std::vector<std::string> node_names_;
  std::vector<Lane> lanes_;              // flat, in graph order
  std::vector<LaneIndex> lane_index_;    // flat -> index
  std::vector<std::vector<int>> next_nodes_;
  std::array<std::array<int, kMaxNodes>, kMaxNodes> edge_first_{};  // flat of lane 0, or -1
  std::array<std::array<int, kMaxNodes>, kMaxNodes> edge_count_{};
  std::vector<int> from_order_;  // from-nodes in first-insertion order
  bool all_straight_ = true;     // every lane is straight (ClosestLane's fast path)
};

template <typename Pick>
LaneIndex RoadNetwork::NextLane(LaneIndex current, Route* route, Vec2 position,
                                Pick&& pick) const {
  int next_to = -1;
  if (route != nullptr && !route->empty()) {
    if ((*route)[0].SameRoad(current)) route->erase(route->begin());
    if (!route->empty() && (*route)[0].from == current.to) next_to = (*route)[0].to;
  }
  if (next_to < 0) {
    const std::vector<int>& next = next_nodes_[current.to];
    if (next.empty()) return current;
    next_to = next[next.size() == 1 ? 0 : pick(static_cast<int>(next.size()))];
  }
  const int n_now = EdgeLaneCount(current.from, current.to);
  const int n_next = EdgeLaneCount(current.to, next_to);
  if (n_now == n_next) return {current.to, next_to, current.id};
  int best = 0;
  double best_d = 0.0;
  for (int l = 0; l < n_next; ++l) {
    const double d = GetLane({current.to, next_to, l}).Distance(position);
    if (l == 0 || d < best_d) {
      best = l;
      best_d = d;
    }
  }
  return {current.to, next_to, best};
}

}  // namespace rbs::sim
