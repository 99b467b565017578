#include "rl/cpo_math.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace rbs::rl {
namespace {

constexpr double kEps = 1e-8;  // safe_rl/pg/utils EPS

double Project(double x, double lo, double hi) { return std::max(lo, std::min(hi, x)); }

}  // namespace

Eigen::VectorXd ConjugateGradient(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& apply,
                                  const Eigen::VectorXd& b, int iterations, double residual_tol) {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(b.size());
  Eigen::VectorXd r = b, p = b;
  double r_dot = r.squaredNorm();
  for (int i = 0; i < iterations && r_dot >= residual_tol; ++i) {
    const Eigen::VectorXd z = apply(p);
    const double alpha = r_dot / (p.dot(z) + kEps);
    x += alpha * p;
    r -= alpha * z;
    const double r_dot_new = r.squaredNorm();
    p = r + (r_dot_new / r_dot) * p;
    r_dot = r_dot_new;
  }
  return x;
}

CpoDual SolveCpoDual(double q, double r, double s, double c, double delta, bool b_is_zero) {
  CpoDual d;
  d.q = q;
  if (b_is_zero && c < 0) {
    d.cpo_case = CpoCase::kNoCostGradient;
  } else {
    d.r = r;
    d.s = s;
    d.a = q - r * r / s;
    d.b = 2 * delta - c * c / s;
    if (c < 0 && d.b < 0) {
      d.cpo_case = CpoCase::kAllFeasible;
    } else if (c < 0) {
      d.cpo_case = CpoCase::kPartlyFeasible;
    } else if (d.b >= 0) {
      d.cpo_case = CpoCase::kFeasibleRecovery;
    } else {
      d.cpo_case = CpoCase::kInfeasibleRecovery;
    }
  }
  switch (d.cpo_case) {
    case CpoCase::kNoCostGradient:
    case CpoCase::kAllFeasible:
      d.lambda = std::sqrt(q / (2 * delta));
      d.nu = 0;
      break;
    case CpoCase::kFeasibleRecovery:
    case CpoCase::kPartlyFeasible: {
      const double inf = std::numeric_limits<double>::infinity();
      double la_lo = 0, la_hi = r / c, lb_lo = r / c, lb_hi = inf;
      if (c >= 0) {
        std::swap(la_lo, lb_lo);
        std::swap(la_hi, lb_hi);
      }
      const double lam_a = Project(std::sqrt(d.a / d.b), la_lo, la_hi);
      const double lam_b = Project(std::sqrt(q / (2 * delta)), lb_lo, lb_hi);
      auto f_a = [&](double lam) { return -0.5 * (d.a / (lam + kEps) + d.b * lam) - r * c / (s + kEps); };
      auto f_b = [&](double lam) { return -0.5 * (q / (lam + kEps) + 2 * delta * lam); };
      d.lambda = f_a(lam_a) >= f_b(lam_b) ? lam_a : lam_b;
      d.nu = std::max(0.0, d.lambda * c - r) / (s + kEps);
      break;
    }
    case CpoCase::kInfeasibleRecovery:
      d.lambda = 0;
      d.nu = std::sqrt(2 * delta / (s + kEps));
      break;
  }
  return d;
}

Eigen::VectorXd CpoStep(const CpoDual& d, const Eigen::VectorXd& v, const Eigen::VectorXd& w) {
  if (d.cpo_case == CpoCase::kInfeasibleRecovery) return d.nu * w;
  if (d.cpo_case == CpoCase::kNoCostGradient) return v / (d.lambda + kEps);
  return (v + d.nu * w) / (d.lambda + kEps);
}

CpoSolution SolveCpoQcqp(const Eigen::MatrixXd& h, const Eigen::VectorXd& g,
                         const Eigen::VectorXd& b, double c, double delta) {
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(h);
  const Eigen::VectorXd v = ldlt.solve(g);
  const bool b_zero = b.squaredNorm() <= 1e-8;
  const Eigen::VectorXd w =
      b_zero && c < 0 ? Eigen::VectorXd(Eigen::VectorXd::Zero(g.size())) : Eigen::VectorXd(ldlt.solve(b));
  const double q = v.dot(h * v);
  const double r = w.dot(h * v), s = w.dot(h * w);
  CpoSolution out;
  out.dual = SolveCpoDual(q, r, s, c, delta, b_zero);
  out.x = CpoStep(out.dual, v, w);
  return out;
}

}  // namespace rbs::rl
