// `rbs plot`: the paper's figures and a summary table from a grid folder (experiment/plot.h).
#include <cstdio>
#include <filesystem>

#include "cli/args.h"
#include "cli/commands.h"
#include "experiment/plot.h"
#include "experiment/results.h"

namespace rbs::cli {

int RunPlot(int argc, char** argv) {
  Options opts("rbs plot", "draw figures 3, 5 and 6 and a summary table from a grid folder");
  opts.Positional("DIR", "a folder written by rbs experiment (its finished runs are read)");
  opts.Flag("out", "", "where the figures go (default: DIR/plots)");
  opts.Flag("window", "50", "moving average over this many episodes");
  opts.Flag("points", "100", "points per curve (evenly spaced training steps)");
  opts.Flag("gnuplot", "gnuplot", "the gnuplot program");
  opts.Epilog(
      "Writes figure5 (per task: return and mistake rate against steps, one line per\n"
      "algorithm, mean +- standard error over seeds), cumulative (mistakes and rules against\n"
      "steps), figure6 (multi agent: the sharing modes), figure3 (mistakes per class, rule\n"
      "activations per rule), each as .png and .svg, and summary.md (the tables); data/ holds\n"
      "the plotted numbers and the gnuplot scripts. Runs without done.json are left out.\n"
      "Example: rbs plot runs/quick && xdg-open runs/quick/plots/figure5.png");
  if (!opts.Parse(argc, argv)) return kOk;
  const std::string dir = opts.Positional(0);
  experiment::PlotOptions o;
  o.out_dir = opts.Get("out").empty() ? dir + "/plots" : opts.Get("out");
  o.window = static_cast<int>(opts.GetInt("window", 1, 100000));
  o.points = static_cast<int>(opts.GetInt("points", 2, 100000));
  o.gnuplot = opts.Get("gnuplot");
  std::vector<std::string> skipped;
  experiment::PlotReport report;
  size_t runs = 0;
  try {
    const std::vector<experiment::RunData> data = experiment::LoadRuns(dir, &skipped);
    runs = data.size();
    report = experiment::MakePlots(data, o);
  } catch (const ::rbs::experiment::InputError& e) {
    throw UsageError(e.what());
  }
  std::printf("%zu finished runs read from %s", runs, dir.c_str());
  if (!skipped.empty()) std::printf(" (%zu unfinished left out)", skipped.size());
  std::printf("\n");
  for (const std::string& f : report.files) std::printf("wrote %s\n", f.c_str());
  for (const std::string& n : report.notes) std::printf("not drawn: %s\n", n.c_str());
  return kOk;
}

}  // namespace rbs::cli
