#pragma once
// Exact collision tests of highway_env/utils.py (v1.5).
#include <array>

#include "sim/geometry.h"

namespace rbs::sim {

// The four corners of a length x width rectangle centred at `center` with heading `heading`,
// in RoadObject.polygon() order: (-l/2,-w/2), (-l/2,+w/2), (+l/2,+w/2), (+l/2,-w/2), rotated.
std::array<Vec2, 4> RectangleCorners(Vec2 center, double length, double width, double heading);
// The same with cos(heading), sin(heading) given.
std::array<Vec2, 4> RectangleCorners(Vec2 center, double length, double width, double c, double s);

struct SatResult {
  bool intersecting = false;    // the polygons overlap now
  bool will_intersect = false;  // they overlap after sweeping a by (disp_a - disp_b)
  Vec2 translation;             // minimum translation vector (valid when will_intersect)
};

// are_polygons_intersecting: separating axes over the 4 edge normals of a, then of b. The
// translation axis is the first axis with the strictly smallest |interval distance|, pointing
// from b towards a.
SatResult PolygonsIntersect(const std::array<Vec2, 4>& a, const std::array<Vec2, 4>& b,
                            Vec2 displacement_a, Vec2 displacement_b);

// utils.rotated_rectangles_intersect((c1, l1, w1, a1), (c2, l2, w2, a2)): a corner, mid-edge or
// centre of one rectangle lies in the other. Faithful to v1.5, including its point-in-rectangle
// test that rotates by +angle (not -angle); used only by intersection regulation.
bool RotatedRectanglesIntersect(Vec2 c1, double l1, double w1, double a1, Vec2 c2, double l2,
                                double w2, double a2);

}  // namespace rbs::sim
