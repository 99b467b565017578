#pragma once
// The tabular ShieldPPO shield (the discrete ShieldPPO of the 2022 arXiv paper; the authors'
// repository has no tabular version, safe-rl.md section 1.6): an exact table of the
// (observation, action) pairs that ended in a catastrophe. On an incident the last
// observation and the action taken in it are entered; Forbidden(obs) forbids every action
// entered for an observation that matches `obs`.
//
// Matching: with `resolution` = 0 (the default) two observations match when every feature is
// bit-for-bit equal (-0.0 and 0.0 are the same); with `resolution` > 0 each feature is first
// rounded to the nearest multiple of `resolution` (a grid in the observation's units, the same
// for every feature). In a continuous domain such as highway an exact table almost never
// fires again (the paper's point): TabularShieldStats counts the lookups and the hits so a run
// can show it.
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "rl/shield.h"

namespace rbs::rl {

struct TabularShieldConfig {
  double resolution = 0.0;  // 0: exact match; > 0: grid step of every feature
  std::vector<std::string> Validate() const;
};

struct TabularShieldStats {
  std::int64_t lookups = 0;  // Forbidden() calls
  std::int64_t hits = 0;     // lookups that matched an entry (some action forbidden)
  int entries = 0;           // distinct (observation, action) pairs
};

class TabularShield : public Shield {
 public:
  explicit TabularShield(TabularShieldConfig config = {});

  // Enters (observation, action) as a mistake; returns true when it was new.
  bool Add(std::span<const double> obs, int action);

  std::uint32_t Forbidden(std::span<const double> obs) override;
  // Enters the incident's last (observation, action); returns 1 when it was new, else 0.
  int OnIncident(const Incident& incident) override;
  // Number of (observation, action) entries.
  int ActiveRuleCount() const override { return stats_.entries; }

  const TabularShieldStats& stats() const { return stats_; }

 private:
  std::vector<std::int64_t> Key(std::span<const double> obs) const;
  struct KeyHash {
    std::size_t operator()(const std::vector<std::int64_t>& k) const;
  };

  TabularShieldConfig config_;
  std::unordered_map<std::vector<std::int64_t>, std::uint32_t, KeyHash> table_;
  TabularShieldStats stats_;
};

}  // namespace rbs::rl
