#pragma once
// Experiment grids (rl.md, "Experiments"; `rbs experiment`): a JSON config expands into runs,
// settings x algorithms x seeds, each one `rbs train` process with its own folder under the
// grid's output folder. This library knows nothing of training: it writes command lines.
//
// The config (examples/experiments/*.json):
//
//   {
//     "name": "quick_single_agent",          // free text, shown by `rbs plot`
//     "env": "multi_task",                    // `rbs train --env` (default multi_task)
//     "steps": 60000,                         // `--steps` per run (per agent), > 0
//     "seeds": [1, 2, 3],                     // `--seed` of the runs, at least one, distinct
//     "algorithms": ["ppo", "ppo-rs"],        // `--algo` of the runs
//     "args": ["--verify-timeout", "2000"],   // more `rbs train` flags for every run
//     "settings": [                           // optional; default one setting "default"
//       {"name": "shared", "algorithms": ["ppo-rs"], "agents": 10,
//        "args": ["--shield", "shared"], "steps": 20000}
//     ]
//   }
//
// A setting may replace the algorithms and the steps, and adds flags and `--agents`. The run of
// (setting, algorithm, seed) has the id "<setting>/<algorithm>/seed-<seed>", which is also its
// folder. `--algo`, `--env`, `--steps`, `--seed`, `--out` and `--agents` are set by the grid and
// may not appear in "args".
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace rbs::experiment {

// Bad input (a config, a flag, an output folder that holds another grid): one line naming the
// file or key, the bad value and what is allowed.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Setting {
  std::string name = "default";        // [A-Za-z0-9_.-]+
  std::vector<std::string> algorithms; // empty: the grid's
  std::vector<std::string> args;       // `rbs train` flags added to the grid's
  int agents = 1;                      // `--agents` (1: a single-agent run)
  std::int64_t steps = 0;              // 0: the grid's
};

struct GridConfig {
  std::string name;
  std::string env = "multi_task";
  std::int64_t steps = 0;
  std::vector<std::uint64_t> seeds;
  std::vector<std::string> algorithms;
  std::vector<std::string> args;
  std::vector<Setting> settings;       // at least one after parsing
};

// One run of the grid.
struct RunSpec {
  std::string id;                      // "<setting>/<algo>/seed-<seed>", the folder
  std::string setting, algo, env;
  std::uint64_t seed = 0;
  std::int64_t steps = 0;              // per agent
  int agents = 1;
  std::vector<std::string> train_args; // what follows `rbs train`, without `--out`
};

// Parses and validates a config; `where` names it in messages ("quick.json"). Every problem
// throws InputError, e.g. `quick.json: "seeds" must be a non-empty array of integers >= 0`.
// `known_algorithms` (when not empty) lists the allowed algorithm names.
GridConfig ParseGridConfig(const std::string& text, const std::string& where,
                           const std::vector<std::string>& known_algorithms = {});
// Reads and parses a file (InputError when unreadable).
GridConfig LoadGridConfig(const std::string& path,
                          const std::vector<std::string>& known_algorithms = {});

// The runs in order: settings, then algorithms, then seeds.
std::vector<RunSpec> ExpandGrid(const GridConfig& config);

// The grid as JSON text (one run per line) for <out>/grid.json: resuming compares it.
std::string GridJson(const GridConfig& config, const std::vector<RunSpec>& runs);

// `s` quoted for a POSIX shell when it needs quoting ('a b' -> 'a b', it's -> 'it'\''s').
std::string ShellQuote(const std::string& s);

// argv as one shell command line.
std::string ShellCommand(const std::vector<std::string>& argv);

}  // namespace rbs::experiment
