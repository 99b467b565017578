#pragma once
// The linear algebra of Constrained Policy Optimization (Achiam et al. 2017) as
// safety-starter-agents writes it (safe_rl/pg/agents.py::CPOAgent.update_pi,
// safe_rl/pg/trust_region.py; safe-rl.md section 3.3). Its sign convention, which the
// reference checked against brute force (OmniSafe's formulas are wrong on small problems):
//
//   g = gradient of the policy LOSS (minus the reward surrogate), b = gradient of the cost
//   surrogate, H = Hessian of the mean KL (plus damping), c = constraint offset (J_c - d,
//   divided by the mean episode length in safety-starter-agents), delta = target KL.
//   The step x solves   max_x g'x   s.t.   c - b'x <= 0,   x'Hx / 2 <= delta,
//   and the parameters move to theta - x (times the line-search factor).
#include <Eigen/Dense>
#include <functional>

namespace rbs::rl {

// x ~ A^-1 b by `iterations` steps of conjugate gradient from x = 0 (trust_region.py::cg;
// stops early when the residual's squared norm drops below `residual_tol`). `apply(p)` returns
// A p for a symmetric positive definite A.
Eigen::VectorXd ConjugateGradient(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& apply,
                                  const Eigen::VectorXd& b, int iterations,
                                  double residual_tol = 1e-10);

// The case analysis of CPOAgent.update_pi.
enum class CpoCase {
  kInfeasibleRecovery = 0,  // c >= 0, B < 0: no step satisfies the constraint; decrease cost
  kFeasibleRecovery = 1,    // c >= 0, B >= 0: the constraint is violated but can be met
  kPartlyFeasible = 2,      // c < 0, B >= 0: the constraint cuts the trust region
  kAllFeasible = 3,         // c < 0, B < 0: the whole trust region satisfies the constraint
  kNoCostGradient = 4,      // |b|^2 <= 1e-8 and c < 0: plain TRPO
};

// The scalars of the dual, for v = H^-1 g and w = H^-1 b (safety-starter-agents' names).
struct CpoDual {
  CpoCase cpo_case = CpoCase::kNoCostGradient;
  double q = 0, r = 0, s = 0, a = 0, b = 0;  // q = g'H^-1g, r = b'H^-1g, s = b'H^-1b, A, B
  double lambda = 0, nu = 0;                  // the dual solution
};

// Solves the dual from q, r, s, c, delta and whether b is (numerically) zero. Follows
// CPOAgent.update_pi line by line, including its EPS = 1e-8 in the divisions and its
// projection max(lo, min(hi, x)) (the lower bound for an empty interval).
CpoDual SolveCpoDual(double q, double r, double s, double c, double delta, bool b_is_zero);

// The step x of the QCQP above: (v + nu w) / lambda, or sqrt(2 delta / s) w in case 0.
Eigen::VectorXd CpoStep(const CpoDual& dual, const Eigen::VectorXd& v, const Eigen::VectorXd& w);

// Everything at once for an explicit H (tests, small problems): v and w by exact solves.
struct CpoSolution {
  CpoDual dual;
  Eigen::VectorXd x;
};
CpoSolution SolveCpoQcqp(const Eigen::MatrixXd& h, const Eigen::VectorXd& g,
                         const Eigen::VectorXd& b, double c, double delta);

}  // namespace rbs::rl
