// LoadPolicy: reads and validates a checkpoint written by SavePolicy (rl/policy.h).
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "rl/policy.h"
#include "rl/text_util.h"

namespace rbs::rl {
namespace {

using detail::Fnv1a;

struct Header {
  int version = 0;
  std::string note;
  long long observation_size = -1, action_count = -1, normalizer_size = -1;
  long long actor_parameters = -1, critic_parameters = -1, payload_bytes = -1;
  std::vector<long long> hidden;
  std::string activation, checksum;
};

// Parses the text header up to "end\n"; returns "" or the problem.
std::string ParseHeader(std::istream& in, Header* h) {
  std::string line;
  if (!std::getline(in, line)) return "empty file";
  std::istringstream first(line);
  std::string magic;
  first >> magic >> h->version;
  if (magic != "rbs-policy") return "not an rbs policy checkpoint (first line \"" + line + "\")";
  if (h->version != 1) {
    return "format version " + std::to_string(h->version) + " is not supported (expected 1)";
  }
  while (std::getline(in, line)) {
    if (line == "end") return "";
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "note") {
      h->note = line.size() > 5 ? line.substr(5) : "";
    } else if (key == "observation_size") {
      ls >> h->observation_size;
    } else if (key == "action_count") {
      ls >> h->action_count;
    } else if (key == "hidden") {
      for (long long w; ls >> w;) h->hidden.push_back(w);
    } else if (key == "activation") {
      ls >> h->activation;
    } else if (key == "normalizer_size") {
      ls >> h->normalizer_size;
    } else if (key == "actor_parameters") {
      ls >> h->actor_parameters;
    } else if (key == "critic_parameters") {
      ls >> h->critic_parameters;
    } else if (key == "payload_bytes") {
      ls >> h->payload_bytes;
    } else if (key == "checksum") {
      ls >> h->checksum;
    } else {
      return "unknown header field \"" + key + "\"";
    }
  }
  return "header has no \"end\" line";
}

std::string CheckHeader(const Header& h, PolicySpec* spec) {
  std::ostringstream bad;
  if (h.observation_size < 1 || h.observation_size > 1000000) {
    bad << "observation_size " << h.observation_size << " is not in [1, 1000000]; ";
  }
  if (h.action_count < 1 || h.action_count > 32) {
    bad << "action_count " << h.action_count << " is not in [1, 32]; ";
  }
  if (h.hidden.size() > 16) bad << "hidden has " << h.hidden.size() << " layers (max 16); ";
  for (long long w : h.hidden) {
    if (w < 1 || w > 65536) bad << "hidden width " << w << " is not in [1, 65536]; ";
  }
  if (h.activation != "tanh" && h.activation != "relu") {
    bad << "activation \"" << h.activation << "\" is not tanh or relu; ";
  }
  if (h.normalizer_size != 0 && h.normalizer_size != h.observation_size) {
    bad << "normalizer_size " << h.normalizer_size << " is neither 0 nor observation_size; ";
  }
  std::string problems = bad.str();
  if (!problems.empty()) return problems.substr(0, problems.size() - 2);
  spec->observation_size = static_cast<int>(h.observation_size);
  spec->action_count = static_cast<int>(h.action_count);
  spec->hidden.assign(h.hidden.begin(), h.hidden.end());
  spec->activation = h.activation == "tanh" ? Activation::kTanh : Activation::kRelu;
  spec->normalize_observations = h.normalizer_size > 0;
  return "";
}

}  // namespace

std::string LoadPolicy(const std::string& path, std::unique_ptr<ActorCritic>* out,
                       std::string* note) {
  if (std::error_code ec; std::filesystem::is_directory(path, ec)) {
    return "policy file \"" + path + "\" is a directory, not a file";
  }
  std::ifstream f(path, std::ios::binary);
  if (!f) return "cannot open policy file \"" + path + "\"";
  const std::string where = "policy file \"" + path + "\": ";
  Header h;
  if (std::string e = ParseHeader(f, &h); !e.empty()) return where + e;
  PolicySpec spec;
  if (std::string e = CheckHeader(h, &spec); !e.empty()) return where + e;
  auto policy = std::make_unique<ActorCritic>(spec);
  if (h.actor_parameters != policy->actor().ParameterCount() ||
      h.critic_parameters != policy->critic().ParameterCount()) {
    return where + "actor_parameters " + std::to_string(h.actor_parameters) +
           " / critic_parameters " + std::to_string(h.critic_parameters) +
           " do not match the sizes (expected " +
           std::to_string(policy->actor().ParameterCount()) + " / " +
           std::to_string(policy->critic().ParameterCount()) + ")";
  }
  const long long n_norm = h.normalizer_size > 0 ? 2 * h.normalizer_size + 1 : 0;
  const long long expected =
      (h.actor_parameters + h.critic_parameters + n_norm) * static_cast<long long>(sizeof(double));
  if (h.payload_bytes != expected) {
    return where + "payload_bytes " + std::to_string(h.payload_bytes) + " (expected " +
           std::to_string(expected) + ")";
  }
  std::string payload((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (static_cast<long long>(payload.size()) != expected) {
    return where + "truncated or oversized: " + std::to_string(payload.size()) +
           " payload bytes, expected " + std::to_string(expected);
  }
  std::ostringstream sum;
  sum << std::hex << Fnv1a(payload);
  if (sum.str() != h.checksum) {
    return where + "checksum " + h.checksum + " does not match the payload (" + sum.str() + ")";
  }
  Eigen::VectorXd all(expected / static_cast<long long>(sizeof(double)));
  std::memcpy(all.data(), payload.data(), payload.size());
  if (!all.allFinite()) return where + "parameters contain NaN or infinity";
  const int na = policy->actor().ParameterCount(), nc = policy->critic().ParameterCount();
  policy->actor().Parameters() = all.segment(0, na);
  policy->critic().Parameters() = all.segment(na, nc);
  if (h.normalizer_size > 0) {
    const int k = static_cast<int>(h.normalizer_size);
    const Eigen::VectorXd var = all.segment(na + nc + k, k);
    const double count = all(na + nc + 2 * k);
    if ((var.array() < 0.0).any() || count <= 0.0) {
      return where + "normalizer variance or count is negative";
    }
    policy->normalizer().Set(all.segment(na + nc, k), var, count);
  }
  if (note != nullptr) *note = h.note;
  *out = std::move(policy);
  return "";
}

}  // namespace rbs::rl
