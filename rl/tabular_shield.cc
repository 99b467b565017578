#include "rl/tabular_shield.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <sstream>

namespace rbs::rl {

std::vector<std::string> TabularShieldConfig::Validate() const {
  std::vector<std::string> bad;
  if (!(resolution >= 0) || !std::isfinite(resolution)) {
    std::ostringstream s;
    s << "resolution: " << resolution << " must be a finite number >= 0 (0 = exact match)";
    bad.push_back(s.str());
  }
  return bad;
}

TabularShield::TabularShield(TabularShieldConfig config) : config_(config) {}

std::vector<std::int64_t> TabularShield::Key(std::span<const double> obs) const {
  std::vector<std::int64_t> key(obs.size());
  for (size_t i = 0; i < obs.size(); ++i) {
    if (config_.resolution > 0) {
      key[i] = static_cast<std::int64_t>(std::llround(obs[i] / config_.resolution));
    } else {
      const double v = obs[i] == 0.0 ? 0.0 : obs[i];  // -0.0 == 0.0
      std::memcpy(&key[i], &v, sizeof v);
    }
  }
  return key;
}

std::size_t TabularShield::KeyHash::operator()(const std::vector<std::int64_t>& k) const {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a over the 64-bit words
  for (std::int64_t w : k) {
    h ^= static_cast<std::uint64_t>(w);
    h *= 1099511628211ull;
  }
  return static_cast<std::size_t>(h);
}

bool TabularShield::Add(std::span<const double> obs, int action) {
  std::uint32_t& mask = table_[Key(obs)];
  const std::uint32_t bit = 1u << action;
  if (mask & bit) return false;
  mask |= bit;
  ++stats_.entries;
  return true;
}

std::uint32_t TabularShield::Forbidden(std::span<const double> obs) {
  ++stats_.lookups;
  if (table_.empty()) return 0;
  const auto it = table_.find(Key(obs));
  if (it == table_.end()) return 0;
  ++stats_.hits;
  return it->second;
}

int TabularShield::OnIncident(const Incident& incident) {
  if (incident.actions.empty() || incident.observations.empty()) return 0;
  return Add(incident.observations.back(), incident.actions.back()) ? 1 : 0;
}

}  // namespace rbs::rl
