#pragma once
// A fully connected network in Eigen: Linear -> activation -> ... -> Linear (no activation on
// the output). Parameters live in one flat vector (layer by layer: the weight matrix
// out x in, column-major, then the bias), so optimizers, gradient clipping and checkpoints
// treat the network as one vector. Samples are columns: a batch of n inputs is in x n.
#include <Eigen/Dense>
#include <vector>

#include "rl/random.h"

namespace rbs::rl {

enum class Activation { kTanh, kRelu };

class Mlp {
 public:
  // `hidden` may be empty (a linear model). Preconditions: all sizes >= 1.
  Mlp(int input_size, std::vector<int> hidden, int output_size,
      Activation activation = Activation::kTanh);

  int InputSize() const { return sizes_.front(); }
  int OutputSize() const { return sizes_.back(); }
  const std::vector<int>& Hidden() const { return hidden_; }
  Activation activation() const { return activation_; }
  int ParameterCount() const { return static_cast<int>(params_.size()); }

  Eigen::VectorXd& Parameters() { return params_; }
  const Eigen::VectorXd& Parameters() const { return params_; }

  // Orthogonal initialization as in CleanRL's layer_init / SB3's ortho_init (torch's
  // orthogonal_: QR of a Gaussian matrix, signs fixed by diag(R)), scaled by `hidden_gain`
  // for the hidden layers and `output_gain` for the last one; biases 0.
  void InitOrthogonal(Rng& rng, double hidden_gain, double output_gain);

  // Activations kept by Forward for Backward: layer_outputs[0] is the input, [i] the output
  // of hidden layer i (after the activation).
  struct Cache {
    std::vector<Eigen::MatrixXd> layer_outputs;
  };

  // x: InputSize() x n; writes OutputSize() x n into *out. Fills *cache when non-null.
  void Forward(const Eigen::Ref<const Eigen::MatrixXd>& x, Eigen::MatrixXd* out,
               Cache* cache = nullptr) const;

  // Given dL/d(out) (OutputSize() x n) for the batch of the last Forward(x, .., cache),
  // ADDS dL/d(parameters) into *grad (size ParameterCount()).
  void Backward(const Cache& cache, const Eigen::MatrixXd& d_out, Eigen::VectorXd* grad) const;

  // Forward-mode derivative: for the batch of the last Forward(x, .., cache), writes
  // J d_params (OutputSize() x n), the change of the outputs along the parameter direction
  // d_params (size ParameterCount()). With Backward this gives Jacobian-vector products
  // J' (M J v) (CPO's Fisher-vector product).
  void ForwardTangent(const Cache& cache, const Eigen::VectorXd& d_params,
                      Eigen::MatrixXd* d_out) const;

 private:
  int LayerCount() const { return static_cast<int>(sizes_.size()) - 1; }

  std::vector<int> hidden_;
  std::vector<int> sizes_;    // input, hidden..., output
  std::vector<int> offsets_;  // start of layer i's weights in params_
  Activation activation_;
  Eigen::VectorXd params_;
};

}  // namespace rbs::rl
