#pragma once
// Lanes with highway-env's lane coordinates (highway_env/road/lane.py, v1.5): straight, sine and
// circular lanes. s is the longitudinal coordinate along the lane (m), r the lateral offset (m,
// positive to the right of the lane's direction, i.e. +y for a lane along +x).
#include <algorithm>
#include <cstdint>
#include <cstring>

#include "sim/geometry.h"

namespace rbs::sim {

enum class LaneKind : int { kStraight = 0, kSine = 1, kCircular = 2 };

struct LaneCoordinates {
  double s = 0.0;  // longitudinal (m)
  double r = 0.0;  // lateral (m)
};

// Polar form of the last difference d = p - centre a circular lane was queried with: Norm(d)
// and atan2(d.y, d.x), keyed by the exact bits of d. Concentric lanes, and repeated queries of
// one position in a frame, then share one atan2. A hit returns the values the computation would
// give, so the cache never changes a result. Starts empty.
struct PolarCache {
  std::uint64_t key_x = 0, key_y = 0;  // bits of d, when has_key
  double norm = 0.0;
  double atan = 0.0;
  bool has_key = false;
  bool has_atan = false;

  // Norm(d), and with_atan: atan2(d.y, d.x) as well.
  void Update(Vec2 d, bool with_atan) {
    std::uint64_t bx, by;
    std::memcpy(&bx, &d.x, sizeof bx);
    std::memcpy(&by, &d.y, sizeof by);
    if (!has_key || bx != key_x || by != key_y) {
      has_key = true;
      key_x = bx;
      key_y = by;
      norm = Norm(d);
      has_atan = false;
    }
    if (with_atan && !has_atan) {
      atan = std::atan2(d.y, d.x);
      has_atan = true;
    }
  }
};

class Lane {
 public:
  static constexpr double kDefaultWidth = 4.0;
  static constexpr double kVehicleLength = 5.0;

  // StraightLane(start, end, width=4, forbidden, speed_limit=20, priority=0).
  static Lane Straight(Vec2 start, Vec2 end, double width = kDefaultWidth, bool forbidden = false,
                       double speed_limit = 20.0, int priority = 0);
  // SineLane: a straight lane whose lateral offset is amplitude * sin(pulsation * s + phase).
  static Lane Sine(Vec2 start, Vec2 end, double amplitude, double pulsation, double phase,
                   double width = kDefaultWidth, bool forbidden = false, double speed_limit = 20.0,
                   int priority = 0);
  // CircularLane(center, radius, start_phase, end_phase, clockwise); phases in radians.
  static Lane Circular(Vec2 center, double radius, double start_phase, double end_phase,
                       bool clockwise, double width = kDefaultWidth, bool forbidden = false,
                       double speed_limit = 20.0, int priority = 0);

  Vec2 Position(double s, double r) const;
  double HeadingAt(double s) const {
    return kind_ == LaneKind::kStraight ? heading_ : CurvedHeadingAt(s);
  }
  LaneCoordinates LocalCoordinates(Vec2 p) const {
    if (kind_ == LaneKind::kStraight) {
      const Vec2 d = p - start_;
      return {Dot(d, dir_), Dot(d, dir_lat_)};
    }
    return CurvedLocalCoordinates(p);
  }
  // The same values; a circular lane takes its atan2 and norm from `polar` (updated).
  LaneCoordinates LocalCoordinates(Vec2 p, PolarCache* polar) const {
    if (kind_ == LaneKind::kCircular) {
      polar->Update(p - start_, true);
      return CircularFromPolar(polar->atan, polar->norm);
    }
    return LocalCoordinates(p);
  }
  double WidthAt(double /*s*/) const { return width_; }
  // LocalCoordinates of a circular lane given atan2(p - centre) (shared by concentric lanes).
  LaneCoordinates CircularCoordinates(Vec2 p, double atan_phi) const {
    return CircularFromPolar(atan_phi, Norm(p - start_));
  }
  // The same from atan2 and the norm of p - centre.
  LaneCoordinates CircularFromPolar(double atan_phi, double norm) const {
    const double phi = start_phase_ + WrapToPi(atan_phi - start_phase_);
    return {circle_dir_ * (phi - start_phase_) * radius_, circle_dir_ * (radius_ - norm)};
  }
  // |r| of LocalCoordinates(p) for straight and circular lanes, computed without atan2 (the
  // same floating-point value); 0 for sine lanes (no cheap bound). Used to skip lanes early.
  double AbsLateral(Vec2 p) const {
    if (kind_ == LaneKind::kStraight) return std::fabs(Dot(p - start_, dir_lat_));
    if (kind_ == LaneKind::kCircular) return std::fabs(circle_dir_ * (radius_ - Norm(p - start_)));
    return 0.0;
  }
  // The same, a circular lane taking the norm from `polar` (updated, without atan2).
  double AbsLateral(Vec2 p, PolarCache* polar) const {
    if (kind_ == LaneKind::kCircular) {
      polar->Update(p - start_, false);
      return std::fabs(circle_dir_ * (radius_ - polar->norm));
    }
    return AbsLateral(p);
  }

  // on_lane: |r| <= width/2 + margin and -5 <= s < length + 5.
  bool OnLane(LaneCoordinates c, double margin = 0.0) const {
    return std::fabs(c.r) <= width_ / 2.0 + margin && -kVehicleLength <= c.s &&
           c.s < length_ + kVehicleLength;
  }
  bool OnLane(Vec2 p, double margin = 0.0) const { return OnLane(LocalCoordinates(p), margin); }
  // is_reachable_from: not forbidden, |r| <= 2 width, 0 <= s < length + 5.
  bool IsReachableFrom(Vec2 p) const { return IsReachableFrom(LocalCoordinates(p)); }
  bool IsReachableFrom(LaneCoordinates c) const {
    return !forbidden_ && std::fabs(c.r) <= 2.0 * width_ && 0.0 <= c.s &&
           c.s < length_ + kVehicleLength;
  }
  // after_end: s > length - 2.5.
  bool AfterEnd(Vec2 p) const { return AfterEnd(LocalCoordinates(p).s); }
  bool AfterEnd(double s) const { return s > length_ - kVehicleLength / 2.0; }
  // distance: |r| + max(s - length, 0) + max(-s, 0).
  double Distance(Vec2 p) const { return Distance(LocalCoordinates(p)); }
  double Distance(LaneCoordinates c) const {
    return std::fabs(c.r) + std::max(c.s - length_, 0.0) + std::max(0.0 - c.s, 0.0);
  }
  // distance_with_heading: distance + |wrap_to_pi(heading - heading_at(s))| (weight 1).
  double DistanceWithHeading(Vec2 p, double heading) const {
    return DistanceWithHeading(LocalCoordinates(p), heading);
  }
  double DistanceWithHeading(LaneCoordinates c, double heading) const {
    const double angle = std::fabs(WrapToPi(heading - HeadingAt(c.s)));
    return std::fabs(c.r) + std::max(c.s - length_, 0.0) + std::max(0.0 - c.s, 0.0) + angle;
  }

  LaneKind kind() const { return kind_; }
  double length() const { return length_; }
  double width() const { return width_; }
  bool forbidden() const { return forbidden_; }
  double speed_limit() const { return speed_limit_; }
  int priority() const { return priority_; }
  Vec2 start() const { return start_; }
  Vec2 end() const { return end_; }
  Vec2 center() const { return start_; }  // circular lanes: the centre is kept in start_
  double radius() const { return radius_; }
  double start_phase() const { return start_phase_; }
  double end_phase() const { return end_phase_; }
  int circle_direction() const { return circle_dir_; }
  // True for a straight lane along +x (direction exactly (1, 0)): s is monotone in x.
  bool along_plus_x() const { return kind_ == LaneKind::kStraight && dir_.x == 1.0 && dir_.y == 0.0; }

 private:
  LaneCoordinates CurvedLocalCoordinates(Vec2 p) const;
  double CurvedHeadingAt(double s) const;

  LaneKind kind_ = LaneKind::kStraight;
  Vec2 start_, end_;  // straight/sine: endpoints; circular: start_ = centre
  Vec2 dir_, dir_lat_;
  double heading_ = 0.0;  // straight/sine base heading
  double length_ = 0.0;
  double width_ = kDefaultWidth;
  bool forbidden_ = false;
  double speed_limit_ = 20.0;
  int priority_ = 0;
  double amplitude_ = 0.0, pulsation_ = 0.0, phase_ = 0.0;  // sine
  double radius_ = 0.0, start_phase_ = 0.0, end_phase_ = 0.0;
  int circle_dir_ = 1;  // +1 clockwise, -1 counter-clockwise
};

}  // namespace rbs::sim
