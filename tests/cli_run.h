#pragma once
// Runs the built `rbs` binary for the end-to-end tests.
#include <string>

namespace rbs::test {

struct CliResult {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

// Runs `rbs ARGS` (ARGS is passed through /bin/sh, so quote as in a shell) in `cwd`
// (empty: the current directory) and captures its output.
CliResult RunRbs(const std::string& args, const std::string& cwd = "");

// The number of rules in a .rules file (lines that start with "rule "), so that tests do not
// break when the expert library grows.
int CountRules(const std::string& path);

// Writes `text` to `path` byte for byte, replacing what was there.
void WriteFile(const std::string& path, const std::string& text);

// The whole content of a file ("" when it cannot be read).
std::string Slurp(const std::string& path);

// A fresh empty directory under the build tree for one test.
std::string FreshTempDir(const std::string& name);

}  // namespace rbs::test
