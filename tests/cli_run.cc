#include "tests/cli_run.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace rbs::test {

void WriteFile(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int CountRules(const std::string& path) {
  std::ifstream in(path);
  int n = 0;
  for (std::string line; std::getline(in, line);) n += line.rfind("rule ", 0) == 0;
  return n;
}

std::string FreshTempDir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(RBS_TEST_TMP) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

CliResult RunRbs(const std::string& args, const std::string& cwd) {
  // One capture directory per test process: tests_cli and tests_safety run at the same time
  // under ctest -j and both use this file.
  static const std::string io_dir = FreshTempDir("cli_io-" + std::to_string(::getpid()));
  static int counter = 0;
  const std::string base = io_dir + "/" + std::to_string(counter++);
  const std::string out_path = base + ".out", err_path = base + ".err";
  std::string cmd;
  if (!cwd.empty()) cmd += "cd '" + cwd + "' && ";
  cmd += std::string("'") + RBS_BINARY + "' " + args + " >'" + out_path + "' 2>'" + err_path + "'";
  const int status = std::system(cmd.c_str());
  CliResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = Slurp(out_path);
  r.err = Slurp(err_path);
  return r;
}

}  // namespace rbs::test
