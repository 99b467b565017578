// `rbs experiment`: a grid of `rbs train` runs over K cores (experiment/grid.h, runner.h).
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli/args.h"
#include "cli/commands.h"
#include "cli/train_output.h"
#include "experiment/grid.h"
#include "experiment/runner.h"
#include "loop/training_session.h"

namespace rbs::cli {
namespace {

namespace fs = std::filesystem;
namespace ex = rbs::experiment;

std::string ReadAll(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::string Steps(double v) {
  char buf[32];
  if (v >= 1e6) {
    std::snprintf(buf, sizeof buf, "%.2fM", v / 1e6);
  } else if (v >= 1e3) {
    std::snprintf(buf, sizeof buf, "%.0fk", v / 1e3);
  } else {
    std::snprintf(buf, sizeof buf, "%.0f", v);
  }
  return buf;
}

// The one overall progress line (stderr): redrawn on a terminal, else printed when a run ends
// and at least once a minute.
class GridProgressLine {
 public:
  GridProgressLine() : tty_(isatty(STDERR_FILENO) == 1) {}
  void operator()(const ex::GridProgress& p) {
    const auto now = std::chrono::steady_clock::now();
    const bool changed = p.done + p.failed != last_ended_;
    if (!tty_ && !p.last && !changed && now - last_ < std::chrono::seconds(60)) return;
    last_ = now;
    last_ended_ = p.done + p.failed;
    const double pct = p.total_steps > 0 ? 100.0 * p.steps / p.total_steps : 100.0;
    std::fprintf(stderr,
                 "%sgrid: %d/%d runs done (%d kept), %d running, %d failed  steps %s/%s (%.0f%%)"
                 "  elapsed %s  ETA %s%s",
                 tty_ ? "\r\033[K" : "", p.done, p.runs, p.kept, p.running, p.failed,
                 Steps(p.steps).c_str(), Steps(p.total_steps).c_str(), pct,
                 FormatDuration(p.elapsed).c_str(), FormatDuration(p.eta).c_str(),
                 tty_ && !p.last ? "" : "\n");
    std::fflush(stderr);
  }
  // Before other output: end the redrawn line.
  void Break() {
    if (tty_) std::fputs("\r\033[K", stderr);
  }

 private:
  bool tty_;
  std::chrono::steady_clock::time_point last_{};
  int last_ended_ = -1;
};

std::string LastLine(const std::string& path) {
  std::ifstream f(path);
  std::string line, last;
  while (std::getline(f, line)) {
    const size_t cr = line.rfind('\r');
    if (cr != std::string::npos) line = line.substr(cr + 1);
    if (!line.empty()) last = line;
  }
  return last;
}

void PrintFailure(const ex::RunResult& r) {
  std::fprintf(stderr, "run %s failed (exit %d): %s\n  log: %s\n  last line: %s\n",
               r.spec.id.c_str(), r.exit_code, r.command.c_str(), r.log_path.c_str(),
               LastLine(r.log_path).c_str());
}

// Takes <out>/.lock for the life of the process, so that two runners never share a folder.
void LockGrid(const std::string& out) {
  const std::string path = out + "/.lock";
  const int fd = open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error("cannot open " + path);
  if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
    throw UsageError("--out " + out + ": another rbs experiment is running on this grid");
  }
  // The descriptor stays open (and the lock held) until the process exits.
}

// Checks <out>/grid.json against this grid and writes it when absent.
void PrepareFolder(const std::string& out, const std::string& config, const std::string& grid,
                   bool resume, bool single_run) {
  std::error_code ec;
  const std::string path = out + "/grid.json";
  if (fs::exists(path, ec)) {
    if (ReadAll(path) != grid) {
      throw UsageError("--out " + out + " holds another grid (its grid.json differs from what " +
                       config + " gives); choose another --out");
    }
    if (!resume && !single_run) {
      throw UsageError("--out " + out + " already holds this grid; pass --resume to continue "
                       "it (finished runs are kept) or choose another --out");
    }
    return;
  }
  if (fs::exists(out, ec) && !fs::is_empty(out, ec) && !single_run) {
    throw UsageError("--out " + out + " is not empty and holds no grid (no grid.json)");
  }
  fs::create_directories(out, ec);
  if (ec) throw UsageError("--out: cannot create \"" + out + "\": " + ec.message());
  const std::string tmp = path + ".tmp." + std::to_string(getpid());
  {
    std::ofstream f(tmp);
    f << grid;
    if (!f) throw std::runtime_error("cannot write " + tmp);
  }
  fs::rename(tmp, path, ec);
  if (ec) throw std::runtime_error("cannot write " + path + ": " + ec.message());
}

}  // namespace

int RunExperiment(int argc, char** argv) {
  Options opts("rbs experiment",
               "run a grid of training runs (algorithms x seeds x settings) over K cores");
  opts.Positional("CONFIG", "the grid (JSON; examples/experiments/*.json)");
  opts.Flag("out", "", "the grid's folder, one sub-folder per run (default: runs/<CONFIG's "
                      "file name without .json>)");
  opts.Flag("jobs", "1", "runs at a time (separate processes; at most the cores)");
  opts.Switch("resume", "continue an interrupted grid in --out: finished runs are kept, "
                        "unfinished ones deleted and run again");
  opts.Switch("print-commands", "print the runs still to do as shell commands (one per line) "
                                "instead of running them");
  opts.Flag("run", "", "run only the run with this id (what --print-commands prints)");
  opts.Epilog(
      "Each run is `rbs train ... --out <out>/<setting>/<algo>/seed-<S>`; its folder gets\n"
      "command.txt, log.txt (the run's output) and, when it has ended well, done.json (the\n"
      "completion marker, written atomically). A run without done.json is unfinished: --resume\n"
      "deletes and redoes it. A failed run is reported with its command and log; the others go\n"
      "on. One progress line shows runs, steps and the ETA. On a cluster, --print-commands gives\n"
      "one `rbs experiment CONFIG --out DIR --run ID` line per run (e.g. for a Slurm job array or\n"
      "GNU parallel over a shared folder); `rbs plot DIR` then reads the folder.\n"
      "Exit status: 0 every run finished, 1 some run failed, 2 bad config or flags.\n"
      "Example:\n"
      "  rbs experiment examples/experiments/quick_single_agent.json --out runs/quick --jobs 2\n"
      "  rbs plot runs/quick");
  if (!opts.Parse(argc, argv)) return kOk;
  const std::string config_path = fs::absolute(opts.Positional(0)).lexically_normal().string();
  const int jobs = static_cast<int>(opts.GetInt("jobs", 1, 256));
  const bool resume = opts.Has("resume");
  const std::string only = opts.Get("run");
  const std::string out_flag =
      opts.Get("out").empty() ? "runs/" + fs::path(opts.Positional(0)).stem().string()
                              : opts.Get("out");
  const std::string out = fs::absolute(out_flag).lexically_normal().string();
  if (out.empty() || out == "/") throw UsageError("--out must name a folder, got \"" + out + "\"");
  ex::GridConfig config;
  std::vector<ex::RunSpec> runs;
  try {
    config = ex::LoadGridConfig(opts.Positional(0), loop::Algorithms());
    runs = ex::ExpandGrid(config);
  } catch (const ex::InputError& e) {
    throw UsageError(e.what());
  }
  const std::string grid = ex::GridJson(config, runs);
  std::error_code ec;
  const std::string self = fs::read_symlink("/proc/self/exe", ec).string();
  if (ec) throw std::runtime_error("cannot find the rbs executable (/proc/self/exe)");
  const bool print = opts.Has("print-commands");
  if (!only.empty()) {
    auto it = std::find_if(runs.begin(), runs.end(), [&](const auto& r) { return r.id == only; });
    if (it == runs.end()) {
      throw UsageError("--run: no run \"" + only + "\" in " + opts.Positional(0) +
                       " (ids look like " + runs.front().id + ")");
    }
    runs = {*it};
  }
  PrepareFolder(out, opts.Positional(0), grid, resume || print, !only.empty());
  if (print) {
    for (const ex::RunSpec& r : runs) {
      if (ex::StateOf(out + "/" + r.id) == ex::RunState::kDone) continue;
      std::printf("%s\n", ex::ShellCommand({self, "experiment", config_path, "--out", out,
                                            "--run", r.id}).c_str());
    }
    return kOk;
  }
  if (only.empty()) LockGrid(out);
  GridProgressLine line;
  ex::RunnerOptions ro;
  ro.rbs_binary = self;
  ro.out_dir = out;
  ro.jobs = jobs;
  ro.on_progress = [&line](const ex::GridProgress& p) { line(p); };
  ro.on_run_end = [&line](const ex::RunResult& r) {
    if (r.ok) return;
    line.Break();
    PrintFailure(r);
  };
  const ex::GridReport rep = ex::RunGrid(runs, ro);
  std::printf("%d runs: %d kept from before, %d run now (%d failed) in %s; output in %s\n",
              rep.runs, rep.kept, rep.ran, rep.failed, FormatDuration(rep.seconds).c_str(),
              out.c_str());
  for (const ex::RunResult& r : rep.failures) {
    std::printf("failed: %s (exit %d), log %s\n", r.spec.id.c_str(), r.exit_code,
                r.log_path.c_str());
  }
  if (rep.failed > 0) {
    std::printf("rerun the failed runs with: rbs experiment %s --out %s --resume\n",
                ex::ShellQuote(opts.Positional(0)).c_str(), ex::ShellQuote(out).c_str());
    return kNo;
  }
  std::printf("figures and tables: rbs plot %s\n", ex::ShellQuote(out).c_str());
  return kOk;
}

}  // namespace rbs::cli
