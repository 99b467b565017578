#pragma once
// The Markdown summary of a grid folder (`rbs plot` writes it to plots/summary.md):
//   * single agent, per algorithm and task: final return, final mistake rate (the last point
//     of the figure-5 curves: moving average over `window` episodes at the last step),
//     cumulative mistakes; each as mean +- standard error over seeds;
//   * single agent, per algorithm over all tasks: the same, rules per run (PPO-RS: rules the
//     analyst added) and distinct rules over all runs, wall time per run;
//   * where the time goes: steps/s per process and the shares of wall time (run.txt);
//   * multi agent, per setting: final sum of returns, final joint mistake rate, cumulative
//     mistakes of all agents, incidents and the rules they added; the ratio of the cumulative
//     mistakes with individual shields to a shared one when both are there.
#include <string>
#include <vector>

#include "experiment/results.h"

namespace rbs::experiment {

std::string SummaryMarkdown(const std::vector<RunData>& runs, int window, int points);

// "12.3 ± 0.4" (`decimals` after the point; the error left out for one seed).
std::string MeanPlusMinus(const std::vector<double>& values, int decimals);

}  // namespace rbs::experiment
