#include <cstdio>

#include "cli/args.h"
#include "cli/commands.h"

namespace rbs::cli {

int RunVersion(int argc, char** argv) {
  Options opts("rbs version", "print the versions of rbs and of the libraries it links");
  if (!opts.Parse(argc, argv)) return kOk;
  std::fputs(VersionText().c_str(), stdout);
  return kOk;
}

}  // namespace rbs::cli
