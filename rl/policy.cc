#include "rl/policy.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "rl/categorical.h"
#include "rl/text_util.h"

namespace rbs::rl {
namespace {

static_assert(std::endian::native == std::endian::little, "checkpoints assume little-endian");

constexpr const char* kMagic = "rbs-policy";
constexpr int kFormatVersion = 1;

using detail::Fnv1a;

void AppendDoubles(const Eigen::VectorXd& v, std::string* out) {
  const size_t n = static_cast<size_t>(v.size()) * sizeof(double);
  const size_t at = out->size();
  out->resize(at + n);
  std::memcpy(out->data() + at, v.data(), n);
}


const char* ActivationName(Activation a) { return a == Activation::kTanh ? "tanh" : "relu"; }

}  // namespace

ActorCritic::ActorCritic(const PolicySpec& spec)
    : spec_(spec),
      actor_(spec.observation_size, spec.hidden, spec.action_count, spec.activation),
      critic_(spec.observation_size, spec.hidden, 1, spec.activation),
      normalizer_(spec.normalize_observations ? spec.observation_size : 0) {
  if (spec.action_count < 1 || spec.action_count > 32) {
    throw std::logic_error("ActorCritic: action_count must be in [1, 32]");
  }
}

void ActorCritic::Init(Rng& rng) {
  actor_.InitOrthogonal(rng, std::sqrt(2.0), 0.01);
  critic_.InitOrthogonal(rng, std::sqrt(2.0), 1.0);
}

void ActorCritic::Preprocess(const Eigen::Ref<const Eigen::MatrixXd>& raw,
                             Eigen::MatrixXd* out) const {
  *out = raw;
  if (spec_.normalize_observations) normalizer_.Apply(*out);
}

int ActorCritic::Act(std::span<const double> obs, std::uint32_t allowed, bool greedy,
                     Rng& rng) const {
  Eigen::Map<const Eigen::MatrixXd> raw(obs.data(), spec_.observation_size, 1);
  Eigen::MatrixXd x, logits;
  Preprocess(raw, &x);
  actor_.Forward(x, &logits);
  const int n = spec_.action_count;
  std::vector<double> log_probs(n), probs(n);
  MaskedLogSoftmax(std::span<const double>(logits.data(), n), allowed, log_probs);
  int best = -1;
  for (int a = 0; a < n; ++a) {
    probs[a] = (allowed & (1u << a)) ? std::exp(log_probs[a]) : 0.0;
    if ((allowed & (1u << a)) && (best < 0 || log_probs[a] > log_probs[best])) best = a;
  }
  return greedy ? best : SampleIndex(probs, rng);
}

std::string SavePolicy(const ActorCritic& policy, const std::string& path,
                       const std::string& note) {
  const PolicySpec& s = policy.spec();
  std::string payload;
  AppendDoubles(policy.actor().Parameters(), &payload);
  AppendDoubles(policy.critic().Parameters(), &payload);
  const int norm_size = policy.normalizer().Size();
  if (norm_size > 0) {
    AppendDoubles(policy.normalizer().mean(), &payload);
    AppendDoubles(policy.normalizer().var(), &payload);
    AppendDoubles(Eigen::VectorXd::Constant(1, policy.normalizer().count()), &payload);
  }
  std::ostringstream h;
  h << kMagic << " " << kFormatVersion << "\n";
  h << "note " << (note.find('\n') == std::string::npos ? note : "") << "\n";
  h << "observation_size " << s.observation_size << "\naction_count " << s.action_count
    << "\nhidden";
  for (int w : s.hidden) h << " " << w;
  h << "\nactivation " << ActivationName(s.activation) << "\nnormalizer_size " << norm_size
    << "\nactor_parameters " << policy.actor().ParameterCount() << "\ncritic_parameters "
    << policy.critic().ParameterCount() << "\npayload_bytes " << payload.size() << "\nchecksum "
    << std::hex << Fnv1a(payload) << std::dec << "\nend\n";
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return "cannot open \"" + path + "\" for writing";
  f << h.str();
  f.write(payload.data(), static_cast<std::streamsize>(payload.size()));
  f.close();
  if (!f) return "write to \"" + path + "\" failed";
  return "";
}

}  // namespace rbs::rl
