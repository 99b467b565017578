// `rbs demo`: what `make demo` runs (cli/training_session.h does the work).
#include <cstdio>

#include "cli/args.h"
#include "cli/commands.h"
#include "cli/training_session.h"

namespace rbs::cli {

// Until the simulator and rule base are wired in, the demo runs what exists and says so.
int RunDemo(int argc, char** argv) {
  Options opts("rbs demo", "a short end-to-end PPO-RS run on a fresh embedded SQLite database");
  opts.Flag("out", "demo-out", "output directory (replaced)");
  opts.Flag("steps", "100000", "training steps");
  if (!opts.Parse(argc, argv)) return kOk;
  std::fputs(VersionText().c_str(), stdout);
  TrainOptions o;
  o.algo = "ppo";
  o.env = "cartpole";
  o.steps = opts.GetInt("steps", 512, INT64_MAX);
  o.seed = 1;
  o.out = opts.Get("out");
  o.command_line = "rbs demo";
  std::puts(
      "demo: the highway simulator and the rule base are not wired into training yet, so this\n"
      "      demo trains plain PPO on CartPole-v1 (no shield, no rules, no audit).");
  const TrainSummary s = RunTraining(o);
  std::fputs(FormatSummary(s).c_str(), stdout);
  return kOk;
}

}  // namespace rbs::cli
