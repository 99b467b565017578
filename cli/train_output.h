#pragma once
// What `rbs train` and `rbs demo` print about a training run (loop/training_session.h): the live
// progress line on stderr and the summary tables on stdout.
#include <chrono>
#include <string>

#include "loop/training_session.h"

namespace rbs::cli {

// "42s", "3m05s", "1h02m"; "?" for a negative or unknown duration.
std::string FormatDuration(double seconds);

// The summary table printed by `rbs train` (stdout).
std::string FormatSummary(const loop::TrainSummary& summary);

// The table printed by `rbs train --agents K`: one row per agent and the totals (cumulative
// catastrophes, sum of mean returns), as in the paper's figure 6.
std::string FormatMultiSummary(const loop::MultiSummary& summary);

// The live progress line, for TrainOptions::on_progress. On a terminal it is redrawn in place
// (at most every 0.25 s); otherwise one line per 10% of the steps.
class ProgressLine {
 public:
  ProgressLine();
  void operator()(const loop::TrainProgress& p);

 private:
  void Single(const loop::TrainProgress& p);
  void Multi(const loop::TrainProgress& p);

  bool tty_;
  double next_percent_ = 10.0;
  std::chrono::steady_clock::time_point last_draw_{};
  std::int64_t printed_ = -1;
};

// The expert rule library: `flag` when not empty, else the data file rules/highway.rules
// (loop::FindDataFile); "" when not found.
std::string FindLibrary(const std::string& flag);

}  // namespace rbs::cli
