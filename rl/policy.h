#pragma once
// The actor-critic of every PPO variant (rl.md, "PPO core"): separate actor and critic MLPs
// (default 64-64 tanh; CleanRL's Agent), an optional running observation normalizer, and
// checkpoints (save and load, validated on load).
#include <Eigen/Dense>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "rl/mlp.h"
#include "rl/normalizer.h"
#include "rl/random.h"

namespace rbs::rl {

struct PolicySpec {
  int observation_size = 0;            // >= 1
  int action_count = 0;                // 1..32 (actions are bits of a uint32 mask)
  std::vector<int> hidden = {64, 64};  // hidden layer widths, shared by actor and critic
  Activation activation = Activation::kTanh;
  bool normalize_observations = false;  // running mean/std, clipped to +-10
};

class ActorCritic {
 public:
  explicit ActorCritic(const PolicySpec& spec);

  // CleanRL's layer_init: orthogonal, gain sqrt(2) for hidden layers, 0.01 for the policy head,
  // 1 for the value head; biases 0.
  void Init(Rng& rng);

  const PolicySpec& spec() const { return spec_; }
  Mlp& actor() { return actor_; }
  const Mlp& actor() const { return actor_; }
  Mlp& critic() { return critic_; }
  const Mlp& critic() const { return critic_; }
  ObservationNormalizer& normalizer() { return normalizer_; }
  const ObservationNormalizer& normalizer() const { return normalizer_; }

  // Copies a raw batch (observation_size x n) into *out, normalized when enabled.
  void Preprocess(const Eigen::Ref<const Eigen::MatrixXd>& raw, Eigen::MatrixXd* out) const;

  // One action for one raw observation among `allowed` (bit a = action a allowed; must be
  // non-empty): the most probable one when `greedy`, else sampled from the masked policy.
  int Act(std::span<const double> obs, std::uint32_t allowed, bool greedy, Rng& rng) const;

 private:
  PolicySpec spec_;
  Mlp actor_, critic_;
  ObservationNormalizer normalizer_;
};

// Writes a checkpoint: a short text header (format version, sizes, FNV-1a checksum) and the
// parameters as little-endian doubles. `note` (one line, e.g. the run's algorithm and seed) is
// stored in the header. Returns "" on success, else the I/O error.
std::string SavePolicy(const ActorCritic& policy, const std::string& path,
                       const std::string& note = "");

// Reads a checkpoint written by SavePolicy. On success sets *out and returns ""; otherwise
// returns a message naming the file, the field and the problem, and leaves *out unchanged.
std::string LoadPolicy(const std::string& path, std::unique_ptr<ActorCritic>* out,
                       std::string* note = nullptr);

}  // namespace rbs::rl
