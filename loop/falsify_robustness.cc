// The robustness measures of `rbs falsify` (loop/falsify.h): the distance and the time to
// collision between the ego's rectangle and the others'.
#include <algorithm>
#include <array>
#include <cmath>

#include "loop/falsify.h"

namespace rbs::loop {

namespace {

using Corners = std::array<sim::Vec2, 4>;

Corners RectCorners(const sim::Vehicle& v) {
  const sim::Vec2 d = v.direction();
  const sim::Vec2 n{-d.y, d.x};
  const double hl = v.length / 2, hw = v.width / 2;
  const sim::Vec2 c = v.position;
  return {c + hl * d + hw * n, c + hl * d - hw * n, c - hl * d - hw * n, c - hl * d + hw * n};
}

// Separating-axis test of two rectangles (the edge normals of both).
bool Overlap(const Corners& a, const Corners& b) {
  for (const Corners* r : {&a, &b}) {
    for (int e = 0; e < 2; ++e) {
      const sim::Vec2 edge = (*r)[e + 1] - (*r)[e];
      const sim::Vec2 axis{-edge.y, edge.x};
      double amin = 1e300, amax = -1e300, bmin = 1e300, bmax = -1e300;
      for (const sim::Vec2& p : a) {
        amin = std::min(amin, sim::Dot(p, axis));
        amax = std::max(amax, sim::Dot(p, axis));
      }
      for (const sim::Vec2& p : b) {
        bmin = std::min(bmin, sim::Dot(p, axis));
        bmax = std::max(bmax, sim::Dot(p, axis));
      }
      if (amax < bmin || bmax < amin) return false;
    }
  }
  return true;
}

double PointSegment(sim::Vec2 p, sim::Vec2 a, sim::Vec2 b) {
  const sim::Vec2 ab = b - a;
  const double len2 = sim::Dot(ab, ab);
  const double t = len2 > 0 ? std::clamp(sim::Dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
  return sim::Norm(p - (a + t * ab));
}

// Distance of two disjoint convex polygons: the nearest pair of points lies on a vertex of one.
double RectDistance(const Corners& a, const Corners& b) {
  if (Overlap(a, b)) return 0.0;
  double best = 1e300;
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      best = std::min(best, PointSegment(a[i], b[j], b[(j + 1) % 4]));
      best = std::min(best, PointSegment(b[j], a[i], a[(i + 1) % 4]));
    }
  }
  return best;
}

}  // namespace

double EgoSeparation(const sim::World& world) {
  const sim::Vehicle& ego = world.ego();
  const Corners e = RectCorners(ego);
  double best = kFarSeparation;
  auto consider = [&](const sim::Vehicle& v) {
    // Centre distance minus both half diagonals bounds the rectangle distance from below.
    const double bound =
        sim::Norm(v.position - ego.position) - 0.5 * (v.diagonal() + ego.diagonal());
    if (bound >= best) return;
    best = std::min(best, RectDistance(e, RectCorners(v)));
  };
  const auto& vehicles = world.road().vehicles();
  for (int i = 0; i < static_cast<int>(vehicles.size()); ++i) {
    if (i != world.ego_index()) consider(vehicles[i]);
  }
  for (const sim::Vehicle& o : world.road().objects()) consider(o);
  return best;
}

double EgoTimeToCollision(const sim::World& world) {
  const sim::Vehicle& ego = world.ego();
  const Corners e = RectCorners(ego);
  double best = kFarTimeToCollision;
  auto consider = [&](const sim::Vehicle& v) {
    const sim::Vec2 dp = v.position - ego.position;
    const double dist = sim::Norm(dp);
    if (dist <= 0) {
      best = 0;
      return;
    }
    const sim::Vec2 dv = (v.is_obstacle() ? sim::Vec2{0, 0} : v.velocity()) - ego.velocity();
    const double closing = -sim::Dot(dp, dv) / dist;
    if (closing <= 1e-6) return;
    const double bound = dist - 0.5 * (v.diagonal() + ego.diagonal());
    if (bound / closing >= best) return;
    best = std::min(best, RectDistance(e, RectCorners(v)) / closing);
  };
  const auto& vehicles = world.road().vehicles();
  for (int i = 0; i < static_cast<int>(vehicles.size()); ++i) {
    if (i != world.ego_index()) consider(vehicles[i]);
  }
  for (const sim::Vehicle& o : world.road().objects()) consider(o);
  return best;
}

}  // namespace rbs::loop
