// The `rbs` binary: git-style subcommands registered in cli/commands.cc.
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "cli/args.h"
#include "cli/commands.h"

namespace {

void PrintTopHelp() {
  std::printf(
      "rbs: a rule-based safety shield for learning agents\n\n"
      "usage: rbs <command> [options]    (rbs <command> --help for its options)\n\n"
      "commands:\n");
  for (const rbs::cli::Command& c : rbs::cli::Commands()) {
    std::printf("  %-12s %s\n", c.name, c.summary);
  }
  std::printf(
      "\nglobal options:\n  --help       show this help\n  --version    print versions\n"
      "\nexit codes: 0 ok, 1 the answer is no (rule rejected, check failed),\n"
      "            2 usage or input error, 3 internal failure\n");
}

}  // namespace

int main(int argc, char** argv) {
  using namespace rbs::cli;
  if (argc < 2) {
    PrintTopHelp();
    return kUsage;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    PrintTopHelp();
    return kOk;
  }
  if (name == "--version") {
    std::fputs(VersionText().c_str(), stdout);
    return kOk;
  }
  for (const Command& c : Commands()) {
    if (name != c.name) continue;
    try {
      return c.run(argc - 1, argv + 1);
    } catch (const UsageError& e) {
      std::fprintf(stderr, "error: %s\n", e.what());
      return kUsage;
    } catch (const NoError& e) {
      std::fprintf(stderr, "error: %s\n", e.what());
      return kNo;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "error: internal failure in 'rbs %s': %s\n", c.name, e.what());
      return kInternal;
    }
  }
  std::fprintf(stderr, "error: unknown command \"%s\" (see rbs --help)\n", name.c_str());
  return kUsage;
}
