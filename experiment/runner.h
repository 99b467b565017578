#pragma once
// Runs the runs of a grid (experiment/grid.h) as separate `rbs train` processes, at most `jobs`
// at a time, and resumes an interrupted grid.
//
// A run's folder <out>/<id>/ holds what `rbs train --out` writes (episodes.csv, run.txt, ...),
// plus:
//   command.txt  the command line of the run (one shell command)
//   log.txt      the process's stdout and stderr
//   done.json    the completion marker: written (to a temporary name, then renamed, so it is
//                never half there) after the process exited with status 0. It holds the run's
//                id, setting, algorithm, seed, steps, agents, env, command, seconds, finish time.
//   failed.json  the same for a run whose process failed (exit status or signal).
// A folder without done.json is unfinished (interrupted, half-written or failed): resuming
// deletes it and runs it again; a folder with done.json is kept as it is. A child process dies
// with the runner (Linux PR_SET_PDEATHSIG), so killing the runner leaves no orphan writing
// into a folder that a resumed grid is about to redo.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "experiment/grid.h"

namespace rbs::experiment {

enum class RunState { kMissing, kUnfinished, kFailed, kDone };
// The state of <out>/<id>/ as described above.
RunState StateOf(const std::string& run_dir);

struct RunResult {
  RunSpec spec;
  bool ok = false;
  int exit_code = 0;          // the process's exit status; 128 + n for signal n
  double seconds = 0;         // wall time
  double cpu_seconds = 0;     // user + system CPU time of the process and its threads
  std::string command;        // the shell command (command.txt)
  std::string log_path;       // <out>/<id>/log.txt
};

// The overall progress: TrainProgress of all the runs together.
struct GridProgress {
  int runs = 0;               // in the grid
  int kept = 0;               // finished before this invocation (resumed)
  int done = 0;               // finished now (ok), kept included
  int failed = 0;
  int running = 0;
  std::int64_t total_steps = 0;  // agent-steps of the whole grid (steps x agents)
  std::int64_t steps = 0;        // agent-steps done: finished runs plus the running runs' share
  double elapsed = 0;            // seconds since the start of this invocation
  double eta = -1;               // seconds left (-1: not known yet)
  bool last = false;
};

struct RunnerOptions {
  std::string rbs_binary;     // the `rbs` executable the runs call
  std::string out_dir;        // the grid's folder
  int jobs = 1;               // processes at a time, >= 1
  // Called about once a second and once at the end (from the calling thread).
  std::function<void(const GridProgress&)> on_progress;
  // Called when a run ends (ok or not), from the calling thread.
  std::function<void(const RunResult&)> on_run_end;
};

struct GridReport {
  int runs = 0, kept = 0, ran = 0, failed = 0;
  double seconds = 0;
  std::vector<RunResult> failures;
};

// The argv of one run: rbs_binary, "train", the run's args, "--out", <out>/<id>.
std::vector<std::string> RunArgv(const RunSpec& run, const RunnerOptions& options);

// Runs every run of `runs` that is not done (a kept run is not touched); unfinished folders are
// deleted first. Returns when all have ended. Throws std::runtime_error on a failure of the
// runner itself (cannot fork, cannot write the folder).
GridReport RunGrid(const std::vector<RunSpec>& runs, const RunnerOptions& options);

// Agent-steps a running run has done so far, from its progress.csv file(s) (0 when none).
std::int64_t StepsSoFar(const std::string& run_dir, int agents);

}  // namespace rbs::experiment
