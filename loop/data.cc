#include "loop/data.h"

#include <cstdlib>
#include <filesystem>

namespace rbs::loop {

std::string FindDataFile(const std::string& relative, const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  auto found = [&](const fs::path& p) { return fs::is_regular_file(p, ec); };
  if (!dir.empty() && found(fs::path(dir) / relative)) return (fs::path(dir) / relative).string();
  if (const char* env = std::getenv("RBS_DATA_DIR"); env != nullptr && *env != '\0') {
    if (found(fs::path(env) / relative)) return (fs::path(env) / relative).string();
  }
  if (found(fs::path("examples") / relative)) return (fs::path("examples") / relative).string();
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    for (fs::path d = exe.parent_path(); !d.empty(); d = d.parent_path()) {
      for (const char* sub : {"examples", "share/rbs"}) {
        if (found(d / sub / relative)) return (d / sub / relative).string();
      }
      if (d == d.root_path()) break;
    }
  }
  for (const char* d : {RBS_SOURCE_DATA_DIR, RBS_INSTALL_DATA_DIR}) {
    if (found(fs::path(d) / relative)) return (fs::path(d) / relative).string();
  }
  return "";
}

}  // namespace rbs::loop
