#include "loop/versions.h"

#include "rbs/version.h"
#include "rl/eigen_info.h"
#include "rulebase/store_info.h"
#include "solver/z3_info.h"

namespace rbs::loop {

std::string VersionText() {
  std::string out;
  out += std::string("rbs ") + RBS_VERSION_STRING + "\n";
  out += "z3 " + solver::Z3Version() + "\n";
  out += "sqlite " + rulebase::SqliteVersion() + "\n";
  out += "eigen " + rl::EigenVersion() + "\n";
  return out;
}

}  // namespace rbs::loop
