#pragma once
// The byte format between SupervisedVerifier and its worker process (both sides are the same
// binary after fork, so native byte order). Internal to solver/.
#include <cstdint>
#include <string>
#include <vector>

#include "rulebase/expr.h"
#include "solver/verifier.h"

namespace rbs::solver::wire {

class Writer {
 public:
  void U64(std::uint64_t v);
  void I64(std::int64_t v) { U64(static_cast<std::uint64_t>(v)); }
  void F64(double v);
  void Str(const std::string& s);
  void Bool(bool b) { U64(b ? 1 : 0); }
  const std::string& bytes() const { return buf_; }

 private:
  std::string buf_;
};

// Reads what Writer wrote; any short or malformed input sets ok() false and returns zeros.
class Reader {
 public:
  explicit Reader(const std::string& bytes) : buf_(bytes) {}
  std::uint64_t U64();
  std::int64_t I64() { return static_cast<std::int64_t>(U64()); }
  double F64();
  std::string Str();
  bool Bool() { return U64() != 0; }
  bool ok() const { return ok_; }

 private:
  const std::string& buf_;
  size_t pos_ = 0;
  bool ok_ = true;
};

void WriteRule(Writer& w, const rulebase::Rule& rule);
rulebase::Rule ReadRule(Reader& r);
void WriteCheck(Writer& w, const CheckResult& c);
CheckResult ReadCheck(Reader& r);
void WriteDeadlock(Writer& w, const DeadlockResult& d);
DeadlockResult ReadDeadlock(Reader& r);
void WriteDoubles(Writer& w, const std::vector<double>& v);
std::vector<double> ReadDoubles(Reader& r);

// Frames: a 4-byte length, then the payload. Return false on I/O failure or EOF.
bool SendFrame(int fd, const std::string& payload);
// Waits at most `timeout_ms` (< 0: forever) for a whole frame; *timed_out tells which failure.
bool ReceiveFrame(int fd, int timeout_ms, std::string* payload, bool* timed_out);

}  // namespace rbs::solver::wire
