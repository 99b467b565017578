#pragma once
// Versions of rbs and of the libraries it links, as written into every run's run.txt.
#include <string>

namespace rbs::loop {

// "rbs 0.1.0\nz3 4.8.12.0\nsqlite 3.40.1\neigen 3.4.0\n" (one "name version" per line).
std::string VersionText();

}  // namespace rbs::loop
