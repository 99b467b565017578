#pragma once
// Helpers of the crash-safety and concurrency tests: start `rbs` (or any program) as a child
// process, kill it, and look into a rule database with plain SQL (tests named rulebase_* may
// include sqlite3.h; this header does not, so that every test can use the process helpers).
#include <sys/types.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace rbs::test {

// A child process running `program ARGS`, stdout and stderr to `log` ("" = /dev/null), in `cwd`.
struct Child {
  pid_t pid = -1;
};
Child Spawn(const std::string& program, const std::vector<std::string>& args,
            const std::string& log = "", const std::string& cwd = "");
Child SpawnRbs(const std::vector<std::string>& args, const std::string& log = "",
               const std::string& cwd = "");

// Waits for the child; returns its exit code, or -signal when a signal ended it.
int Wait(Child* c);
// SIGKILL, then reap. Returns what Wait returns (the exit code when it had already ended).
int Kill(Child* c);

// Copies a database file (and its -wal file when present) to `to`, removing any old copy.
void CopyDatabase(const std::string& from, const std::string& to);
// Removes a database and its -wal and -shm files.
void RemoveDatabase(const std::string& path);

// Milliseconds on a steady clock.
double NowMs();

}  // namespace rbs::test
