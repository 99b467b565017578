#include "sim/collision.h"

#include <cmath>
#include <limits>

namespace rbs::sim {
namespace {

void Project(const std::array<Vec2, 4>& poly, Vec2 axis, double* lo, double* hi) {
  *lo = *hi = Dot(poly[0], axis);
  for (int i = 1; i < 4; ++i) {
    const double p = Dot(poly[i], axis);
    if (p < *lo) *lo = p;
    if (p > *hi) *hi = p;
  }
}

double IntervalDistance(double min_a, double max_a, double min_b, double max_b) {
  return min_a < max_b ? min_b - max_a : min_a - max_b;
}

bool HasCornerInside(Vec2 c1, double l1, double w1, double a1, Vec2 c2, double l2, double w2,
                     double a2) {
  const Vec2 lv{l1 / 2.0, 0.0};
  const Vec2 wv{0.0, w1 / 2.0};
  const Vec2 zero{0.0, 0.0};
  const std::array<Vec2, 9> pts = {zero,          zero - lv,      lv,           zero - wv, wv,
                                   zero - lv - wv, zero - lv + wv, lv - wv, lv + wv};
  const double c = std::cos(a1), s = std::sin(a1);
  const double c2a = std::cos(a2), s2a = std::sin(a2);
  for (const Vec2& p : pts) {
    const Vec2 rp{c * p.x - s * p.y, s * p.x + c * p.y};
    const Vec2 d = (c1 + rp) - c2;
    const Vec2 ru{c2a * d.x - s2a * d.y, s2a * d.x + c2a * d.y};
    if (-l2 / 2.0 <= ru.x && ru.x <= l2 / 2.0 && -w2 / 2.0 <= ru.y && ru.y <= w2 / 2.0) {
      return true;
    }
  }
  return false;
}

}  // namespace

std::array<Vec2, 4> RectangleCorners(Vec2 center, double length, double width, double heading) {
  return RectangleCorners(center, length, width, std::cos(heading), std::sin(heading));
}

std::array<Vec2, 4> RectangleCorners(Vec2 center, double length, double width, double c, double s) {
  const std::array<Vec2, 4> local = {Vec2{-length / 2, -width / 2}, Vec2{-length / 2, width / 2},
                                     Vec2{length / 2, width / 2}, Vec2{length / 2, -width / 2}};
  std::array<Vec2, 4> out;
  for (int i = 0; i < 4; ++i) {
    out[i] = Vec2{c * local[i].x - s * local[i].y, s * local[i].x + c * local[i].y} + center;
  }
  return out;
}

SatResult PolygonsIntersect(const std::array<Vec2, 4>& a, const std::array<Vec2, 4>& b,
                            Vec2 displacement_a, Vec2 displacement_b) {
  SatResult res;
  bool intersecting = true, will_intersect = true;
  double min_distance = std::numeric_limits<double>::infinity();
  Vec2 axis_best{0.0, 0.0};
  const Vec2 disp = displacement_a - displacement_b;
  const Vec2 ca = 0.25 * (a[0] + a[1] + a[2] + a[3]);
  const Vec2 cb = 0.25 * (b[0] + b[1] + b[2] + b[3]);
  for (const auto* poly : {&a, &b}) {
    for (int e = 0; e < 4; ++e) {
      const Vec2 p1 = (*poly)[e];
      const Vec2 p2 = (*poly)[(e + 1) % 4];
      Vec2 normal{-p2.y + p1.y, p2.x - p1.x};
      const double n = Norm(normal);
      normal = Vec2{normal.x / n, normal.y / n};
      double min_a, max_a, min_b, max_b;
      Project(a, normal, &min_a, &max_a);
      Project(b, normal, &min_b, &max_b);
      if (IntervalDistance(min_a, max_a, min_b, max_b) > 0) intersecting = false;
      const double vp = Dot(normal, disp);
      if (vp < 0) {
        min_a += vp;
      } else {
        max_a += vp;
      }
      const double distance = IntervalDistance(min_a, max_a, min_b, max_b);
      if (distance > 0) will_intersect = false;
      if (!intersecting && !will_intersect) break;
      if (std::fabs(distance) < min_distance) {
        min_distance = std::fabs(distance);
        const Vec2 d = ca - cb;
        axis_best = Dot(d, normal) > 0 ? normal : Vec2{-normal.x, -normal.y};
      }
    }
  }
  res.intersecting = intersecting;
  res.will_intersect = will_intersect;
  if (will_intersect) res.translation = min_distance * axis_best;
  return res;
}

bool RotatedRectanglesIntersect(Vec2 c1, double l1, double w1, double a1, Vec2 c2, double l2,
                                double w2, double a2) {
  return HasCornerInside(c1, l1, w1, a1, c2, l2, w2, a2) ||
         HasCornerInside(c2, l2, w2, a2, c1, l1, w1, a1);
}

}  // namespace rbs::sim
