#include "tests/safety_util.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <stdexcept>

namespace rbs::test {

Child Spawn(const std::string& program, const std::vector<std::string>& args,
            const std::string& log, const std::string& cwd) {
  std::vector<std::string> argv_s;
  argv_s.push_back(program);
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    if (!cwd.empty() && ::chdir(cwd.c_str()) != 0) ::_exit(126);
    const int fd = ::open(log.empty() ? "/dev/null" : log.c_str(),
                          O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
    }
    ::execv(program.c_str(), argv.data());
    ::_exit(127);
  }
  return Child{pid};
}

Child SpawnRbs(const std::vector<std::string>& args, const std::string& log,
               const std::string& cwd) {
  return Spawn(RBS_BINARY, args, log, cwd);
}

int Wait(Child* c) {
  if (c->pid <= 0) return -1000;
  int status = 0;
  while (::waitpid(c->pid, &status, 0) < 0) {
  }
  c->pid = -1;
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return -WTERMSIG(status);
  return -1000;
}

int Kill(Child* c) {
  if (c->pid <= 0) return -1000;
  ::kill(c->pid, SIGKILL);
  return Wait(c);
}

void RemoveDatabase(const std::string& path) {
  for (const char* suffix : {"", "-wal", "-shm", "-journal"}) {
    std::filesystem::remove(path + suffix);
  }
}

void CopyDatabase(const std::string& from, const std::string& to) {
  RemoveDatabase(to);
  std::filesystem::copy_file(from, to);
  if (std::filesystem::exists(from + "-wal")) std::filesystem::copy_file(from + "-wal", to + "-wal");
}

double NowMs() {
  return std::chrono::duration<double, std::milli>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace rbs::test
