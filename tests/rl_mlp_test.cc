// The MLP, its backward pass (against finite differences), orthogonal init, Adam, clipping.
#include <catch2/catch.hpp>
#include <cmath>

#include "rl/adam.h"
#include "rl/mlp.h"
#include "rl/random.h"

using namespace rbs::rl;

namespace {

// L = sum(c .* out): dL/dout = c.
double Loss(const Mlp& net, const Eigen::MatrixXd& x, const Eigen::MatrixXd& c) {
  Eigen::MatrixXd out;
  net.Forward(x, &out);
  return (out.array() * c.array()).sum();
}

double MaxRelativeGradError(Activation act, std::uint64_t seed) {
  Rng rng(seed);
  Mlp net(6, {5, 4}, 3, act);
  net.InitOrthogonal(rng, std::sqrt(2.0), 1.0);
  for (int i = 0; i < net.ParameterCount(); ++i) net.Parameters()(i) += 0.1 * StandardNormal(rng);
  Eigen::MatrixXd x(6, 7), c(3, 7);
  for (int j = 0; j < 7; ++j) {
    for (int i = 0; i < 6; ++i) x(i, j) = StandardNormal(rng);
    for (int i = 0; i < 3; ++i) c(i, j) = StandardNormal(rng);
  }
  Mlp::Cache cache;
  Eigen::MatrixXd out;
  net.Forward(x, &out, &cache);
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(net.ParameterCount());
  net.Backward(cache, c, &grad);
  double worst = 0.0;
  const double h = 1e-6;
  for (int i = 0; i < net.ParameterCount(); ++i) {
    const double keep = net.Parameters()(i);
    net.Parameters()(i) = keep + h;
    const double up = Loss(net, x, c);
    net.Parameters()(i) = keep - h;
    const double down = Loss(net, x, c);
    net.Parameters()(i) = keep;
    const double numeric = (up - down) / (2 * h);
    worst = std::max(worst, std::abs(numeric - grad(i)) / std::max(1e-6, std::abs(numeric) +
                                                                            std::abs(grad(i))));
  }
  return worst;
}

}  // namespace

TEST_CASE("Mlp backward matches central finite differences (tanh)") {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    CHECK(MaxRelativeGradError(Activation::kTanh, seed) < 1e-6);
  }
}

TEST_CASE("Mlp backward matches central finite differences (relu)") {
  // Random inputs almost surely avoid the kink at 0 by more than the step.
  CHECK(MaxRelativeGradError(Activation::kRelu, 4) < 1e-5);
}

TEST_CASE("Mlp Backward accumulates into the gradient") {
  Rng rng(5);
  Mlp net(3, {4}, 2);
  net.InitOrthogonal(rng, 1.0, 1.0);
  Eigen::MatrixXd x = Eigen::MatrixXd::Random(3, 2), d = Eigen::MatrixXd::Ones(2, 2), out;
  Mlp::Cache cache;
  net.Forward(x, &out, &cache);
  Eigen::VectorXd g1 = Eigen::VectorXd::Zero(net.ParameterCount());
  net.Backward(cache, d, &g1);
  Eigen::VectorXd g2 = g1;
  net.Backward(cache, d, &g2);
  CHECK((g2 - 2 * g1).norm() < 1e-12);
}

TEST_CASE("Orthogonal init: orthonormal rows or columns times the gain, zero biases") {
  Rng rng(9);
  Mlp net(8, {16}, 3);
  net.InitOrthogonal(rng, 2.0, 0.5);
  // Layer 0: 16 x 8 (more rows): W^T W = 4 I. Layer 1: 3 x 16 (fewer rows): W W^T = 0.25 I.
  Eigen::Map<const Eigen::MatrixXd> w0(net.Parameters().data(), 16, 8);
  CHECK((w0.transpose() * w0 - 4.0 * Eigen::MatrixXd::Identity(8, 8)).norm() < 1e-10);
  CHECK(net.Parameters().segment(16 * 8, 16).norm() == 0.0);
  Eigen::Map<const Eigen::MatrixXd> w1(net.Parameters().data() + 16 * 8 + 16, 3, 16);
  CHECK((w1 * w1.transpose() - 0.25 * Eigen::MatrixXd::Identity(3, 3)).norm() < 1e-10);
  // Same seed, same weights; another seed, other weights.
  Rng again(9), other(10);
  Mlp a(8, {16}, 3), b(8, {16}, 3);
  a.InitOrthogonal(again, 2.0, 0.5);
  b.InitOrthogonal(other, 2.0, 0.5);
  CHECK(a.Parameters() == net.Parameters());
  CHECK(b.Parameters() != net.Parameters());
}

TEST_CASE("Adam's first step moves each parameter by about lr against its gradient's sign") {
  Adam adam(3, {.epsilon = 1e-8});
  Eigen::VectorXd p(3), g(3);
  p << 1.0, 2.0, 3.0;
  g << 0.5, -2.0, 0.0;
  adam.Step(&p, g, 0.1);
  // m_hat = g, v_hat = g^2: step = lr * g / (|g| + eps).
  CHECK(p(0) == Approx(0.9).epsilon(1e-6));
  CHECK(p(1) == Approx(2.1).epsilon(1e-6));
  CHECK(p(2) == 3.0);
  CHECK(adam.StepCount() == 1);
}

TEST_CASE("ClipGradNorm scales the joint norm down to max_norm and leaves small ones") {
  Eigen::VectorXd a(2), b(1);
  a << 3.0, 0.0;
  b << 4.0;
  CHECK(ClipGradNorm(&a, &b, 1.0) == Approx(5.0));
  CHECK(GradNorm(a, b) == Approx(1.0).epsilon(1e-5));
  Eigen::VectorXd c(1), d(1);
  c << 0.3;
  d << 0.4;
  ClipGradNorm(&c, &d, 1.0);
  CHECK(c(0) == 0.3);
  CHECK(d(0) == 0.4);
}
