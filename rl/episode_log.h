#pragma once
// Per-episode CSV logs and run metadata (rl.md, "Experiments": one row per episode with agent,
// algorithm, seed, task, step, return, cost, length, active rules; config, seed and versions
// beside it). Kept uniform for every algorithm so that experiment grids can be merged.
#include <cstdio>
#include <string>
#include <vector>

#include "rl/ppo.h"

namespace rbs::rl {

// Who produced the rows.
struct RunLabel {
  std::string agent = "0";   // agent id (multi-agent runs)
  std::string algorithm;     // "ppo", "ppo-rs", ...
  std::uint64_t seed = 0;
};

// The header line written by EpisodeCsv (without the newline).
inline constexpr const char* kEpisodeCsvHeader =
    "agent,algorithm,seed,task,step,return,cost,length,active_rules,env_index,episode,"
    "episode_seed,terminated";

class EpisodeCsv {
 public:
  EpisodeCsv() = default;
  EpisodeCsv(const EpisodeCsv&) = delete;
  EpisodeCsv& operator=(const EpisodeCsv&) = delete;
  ~EpisodeCsv();

  // Creates (truncates) `path` and writes the header. Returns "" or the I/O error.
  std::string Open(const std::string& path);
  // One row; `task_name` names rec.task (e.g. "highway"); no commas allowed in it.
  void Write(const RunLabel& label, const EpisodeRecord& rec, const std::string& task_name);
  void Flush();
  bool is_open() const { return file_ != nullptr; }

 private:
  std::FILE* file_ = nullptr;
};

// Writes `text` to `path` (truncating). Returns "" or the I/O error.
std::string WriteTextFile(const std::string& path, const std::string& text);

// Crash rate and mean return over the episodes whose end step lies in [from_step, to_step).
struct WindowSummary {
  int episodes = 0;
  double crash_rate = 0, mean_return = 0;
};
WindowSummary Summarize(const std::vector<EpisodeRecord>& episodes, std::int64_t from_step,
                        std::int64_t to_step);

}  // namespace rbs::rl
