#pragma once
// A small declarative command-line parser for the `rbs` subcommands.
//
//   Options opts("rbs sim run", "Run episodes of a driving task.");
//   opts.Flag("task", "highway", "task name");
//   opts.Flag("episodes", "10", "number of episodes");
//   opts.Switch("json", "print JSON");
//   if (!opts.Parse(argc, argv)) return kOk;        // --help was printed
//   int episodes = opts.GetInt("episodes", 1, 1000000);
//
// Flags are `--name value` or `--name=value`; switches are `--name`. Every problem throws
// UsageError with a one-line message naming the flag and the bad value; main() prints it as
// `error: ...` and exits with kUsage, without dumping the usage text.
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "loop/errors.h"

namespace rbs::cli {

// Exit codes, documented in the README.
enum ExitCode : int {
  kOk = 0,        // the command ran and the answer is yes
  kNo = 1,        // the command ran and the answer is "no" (a rule rejected, a check failed)
  kUsage = 2,     // usage or input error (bad flag, bad file, bad rule text)
  kInternal = 3,  // internal failure (a bug, an I/O failure)
};

// Bad flags or bad input: exit code kUsage. The message has no "error: " prefix. The loop
// library's input errors are the same type.
using UsageError = loop::InputError;

// The command ran and the answer is "no": exit code kNo (for code that must unwind).
class NoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Options {
 public:
  // `command` is the full command path shown in help ("rbs rule add"); `summary` one line.
  Options(std::string command, std::string summary);

  // A flag that takes a value; `default_value` empty means "no default" (optional flag).
  void Flag(const std::string& name, const std::string& default_value, const std::string& help);
  // A flag that must be given.
  void Required(const std::string& name, const std::string& help);
  // A boolean switch, false unless given.
  void Switch(const std::string& name, const std::string& help);
  // A positional argument (in order); `required` positionals must be present.
  void Positional(const std::string& name, const std::string& help, bool required = true);
  // Free text appended to --help (examples, notes).
  void Epilog(const std::string& text);

  // Parses argv[first..argc). Returns false when --help/-h was given (help already printed).
  bool Parse(int argc, char** argv, int first = 1);

  bool Has(const std::string& name) const;      // flag given explicitly, or switch set
  std::string Get(const std::string& name) const;  // value or default
  std::int64_t GetInt(const std::string& name, std::int64_t min, std::int64_t max) const;
  std::uint64_t GetSeed(const std::string& name) const;  // any unsigned 64-bit integer
  double GetDouble(const std::string& name, double min, double max) const;
  // Value must be one of `choices`; the error lists them.
  std::string GetChoice(const std::string& name, const std::vector<std::string>& choices) const;
  std::string Positional(int index) const;       // "" when absent
  int PositionalCount() const { return static_cast<int>(positional_values_.size()); }

  std::string Help() const;

 private:
  struct Spec {
    std::string name, default_value, help;
    bool is_switch = false, required = false;
  };
  struct PositionalSpec {
    std::string name, help;
    bool required = true;
  };
  const Spec* Find(const std::string& name) const;

  std::string command_, summary_, epilog_;
  std::vector<Spec> specs_;
  std::vector<PositionalSpec> positional_specs_;
  std::vector<std::pair<std::string, std::string>> values_;  // explicitly given flags
  std::vector<std::string> positional_values_;
};

// A command made of subcommands ("rbs rule add|check|..."): dispatches on argv[1] to the
// subcommand's function (called with the same argc/argv). `--help` prints the list of
// subcommands and `notes` (shared options, examples); a missing or unknown subcommand is a
// UsageError that lists the valid ones.
struct Subcommand {
  std::string name, usage, summary;  // usage: what follows the name in the list ("FILE")
  int (*run)(int argc, char** argv);
};
int RunGroup(const std::string& command, const std::vector<Subcommand>& subcommands,
             const std::string& notes, int argc, char** argv);

}  // namespace rbs::cli
