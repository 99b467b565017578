#include <cstdio>

#include "cli/args.h"
#include "cli/commands.h"
#include "rbs/version.h"
#include "rl/eigen_info.h"
#include "rulebase/store_info.h"
#include "solver/z3_info.h"

namespace rbs::cli {

std::string VersionText() {
  std::string out;
  out += std::string("rbs ") + RBS_VERSION_STRING + "\n";
  out += "z3 " + solver::Z3Version() + "\n";
  out += "sqlite " + rulebase::SqliteVersion() + "\n";
  out += "eigen " + rl::EigenVersion() + "\n";
  return out;
}

int RunVersion(int argc, char** argv) {
  Options opts("rbs version", "print the versions of rbs and of the libraries it links");
  if (!opts.Parse(argc, argv)) return kOk;
  std::fputs(VersionText().c_str(), stdout);
  return kOk;
}

}  // namespace rbs::cli
