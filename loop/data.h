#pragma once
// rbs's data files: the expert rule library (rules/highway.rules), the highway schema
// (schemas/highway.json) and example configs (configs/...). In the source tree they are under
// examples/; an installation has them under <prefix>/share/rbs/.
#include <string>

namespace rbs::loop {

// The path of data file `relative` ("rules/highway.rules"), or "" when none is found. Looks, in
// order, in:
//   1. `dir`, when not empty (a consumer of the installed package passes ${rbs_DATA_DIR});
//   2. $RBS_DATA_DIR, when set;
//   3. ./examples/ (the source tree as the working directory);
//   4. next to the running binary and in each directory above it: examples/ (a build tree in
//      the source tree) and share/rbs/ (an installed <prefix>/bin/rbs finds <prefix>/share/rbs);
//   5. the examples/ of the source tree this library was built from, then the share/rbs of the
//      install prefix it was configured with.
std::string FindDataFile(const std::string& relative, const std::string& dir = "");

}  // namespace rbs::loop
