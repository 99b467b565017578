#pragma once
// Small 2-D vector and the scalar helpers of highway_env/utils.py (v1.5), inline for speed.
#include <cmath>

namespace rbs::sim {

inline constexpr double kPi = 3.14159265358979323846;

struct Vec2 {
  double x = 0.0;
  double y = 0.0;
};

inline Vec2 operator+(Vec2 a, Vec2 b) { return {a.x + b.x, a.y + b.y}; }
inline Vec2 operator-(Vec2 a, Vec2 b) { return {a.x - b.x, a.y - b.y}; }
inline Vec2 operator*(double k, Vec2 a) { return {k * a.x, k * a.y}; }
inline Vec2 operator*(Vec2 a, double k) { return {a.x * k, a.y * k}; }
inline double Dot(Vec2 a, Vec2 b) { return a.x * b.x + a.y * b.y; }
// np.linalg.norm of a 2-vector: sqrt(x*x + y*y) (not hypot), as numpy computes it.
inline double Norm(Vec2 a) { return std::sqrt(a.x * a.x + a.y * a.y); }

// utils.wrap_to_pi: ((x + pi) % (2 pi)) - pi with Python's modulo (result has the sign of the
// divisor, so the value before the shift is in [0, 2 pi)). C's fmod would differ for x < -pi.
inline double WrapToPi(double x) {
  constexpr double kTwoPi = 2.0 * kPi;
  const double y = x + kPi;
  if (y >= 0.0 && y < kTwoPi) return y - kPi;  // fmod(y, 2 pi) == y exactly here
  // fmod is exact: for -2 pi < y < 0 it returns y, then the branch below adds 2 pi; for
  // 2 pi <= y < 4 pi it returns y - 2 pi, which is exact in floating point (Sterbenz).
  if (y < 0.0 && y > -kTwoPi) return (y + kTwoPi) - kPi;
  if (y >= kTwoPi && y < 2.0 * kTwoPi) return (y - kTwoPi) - kPi;
  double m = std::fmod(y, kTwoPi);
  if (m != 0.0 && m < 0.0) m += kTwoPi;
  return m - kPi;
}

// Python's float modulo (x % y for y > 0).
inline double PyMod(double x, double y) {
  double m = std::fmod(x, y);
  if (m != 0.0 && ((m < 0.0) != (y < 0.0))) m += y;
  return m;
}

// utils.not_zero: x, or +-0.01 when |x| <= 0.01.
inline double NotZero(double x, double eps = 1e-2) {
  if (std::fabs(x) > eps) return x;
  return x >= 0.0 ? eps : -eps;
}

// utils.lmap: maps v from [x0, x1] to [y0, y1] (no clipping).
inline double Lmap(double v, double x0, double x1, double y0, double y1) {
  return y0 + (v - x0) * (y1 - y0) / (x1 - x0);
}

inline double Clip(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

}  // namespace rbs::sim
