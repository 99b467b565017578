#pragma once
#include <string>

namespace rbs::rulebase {

// The version of the SQLite library linked at run time ("3.40.1").
std::string SqliteVersion();

}  // namespace rbs::rulebase
