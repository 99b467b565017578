#include "rulebase/store_info.h"

#include <sqlite3.h>

namespace rbs::rulebase {

std::string SqliteVersion() { return sqlite3_libversion(); }

}  // namespace rbs::rulebase
