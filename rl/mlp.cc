#include "rl/mlp.h"

#include <stdexcept>
#include <string>

namespace rbs::rl {
namespace {

using ConstMatMap = Eigen::Map<const Eigen::MatrixXd>;
using MatMap = Eigen::Map<Eigen::MatrixXd>;

// A (rows x cols) matrix with orthonormal rows or columns, whichever is fewer, times `gain`.
Eigen::MatrixXd OrthogonalMatrix(int rows, int cols, double gain, Rng& rng) {
  const bool transpose = rows < cols;
  const int r = transpose ? cols : rows;
  const int c = transpose ? rows : cols;
  Eigen::MatrixXd g(r, c);
  for (int j = 0; j < c; ++j) {
    for (int i = 0; i < r; ++i) g(i, j) = StandardNormal(rng);
  }
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(g);
  Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(r, c);
  const Eigen::MatrixXd rr = qr.matrixQR();
  for (int j = 0; j < c; ++j) {
    if (rr(j, j) < 0) q.col(j) *= -1.0;
  }
  if (transpose) q.transposeInPlace();
  return gain * q;
}

}  // namespace

Mlp::Mlp(int input_size, std::vector<int> hidden, int output_size, Activation activation)
    : hidden_(std::move(hidden)), activation_(activation) {
  if (input_size < 1 || output_size < 1) throw std::logic_error("Mlp: sizes must be >= 1");
  sizes_.push_back(input_size);
  for (int h : hidden_) {
    if (h < 1) throw std::logic_error("Mlp: hidden sizes must be >= 1");
    sizes_.push_back(h);
  }
  sizes_.push_back(output_size);
  int total = 0;
  for (int l = 0; l < LayerCount(); ++l) {
    offsets_.push_back(total);
    total += sizes_[l + 1] * sizes_[l] + sizes_[l + 1];
  }
  params_ = Eigen::VectorXd::Zero(total);
}

void Mlp::InitOrthogonal(Rng& rng, double hidden_gain, double output_gain) {
  for (int l = 0; l < LayerCount(); ++l) {
    const int in = sizes_[l], out = sizes_[l + 1];
    const double gain = l + 1 == LayerCount() ? output_gain : hidden_gain;
    MatMap(params_.data() + offsets_[l], out, in) = OrthogonalMatrix(out, in, gain, rng);
    params_.segment(offsets_[l] + out * in, out).setZero();
  }
}

void Mlp::Forward(const Eigen::Ref<const Eigen::MatrixXd>& x, Eigen::MatrixXd* out,
                  Cache* cache) const {
  if (x.rows() != InputSize()) {
    throw std::logic_error("Mlp::Forward: input has " + std::to_string(x.rows()) +
                           " rows, expected " + std::to_string(InputSize()));
  }
  if (cache != nullptr) {
    cache->layer_outputs.resize(LayerCount());
    cache->layer_outputs[0] = x;
  }
  Eigen::MatrixXd h = x;
  for (int l = 0; l < LayerCount(); ++l) {
    const int in = sizes_[l], o = sizes_[l + 1];
    ConstMatMap w(params_.data() + offsets_[l], o, in);
    Eigen::Map<const Eigen::VectorXd> b(params_.data() + offsets_[l] + o * in, o);
    Eigen::MatrixXd z = w * h;
    z.colwise() += b;
    if (l + 1 < LayerCount()) {
      if (activation_ == Activation::kTanh) {
        z = z.array().tanh();
      } else {
        z = z.array().max(0.0);
      }
      if (cache != nullptr) cache->layer_outputs[l + 1] = z;
    }
    h = std::move(z);
  }
  *out = std::move(h);
}

void Mlp::Backward(const Cache& cache, const Eigen::MatrixXd& d_out, Eigen::VectorXd* grad) const {
  if (grad->size() != ParameterCount()) throw std::logic_error("Mlp::Backward: bad grad size");
  if (static_cast<int>(cache.layer_outputs.size()) != LayerCount() ||
      d_out.rows() != OutputSize() || d_out.cols() != cache.layer_outputs[0].cols()) {
    throw std::logic_error("Mlp::Backward: cache and d_out do not match");
  }
  Eigen::MatrixXd delta = d_out;  // dL/dz of the current layer (pre-activation)
  for (int l = LayerCount() - 1; l >= 0; --l) {
    const int in = sizes_[l], o = sizes_[l + 1];
    const Eigen::MatrixXd& a = cache.layer_outputs[l];
    MatMap gw(grad->data() + offsets_[l], o, in);
    gw.noalias() += delta * a.transpose();
    grad->segment(offsets_[l] + o * in, o) += delta.rowwise().sum();
    if (l == 0) break;
    ConstMatMap w(params_.data() + offsets_[l], o, in);
    Eigen::MatrixXd d_a = w.transpose() * delta;
    if (activation_ == Activation::kTanh) {
      delta = d_a.array() * (1.0 - a.array().square());
    } else {
      delta = d_a.array() * (a.array() > 0.0).cast<double>();
    }
  }
}

void Mlp::ForwardTangent(const Cache& cache, const Eigen::VectorXd& d_params,
                         Eigen::MatrixXd* d_out) const {
  if (d_params.size() != ParameterCount() ||
      static_cast<int>(cache.layer_outputs.size()) != LayerCount()) {
    throw std::logic_error("Mlp::ForwardTangent: cache or direction does not match");
  }
  const Eigen::Index n = cache.layer_outputs[0].cols();
  Eigen::MatrixXd dh = Eigen::MatrixXd::Zero(sizes_[0], n);  // the input does not move
  for (int l = 0; l < LayerCount(); ++l) {
    const int in = sizes_[l], o = sizes_[l + 1];
    ConstMatMap w(params_.data() + offsets_[l], o, in);
    ConstMatMap dw(d_params.data() + offsets_[l], o, in);
    Eigen::Map<const Eigen::VectorXd> db(d_params.data() + offsets_[l] + o * in, o);
    Eigen::MatrixXd dz = dw * cache.layer_outputs[l];
    if (l > 0) dz.noalias() += w * dh;
    dz.colwise() += db;
    if (l + 1 < LayerCount()) {
      const Eigen::MatrixXd& a = cache.layer_outputs[l + 1];
      if (activation_ == Activation::kTanh) {
        dh = dz.array() * (1.0 - a.array().square());
      } else {
        dh = dz.array() * (a.array() > 0.0).cast<double>();
      }
    } else {
      *d_out = std::move(dz);
    }
  }
}

}  // namespace rbs::rl
