#include "experiment/runner.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "json/json.h"

namespace rbs::experiment {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string Timestamp() {
  const std::time_t now = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  return buf;
}

// Writes `text` to a temporary file beside `path`, then renames it: `path` is either absent or
// complete.
void WriteAtomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp." + std::to_string(getpid());
  {
    std::ofstream f(tmp, std::ios::trunc);
    f << text;
    f.flush();
    if (!f) throw std::runtime_error("cannot write " + tmp);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    throw std::runtime_error("cannot rename " + tmp + " to " + path + ": " +
                             std::strerror(errno));
  }
}

std::string MarkerJson(const RunResult& r) {
  const RunSpec& s = r.spec;
  std::ostringstream o;
  o << "{\"id\": " << json::Quote(s.id) << ", \"setting\": " << json::Quote(s.setting)
    << ", \"algo\": " << json::Quote(s.algo) << ", \"env\": " << json::Quote(s.env)
    << ", \"seed\": " << s.seed << ", \"steps\": " << s.steps << ", \"agents\": " << s.agents
    << ", \"exit_code\": " << r.exit_code << ", \"seconds\": " << json::Number(r.seconds)
    << ", \"cpu_seconds\": " << json::Number(r.cpu_seconds)
    << ", \"finished\": " << json::Quote(Timestamp())
    << ", \"command\": " << json::Quote(r.command) << "}\n";
  return o.str();
}

struct Running {
  RunResult result;
  Clock::time_point start;
};

// Forks and execs the run; its output goes to log.txt. Returns the child's pid.
pid_t Start(const std::vector<std::string>& argv, const std::string& log_path) {
  const int log = open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (log < 0) throw std::runtime_error("cannot write " + log_path + ": " + std::strerror(errno));
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    close(log);
    throw std::runtime_error(std::string("cannot fork: ") + std::strerror(errno));
  }
  if (pid == 0) {
    // The child: die with the runner; output to the log; no stdin.
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(127);
    const int null = open("/dev/null", O_RDONLY);
    if (null >= 0) dup2(null, STDIN_FILENO);
    dup2(log, STDOUT_FILENO);
    dup2(log, STDERR_FILENO);
    execv(args[0], args.data());
    const std::string msg = std::string("error: cannot run ") + args[0] + ": " +
                            std::strerror(errno) + "\n";
    if (write(STDERR_FILENO, msg.data(), msg.size()) < 0) _exit(127);
    _exit(127);
  }
  close(log);
  return pid;
}

std::int64_t LastStep(const std::string& path) {
  std::ifstream f(path);
  std::string line, last;
  while (std::getline(f, line)) {
    if (!line.empty()) last = line;
  }
  if (last.empty() || last[0] < '0' || last[0] > '9') return 0;
  return std::strtoll(last.c_str(), nullptr, 10);
}

}  // namespace

RunState StateOf(const std::string& run_dir) {
  std::error_code ec;
  if (fs::exists(run_dir + "/done.json", ec)) return RunState::kDone;
  if (fs::exists(run_dir + "/failed.json", ec)) return RunState::kFailed;
  if (fs::exists(run_dir, ec)) return RunState::kUnfinished;
  return RunState::kMissing;
}

std::int64_t StepsSoFar(const std::string& run_dir, int agents) {
  if (agents <= 1) return LastStep(run_dir + "/progress.csv");
  std::int64_t sum = 0;
  for (int k = 0; k < agents; ++k) {
    sum += LastStep(run_dir + "/agent-" + std::to_string(k) + "/progress.csv");
  }
  return sum;
}

std::vector<std::string> RunArgv(const RunSpec& run, const RunnerOptions& options) {
  std::vector<std::string> argv = {options.rbs_binary, "train"};
  argv.insert(argv.end(), run.train_args.begin(), run.train_args.end());
  argv.push_back("--out");
  argv.push_back(options.out_dir + "/" + run.id);
  return argv;
}

GridReport RunGrid(const std::vector<RunSpec>& runs, const RunnerOptions& options) {
  const auto start = Clock::now();
  GridReport report;
  report.runs = static_cast<int>(runs.size());
  GridProgress p;
  p.runs = report.runs;
  std::deque<const RunSpec*> pending;
  std::int64_t kept_steps = 0, finished_steps = 0;  // finished_steps: this invocation
  for (const RunSpec& r : runs) {
    const std::int64_t work = r.steps * r.agents;
    p.total_steps += work;
    if (StateOf(options.out_dir + "/" + r.id) == RunState::kDone) {
      ++report.kept;
      kept_steps += work;
    } else {
      pending.push_back(&r);
    }
  }
  p.kept = report.kept;
  std::map<pid_t, Running> running;
  const int jobs = options.jobs < 1 ? 1 : options.jobs;
  auto last_report = Clock::now() - std::chrono::hours(1);
  while (!pending.empty() || !running.empty()) {
    while (!pending.empty() && static_cast<int>(running.size()) < jobs) {
      const RunSpec& spec = *pending.front();
      pending.pop_front();
      const std::string dir = options.out_dir + "/" + spec.id;
      std::error_code ec;
      fs::remove_all(dir, ec);  // unfinished or failed: redone from scratch
      if (ec) throw std::runtime_error("cannot delete the unfinished run " + dir + ": " +
                                       ec.message());
      fs::create_directories(dir, ec);
      if (ec) throw std::runtime_error("cannot create " + dir + ": " + ec.message());
      Running r;
      r.result.spec = spec;
      const std::vector<std::string> argv = RunArgv(spec, options);
      r.result.command = ShellCommand(argv);
      r.result.log_path = dir + "/log.txt";
      WriteAtomically(dir + "/command.txt", r.result.command + "\n");
      r.start = Clock::now();
      const pid_t pid = Start(argv, r.result.log_path);
      running.emplace(pid, std::move(r));
    }
    int status = 0;
    rusage usage{};
    const pid_t pid = wait4(-1, &status, WNOHANG, &usage);
    if (pid > 0 && running.count(pid) > 0) {
      Running r = std::move(running.at(pid));
      running.erase(pid);
      RunResult& res = r.result;
      res.seconds = std::chrono::duration<double>(Clock::now() - r.start).count();
      const timeval& u = usage.ru_utime;
      const timeval& k = usage.ru_stime;
      res.cpu_seconds = static_cast<double>(u.tv_sec + k.tv_sec) +
                        1e-6 * static_cast<double>(u.tv_usec + k.tv_usec);
      res.exit_code = WIFEXITED(status) ? WEXITSTATUS(status)
                                        : WIFSIGNALED(status) ? 128 + WTERMSIG(status) : 255;
      res.ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
      const std::string dir = options.out_dir + "/" + res.spec.id;
      WriteAtomically(dir + (res.ok ? "/done.json" : "/failed.json"), MarkerJson(res));
      ++report.ran;
      if (res.ok) {
        finished_steps += res.spec.steps * res.spec.agents;
      } else {
        ++report.failed;
        report.failures.push_back(res);
      }
      if (options.on_run_end) options.on_run_end(res);
      continue;  // reap or start more before sleeping
    }
    if (pid < 0 && errno != ECHILD && errno != EINTR) {
      throw std::runtime_error(std::string("waitpid: ") + std::strerror(errno));
    }
    const bool all_ended = pending.empty() && running.empty();
    const bool due = Clock::now() - last_report >= std::chrono::seconds(1);
    if (options.on_progress && (all_ended || due)) {
      last_report = Clock::now();
      std::int64_t partial = 0;
      for (const auto& [id, r] : running) {
        partial += StepsSoFar(options.out_dir + "/" + r.result.spec.id, r.result.spec.agents);
      }
      p.done = report.kept + report.ran - report.failed;
      p.failed = report.failed;
      p.running = static_cast<int>(running.size());
      p.steps = kept_steps + finished_steps + partial;
      p.elapsed = std::chrono::duration<double>(Clock::now() - start).count();
      const double now_steps = static_cast<double>(finished_steps + partial);
      p.eta = now_steps > 0 && p.elapsed > 1
                  ? static_cast<double>(p.total_steps - p.steps) * p.elapsed / now_steps
                  : -1;
      p.last = all_ended;
      options.on_progress(p);
    }
    if (!all_ended) std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  report.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  if (options.on_progress && !p.last) {
    p.done = report.kept + report.ran - report.failed;
    p.failed = report.failed;
    p.running = 0;
    p.steps = p.total_steps;
    p.elapsed = report.seconds;
    p.eta = 0;
    p.last = true;
    options.on_progress(p);
  }
  return report;
}

}  // namespace rbs::experiment
