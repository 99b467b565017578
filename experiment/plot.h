#pragma once
// `rbs plot`: the paper's figures from the finished runs of a grid folder, drawn by gnuplot
// (Debian's gnuplot-nox: pngcairo and svg terminals), and a Markdown summary table.
//
// Written into `out_dir` (default <grid>/plots/):
//   figure5.png/.svg     single agent, per task: mean episodic return (top row) and mistake
//                        rate (bottom row) against training steps; one line per algorithm,
//                        mean over seeds with a band of +-1 standard error; moving average over
//                        `window` episodes
//   cumulative.png/.svg  single agent: cumulative mistakes (all tasks) and active rules (the
//                        rule-based algorithms) against steps
//   figure6.png/.svg     multi agent: sum of the agents' returns, joint mistake rate (mean of
//                        the agents' rates) and cumulative mistakes of all agents, per setting
//                        (the sharing modes), against steps per agent
//   figure3.png/.svg     mistakes per class (the analyst's incidents) and rule activations per
//                        rule (times a rule forbade an action), summed over the PPO-RS runs
//   summary.md           the tables (experiment/summary.h)
//   data/*.dat, *.gp     the numbers plotted and the gnuplot scripts (rerun by hand to restyle)
// A figure whose runs are absent (no multi-agent run, no PPO-RS run) is not drawn; the report
// says so. Lines differ by colour, dash pattern and marker, so they stay apart in grey.
#include <string>
#include <vector>

#include "experiment/results.h"

namespace rbs::experiment {

struct PlotOptions {
  std::string out_dir;           // where the files go (created)
  std::string gnuplot = "gnuplot";
  int points = 100;              // x positions per curve
  int window = 50;               // moving average, episodes
};

struct PlotReport {
  std::vector<std::string> files;  // images and summary.md written
  std::vector<std::string> notes;  // figures not drawn and why
};

// Draws everything for `runs`. Throws InputError when gnuplot is missing, std::runtime_error
// when it fails (naming its log, <out>/gnuplot.log).
PlotReport MakePlots(const std::vector<RunData>& runs, const PlotOptions& options);

}  // namespace rbs::experiment
