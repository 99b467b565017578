// End-to-end tests of the `rbs` command line (foundation: help, version, errors, exit codes).
#include <catch2/catch.hpp>

#include <sstream>
#include <vector>

#include "tests/cli_run.h"

using rbs::test::RunRbs;

TEST_CASE("rbs --help lists the subcommands and exits 0") {
  const auto r = RunRbs("--help");
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("usage: rbs <command>") != std::string::npos);
  CHECK(r.out.find("demo") != std::string::npos);
  CHECK(r.out.find("exit codes") != std::string::npos);
  CHECK(r.err.empty());
}

TEST_CASE("rbs --version names rbs, Z3, SQLite and Eigen") {
  const auto r = RunRbs("--version");
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("rbs 0.") == 0);
  CHECK(r.out.find("\nz3 4.") != std::string::npos);
  CHECK(r.out.find("\nsqlite 3.") != std::string::npos);
  CHECK(r.out.find("\neigen 3.") != std::string::npos);
}

TEST_CASE("an unknown command is one line on stderr and exit 2") {
  const auto r = RunRbs("nosuchcommand");
  CHECK(r.exit_code == 2);
  CHECK(r.out.empty());
  CHECK(r.err == "error: unknown command \"nosuchcommand\" (see rbs --help)\n");
}

TEST_CASE("a command of subcommands lists them on --help, and names a missing or bad one") {
  const std::vector<std::pair<std::string, std::string>> groups = {
      {"rule", "add, check, list, show, retire, export"},
      {"log", "import, stats, runs, show"},
      {"shield", "eval"},
      {"incident", "list, show, replay, render, explain"},
      {"sim", "run, replay, bench"}};
  for (const auto& [group, subs] : groups) {
    INFO(group);
    auto r = RunRbs(group + " --help");
    CHECK(r.exit_code == 0);
    CHECK(r.out.rfind("usage: rbs " + group + " <", 0) == 0);
    r = RunRbs(group + " nope");
    CHECK(r.exit_code == 2);
    CHECK(r.err == "error: unknown subcommand '" + group + " nope' (" + subs + ")\n");
    r = RunRbs(group);
    CHECK(r.exit_code == 2);
    CHECK(r.err == "error: rbs " + group + " needs a subcommand: " + subs + "\n");
  }
}

TEST_CASE("an unknown option is one line naming the option, without the usage text") {
  const auto r = RunRbs("version --bogus");
  CHECK(r.exit_code == 2);
  CHECK(r.err == "error: unknown option --bogus for 'rbs version' (see rbs version --help)\n");
  CHECK(r.out.empty());
}

namespace {

// The names listed in the indented lines that follow `heading` in `text`.
std::vector<std::string> ListedNames(const std::string& text, const std::string& heading) {
  std::vector<std::string> names;
  const auto at = text.find(heading);
  if (at == std::string::npos) return names;
  std::istringstream lines(text.substr(at));
  std::string line;
  std::getline(lines, line);
  while (std::getline(lines, line) && line.rfind("  ", 0) == 0) {
    names.push_back(line.substr(2, line.find(' ', 2) - 2));
  }
  return names;
}

}  // namespace

TEST_CASE("every subcommand has --help with an options table") {
  const auto top = RunRbs("--help");
  REQUIRE(top.exit_code == 0);
  const auto commands = ListedNames(top.out, "commands:");
  CHECK(commands.size() >= 10);
  for (const std::string& name : commands) {
    const auto r = RunRbs(name + " --help");
    INFO(name);
    CHECK(r.exit_code == 0);
    CHECK(r.err.empty());
    CHECK(r.out.find("usage: rbs " + name) != std::string::npos);
    CHECK(r.out.find("options:") != std::string::npos);
    // A command with subcommands: each of them has its own table of options and defaults.
    for (const std::string& sub : ListedNames(r.out, "subcommands:")) {
      const auto s = RunRbs(name + " " + sub + " --help");
      INFO(name + " " + sub);
      CHECK(s.exit_code == 0);
      CHECK(s.out.find("usage: rbs " + name + " " + sub) != std::string::npos);
      CHECK(s.out.find("default") != std::string::npos);
    }
  }
}

TEST_CASE("rbs with no command prints the help and exits 2") {
  const auto r = RunRbs("");
  CHECK(r.exit_code == 2);
  CHECK(r.out.find("usage: rbs <command>") != std::string::npos);
}
