#include "sim/lane.h"

#include <algorithm>

namespace rbs::sim {

Lane Lane::Straight(Vec2 start, Vec2 end, double width, bool forbidden, double speed_limit,
                    int priority) {
  Lane l;
  l.kind_ = LaneKind::kStraight;
  l.start_ = start;
  l.end_ = end;
  l.width_ = width;
  l.forbidden_ = forbidden;
  l.speed_limit_ = speed_limit;
  l.priority_ = priority;
  l.heading_ = std::atan2(end.y - start.y, end.x - start.x);
  l.length_ = Norm(end - start);
  l.dir_ = {(end.x - start.x) / l.length_, (end.y - start.y) / l.length_};
  l.dir_lat_ = {-l.dir_.y, l.dir_.x};
  return l;
}

Lane Lane::Sine(Vec2 start, Vec2 end, double amplitude, double pulsation, double phase,
                double width, bool forbidden, double speed_limit, int priority) {
  Lane l = Straight(start, end, width, forbidden, speed_limit, priority);
  l.kind_ = LaneKind::kSine;
  l.amplitude_ = amplitude;
  l.pulsation_ = pulsation;
  l.phase_ = phase;
  return l;
}

Lane Lane::Circular(Vec2 center, double radius, double start_phase, double end_phase,
                    bool clockwise, double width, bool forbidden, double speed_limit,
                    int priority) {
  Lane l;
  l.kind_ = LaneKind::kCircular;
  l.start_ = center;
  l.radius_ = radius;
  l.start_phase_ = start_phase;
  l.end_phase_ = end_phase;
  l.circle_dir_ = clockwise ? 1 : -1;
  l.width_ = width;
  l.forbidden_ = forbidden;
  l.speed_limit_ = speed_limit;
  l.priority_ = priority;
  l.length_ = radius * (end_phase - start_phase) * l.circle_dir_;
  l.end_ = l.Position(l.length_, 0.0);
  return l;
}

Vec2 Lane::Position(double s, double r) const {
  switch (kind_) {
    case LaneKind::kStraight:
      return start_ + s * dir_ + r * dir_lat_;
    case LaneKind::kSine: {
      const double rr = r + amplitude_ * std::sin(pulsation_ * s + phase_);
      return start_ + s * dir_ + rr * dir_lat_;
    }
    case LaneKind::kCircular: {
      const double phi = circle_dir_ * s / radius_ + start_phase_;
      const double k = radius_ - r * circle_dir_;
      return start_ + k * Vec2{std::cos(phi), std::sin(phi)};
    }
  }
  return {};
}

double Lane::CurvedHeadingAt(double s) const {
  switch (kind_) {
    case LaneKind::kStraight:
      return heading_;
    case LaneKind::kSine:
      return heading_ + std::atan(amplitude_ * pulsation_ * std::cos(pulsation_ * s + phase_));
    case LaneKind::kCircular: {
      const double phi = circle_dir_ * s / radius_ + start_phase_;
      return phi + kPi / 2.0 * circle_dir_;
    }
  }
  return 0.0;
}

LaneCoordinates Lane::CurvedLocalCoordinates(Vec2 p) const {
  switch (kind_) {
    case LaneKind::kStraight: {
      const Vec2 d = p - start_;
      return {Dot(d, dir_), Dot(d, dir_lat_)};
    }
    case LaneKind::kSine: {
      // SineLane.local_coordinates: the lateral offset is measured from the sine vertically in
      // the lane frame, not along the normal of the curve (highway-env v1.5).
      const Vec2 d = p - start_;
      const double s = Dot(d, dir_);
      const double r = Dot(d, dir_lat_);
      return {s, r - amplitude_ * std::sin(pulsation_ * s + phase_)};
    }
    case LaneKind::kCircular: {
      const Vec2 d = p - start_;
      double phi = std::atan2(d.y, d.x);
      phi = start_phase_ + WrapToPi(phi - start_phase_);
      const double rad = Norm(d);
      return {circle_dir_ * (phi - start_phase_) * radius_, circle_dir_ * (radius_ - rad)};
    }
  }
  return {};
}

}  // namespace rbs::sim
