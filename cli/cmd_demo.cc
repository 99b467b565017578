#include <cstdio>

#include "cli/args.h"
#include "cli/commands.h"

namespace rbs::cli {

// Until the training issue lands, the demo runs what exists and says so plainly.
int RunDemo(int argc, char** argv) {
  Options opts("rbs demo", "a short end-to-end PPO-RS run on a fresh embedded SQLite database");
  if (!opts.Parse(argc, argv)) return kOk;
  std::fputs(VersionText().c_str(), stdout);
  std::puts(
      "demo: only the foundation is built so far (build, command line, layering checks);\n"
      "      no simulation, rule verification or training was run.");
  return kOk;
}

}  // namespace rbs::cli
