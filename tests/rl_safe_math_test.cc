// Hand-computed numbers of the safe-RL baselines (issue 11): the Lagrange update, conjugate
// gradient, the CPO dual against brute force, the balanced BCE and the tabular shield.
#include <catch2/catch.hpp>
#include <cmath>
#include <map>

#include "rl/cpo_math.h"
#include "rl/lagrange.h"
#include "rl/learned_shield.h"
#include "rl/random.h"
#include "rl/tabular_shield.h"

using namespace rbs::rl;

TEST_CASE("Lagrange: softplus penalty rises above the cost limit, falls below, stays >= 0") {
  LagrangeConfig c{.cost_limit = 0.01, .penalty_init = 1.0, .penalty_lr = 0.05};
  REQUIRE(c.Validate().empty());
  Lagrange lag(c);
  CHECK(lag.lambda() == Approx(1.0).epsilon(1e-12));
  // zeta_0 = log(e - 1) = 0.54132485; Adam's first step moves zeta by lr * g / (|g| + 1e-8)
  // against the gradient g = -(J_c - d) = -0.49, i.e. +0.05 (to 1e-9).
  const double zeta0 = std::log(std::exp(1.0) - 1.0);
  CHECK(Lagrange::InverseSoftplus(1.0) == Approx(zeta0));
  const double l1 = lag.Update(0.5);
  CHECK(l1 == Approx(std::log1p(std::exp(zeta0 + 0.05))).epsilon(1e-9));
  CHECK(l1 > 1.0);
  // Below the limit the penalty falls; after many such updates it approaches 0 but never
  // goes below (the softplus is the projection onto lambda >= 0).
  Lagrange down(c);
  double prev = down.lambda();
  for (int i = 0; i < 400; ++i) {
    const double l = down.Update(0.0);
    CHECK(l < prev);
    CHECK(l > 0.0);
    prev = l;
  }
  CHECK(prev < 0.01);
}

TEST_CASE("Lagrange PID: integral and penalty are projected onto >= 0") {
  LagrangeConfig c{.cost_limit = 0.5, .penalty_init = 0.05, .pid = true, .pid_kp = 0.1,
                   .pid_ki = 0.1, .pid_kd = 0.0};
  Lagrange lag(c);
  // e = 0 - 0.5: I = max(0, 0.05 - 0.05) = 0; P = 0.05 * -0.5 = -0.025; lambda = max(0, ...) = 0.
  CHECK(lag.Update(0.0) == 0.0);
  CHECK(lag.Update(0.0) == 0.0);
  // Above the limit: e = 0.5, I = 0.05, P = 0.95 * P + 0.025.
  const double p = 0.95 * (0.95 * -0.025 - 0.025) + 0.025;
  CHECK(lag.Update(1.0) == Approx(std::max(0.0, 0.1 * p + 0.05)));
  LagrangeConfig bad{.cost_limit = -1, .penalty_init = 0};
  const auto problems = bad.Validate();
  REQUIRE(problems.size() == 2);
  CHECK(problems[0] == "cost_limit: -1 must be >= 0");
}

TEST_CASE("Conjugate gradient solves a known SPD system") {
  Eigen::MatrixXd a(3, 3);
  a << 4, 1, 0, 1, 3, 1, 0, 1, 2;
  Eigen::VectorXd b(3);
  b << 1, 2, 3;
  // A^-1 b by hand: x = (1/18) (1 * [5 -2 1] + 2 * [-2 8 -4] + 3 * [1 -4 11]) = (4, 2, 26) / 18.
  const Eigen::VectorXd x =
      ConjugateGradient([&](const Eigen::VectorXd& p) { return Eigen::VectorXd(a * p); }, b, 3);
  CHECK(x(0) == Approx(4.0 / 18).epsilon(1e-7));  // CG's EPS = 1e-8 in alpha
  CHECK(x(1) == Approx(2.0 / 18).epsilon(1e-7));
  CHECK(x(2) == Approx(26.0 / 18).epsilon(1e-7));
}

namespace {

// max g'x s.t. c - b'x <= 0, x'Hx/2 <= delta, by dense sampling of the two boundary pieces
// (a linear objective over a convex set is maximal on its boundary). Returns -inf when
// infeasible; *best_b is max b'x over the trust region (for the infeasible case).
double BruteForce(const Eigen::Matrix2d& h, const Eigen::Vector2d& g, const Eigen::Vector2d& b,
                  double c, double delta, double* best_b) {
  const Eigen::Matrix2d l = Eigen::LLT<Eigen::Matrix2d>(h).matrixL();
  const Eigen::Matrix2d lt_inv = l.transpose().inverse();
  double best = -INFINITY;
  *best_b = -INFINITY;
  const int n = 100000;
  for (int i = 0; i < n; ++i) {
    const double t = 2 * M_PI * i / n;
    const Eigen::Vector2d x = std::sqrt(2 * delta) * lt_inv * Eigen::Vector2d(std::cos(t), std::sin(t));
    *best_b = std::max(*best_b, b.dot(x));
    if (c - b.dot(x) <= 0) best = std::max(best, g.dot(x));
  }
  // The chord b'x = c inside the ellipse, x0 + t u with b'u = 0: a linear objective is
  // largest at one of its two ends, the roots of (x0 + t u)'H(x0 + t u) / 2 = delta.
  const Eigen::Vector2d x0 = c * b / b.squaredNorm(), u = Eigen::Vector2d(-b(1), b(0)).normalized();
  const double qa = 0.5 * u.dot(h * u), qb = x0.dot(h * u), qc = 0.5 * x0.dot(h * x0) - delta;
  const double disc = qb * qb - 4 * qa * qc;
  if (disc >= 0) {
    for (double sign : {-1.0, 1.0}) {
      const double t = (-qb + sign * std::sqrt(disc)) / (2 * qa);
      best = std::max(best, g.dot(x0 + t * u));
    }
  }
  return best;
}

}  // namespace

TEST_CASE("CPO dual: the step is the brute-force optimum of random 2-D problems, every case") {
  Rng rng(11);
  std::map<CpoCase, int> seen;
  for (int k = 0; k < 200; ++k) {
    Eigen::Matrix2d a;
    a << StandardNormal(rng), StandardNormal(rng), StandardNormal(rng), StandardNormal(rng);
    const Eigen::Matrix2d h = a * a.transpose() + 0.2 * Eigen::Matrix2d::Identity();
    const Eigen::Vector2d g(StandardNormal(rng), StandardNormal(rng));
    const Eigen::Vector2d b(StandardNormal(rng), StandardNormal(rng));
    const double c = 0.6 * StandardNormal(rng);
    const double delta = 0.01 + 0.2 * Uniform01(rng);
    const CpoSolution sol = SolveCpoQcqp(h, g, b, c, delta);
    ++seen[sol.dual.cpo_case];
    double best_b = 0;
    const double best = BruteForce(h, g, b, c, delta, &best_b);
    const Eigen::Vector2d x = sol.x;
    INFO("instance " << k << " case " << static_cast<int>(sol.dual.cpo_case));
    CHECK(0.5 * x.dot(h * x) <= delta * (1 + 1e-6));
    if (sol.dual.cpo_case == CpoCase::kInfeasibleRecovery) {
      CHECK(best == -INFINITY);                          // no feasible step exists
      CHECK(b.dot(x) == Approx(best_b).epsilon(1e-6));   // the largest cost decrease
    } else {
      REQUIRE(best > -INFINITY);
      CHECK(c - b.dot(x) <= 1e-6);
      CHECK(g.dot(x) == Approx(best).epsilon(1e-4).margin(1e-6));
    }
  }
  for (int cs = 0; cs <= 3; ++cs) {
    INFO("case " << cs);
    CHECK(seen[static_cast<CpoCase>(cs)] >= 5);
  }
  // No cost gradient and a satisfied constraint: plain TRPO, x = sqrt(2 delta / q) H^-1 g.
  Eigen::MatrixXd h = Eigen::MatrixXd::Identity(2, 2) * 2.0;
  Eigen::VectorXd g(2), zero = Eigen::VectorXd::Zero(2);
  g << 1, 0;
  const CpoSolution trpo = SolveCpoQcqp(h, g, zero, -0.5, 0.01);
  CHECK(trpo.dual.cpo_case == CpoCase::kNoCostGradient);
  CHECK(trpo.x(0) == Approx(std::sqrt(2 * 0.01 / 0.5) * 0.5).epsilon(1e-6));
}

TEST_CASE("Balanced BCE: the sum of the class means, and its gradient") {
  const double safe[] = {0.0, 2.0}, unsafe[] = {-1.0};
  double ds[2], du[1];
  const double loss = BalancedBce(safe, unsafe, ds, du);
  // mean(-log sigmoid(0), -log sigmoid(2)) + (-log(1 - sigmoid(-1))).
  const double expect = 0.5 * (std::log(2.0) + std::log1p(std::exp(-2.0))) + std::log1p(std::exp(-1.0));
  CHECK(loss == Approx(expect).epsilon(1e-12));
  CHECK(ds[0] == Approx((0.5 - 1) / 2));
  CHECK(ds[1] == Approx((1 / (1 + std::exp(-2.0)) - 1) / 2));
  CHECK(du[0] == Approx(1 / (1 + std::exp(1.0))));
  // One unsafe pair weighs as much as all safe pairs together.
  const double many_safe[] = {0, 0, 0, 0, 0, 0, 0, 0};
  double d8[8];
  CHECK(BalancedBce(many_safe, unsafe, d8, du) == Approx(std::log(2.0) + std::log1p(std::exp(-1.0))));
}

TEST_CASE("Tabular shield: an exact match forbids, a near miss does not") {
  TabularShield shield;
  const double o[] = {1.0, 2.5, -0.0};
  CHECK(shield.Forbidden(o) == 0u);
  Incident inc;
  inc.actions = {1, 3};
  inc.observations = {{0.0, 0.0, 0.0}, {1.0, 2.5, 0.0}};
  CHECK(shield.OnIncident(inc) == 1);
  CHECK(shield.OnIncident(inc) == 0);  // the same pair again
  CHECK(shield.Forbidden(o) == 0b1000u);  // -0.0 matches 0.0
  const double near[] = {1.0, std::nextafter(2.5, 3.0), 0.0};
  CHECK(shield.Forbidden(near) == 0u);
  CHECK(shield.stats().lookups == 3);
  CHECK(shield.stats().hits == 1);
  CHECK(shield.ActiveRuleCount() == 1);
  TabularShield grid({.resolution = 0.5});
  grid.Add(o, 0);
  const double close[] = {1.1, 2.6, 0.2};
  CHECK(grid.Forbidden(close) == 0b1u);
  CHECK(TabularShieldConfig{.resolution = -1}.Validate().front() ==
        "resolution: -1 must be a finite number >= 0 (0 = exact match)");
}

TEST_CASE("Learned shield blocks the unsafe action it was trained on and allows the rest") {
  LearnedShieldConfig c{.batch_size = 64, .update_every = 1000000, .update_steps = 1, .seed = 3};
  LearnedShield shield(2, 3, c);
  Rng rng(5);
  // Unsafe: action 2 when obs[0] > 0.5. Everything else is safe.
  for (int i = 0; i < 2000; ++i) {
    const double o[] = {Uniform01(rng), Uniform01(rng)};
    const int a = UniformInt(rng, 3);
    shield.AddTransition(o, a, !(a == 2 && o[0] > 0.5));
  }
  const double danger[] = {0.9, 0.5}, fine[] = {0.1, 0.5};
  CHECK(shield.Forbidden(danger) == 0u);  // nothing learned yet: allow all
  double first = shield.Train(), last = first;
  for (int i = 0; i < 300; ++i) last = shield.Train();
  CHECK(last < 0.5 * first);
  CHECK(shield.Forbidden(danger) == 0b100u);
  CHECK(shield.Forbidden(fine) == 0u);
  CHECK(shield.ActiveRuleCount() > 100);
}
