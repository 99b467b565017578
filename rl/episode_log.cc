#include "rl/episode_log.h"

#include <cinttypes>
#include <fstream>

namespace rbs::rl {

EpisodeCsv::~EpisodeCsv() {
  if (file_ != nullptr) std::fclose(file_);
}

std::string EpisodeCsv::Open(const std::string& path) {
  if (file_ != nullptr) std::fclose(file_);
  file_ = std::fopen(path.c_str(), "w");
  if (file_ == nullptr) return "cannot open \"" + path + "\" for writing";
  std::fprintf(file_, "%s\n", kEpisodeCsvHeader);
  return "";
}

void EpisodeCsv::Write(const RunLabel& label, const EpisodeRecord& r,
                       const std::string& task_name) {
  if (file_ == nullptr) return;
  std::fprintf(file_,
               "%s,%s,%" PRIu64 ",%s,%" PRId64 ",%.17g,%.17g,%d,%d,%d,%" PRId64 ",%" PRIu64
               ",%d\n",
               label.agent.c_str(), label.algorithm.c_str(), label.seed, task_name.c_str(),
               r.step, r.episode_return, r.cost, r.length, r.active_rules, r.env_index,
               r.episode, r.episode_seed, r.terminated ? 1 : 0);
}

void EpisodeCsv::Flush() {
  if (file_ != nullptr) std::fflush(file_);
}

std::string WriteTextFile(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::trunc);
  if (!f) return "cannot open \"" + path + "\" for writing";
  f << text;
  f.close();
  if (!f) return "write to \"" + path + "\" failed";
  return "";
}

WindowSummary Summarize(const std::vector<EpisodeRecord>& episodes, std::int64_t from_step,
                        std::int64_t to_step) {
  WindowSummary s;
  double crashes = 0, ret = 0;
  for (const EpisodeRecord& e : episodes) {
    if (e.step < from_step || e.step >= to_step) continue;
    ++s.episodes;
    crashes += e.cost > 0 ? 1 : 0;
    ret += e.episode_return;
  }
  if (s.episodes > 0) {
    s.crash_rate = crashes / s.episodes;
    s.mean_return = ret / s.episodes;
  }
  return s;
}

}  // namespace rbs::rl
