#include "solver/wire.h"

#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <memory>

namespace rbs::solver::wire {

void Writer::U64(std::uint64_t v) { buf_.append(reinterpret_cast<const char*>(&v), sizeof v); }

void Writer::F64(double v) { buf_.append(reinterpret_cast<const char*>(&v), sizeof v); }

void Writer::Str(const std::string& s) {
  U64(s.size());
  buf_ += s;
}

std::uint64_t Reader::U64() {
  std::uint64_t v = 0;
  if (!ok_ || pos_ + sizeof v > buf_.size()) {
    ok_ = false;
    return 0;
  }
  std::memcpy(&v, buf_.data() + pos_, sizeof v);
  pos_ += sizeof v;
  return v;
}

double Reader::F64() {
  double v = 0;
  if (!ok_ || pos_ + sizeof v > buf_.size()) {
    ok_ = false;
    return 0;
  }
  std::memcpy(&v, buf_.data() + pos_, sizeof v);
  pos_ += sizeof v;
  return v;
}

std::string Reader::Str() {
  const std::uint64_t n = U64();
  if (!ok_ || pos_ + n > buf_.size()) {
    ok_ = false;
    return {};
  }
  std::string s = buf_.substr(pos_, n);
  pos_ += n;
  return s;
}

namespace {

void WriteExpr(Writer& w, const rulebase::Expr& e) {
  w.U64(static_cast<std::uint64_t>(e.op));
  w.U64(static_cast<std::uint64_t>(e.type));
  w.Str(e.value.num);
  w.Str(e.value.den);
  w.F64(e.value.value);
  w.Bool(e.bool_value);
  w.I64(e.offset);
  w.I64(e.var);
  w.I64(e.row);
  w.I64(e.field);
  w.I64(e.exponent);
  w.I64(e.action);
  w.U64(e.args.size());
  for (const auto& a : e.args) WriteExpr(w, *a);
}

rulebase::ExprPtr ReadExpr(Reader& r, int depth) {
  auto e = std::make_shared<rulebase::Expr>();
  if (depth > 10'000) return e;
  e->op = static_cast<rulebase::Op>(r.U64());
  e->type = static_cast<rulebase::ExprType>(r.U64());
  e->value.num = r.Str();
  e->value.den = r.Str();
  e->value.value = r.F64();
  e->bool_value = r.Bool();
  e->offset = static_cast<int>(r.I64());
  e->var = static_cast<int>(r.I64());
  e->row = static_cast<int>(r.I64());
  e->field = static_cast<int>(r.I64());
  e->exponent = static_cast<int>(r.I64());
  e->action = static_cast<int>(r.I64());
  const std::uint64_t n = r.U64();
  for (std::uint64_t i = 0; i < n && r.ok(); ++i) e->args.push_back(ReadExpr(r, depth + 1));
  return e;
}

void WriteStrings(Writer& w, const std::vector<std::string>& v) {
  w.U64(v.size());
  for (const auto& s : v) w.Str(s);
}

std::vector<std::string> ReadStrings(Reader& r) {
  std::vector<std::string> v(r.U64());
  for (auto& s : v) s = r.Str();
  return r.ok() ? v : std::vector<std::string>{};
}

}  // namespace

void WriteRule(Writer& w, const rulebase::Rule& rule) {
  w.Str(rule.name);
  w.Str(rule.doc);
  w.U64(rule.actions.size());
  for (int a : rule.actions) w.I64(a);
  w.Bool(rule.when != nullptr);
  if (rule.when) WriteExpr(w, *rule.when);
  w.Str(rule.mistake_class);
  w.I64(rule.var_count);
  w.Str(rule.canonical);
  w.U64(rule.tests);
  w.I64(rule.severity);
}

rulebase::Rule ReadRule(Reader& r) {
  rulebase::Rule rule;
  rule.name = r.Str();
  rule.doc = r.Str();
  const std::uint64_t n = r.U64();
  for (std::uint64_t i = 0; i < n && r.ok(); ++i) rule.actions.push_back(int(r.I64()));
  if (r.Bool()) rule.when = ReadExpr(r, 0);
  rule.mistake_class = r.Str();
  rule.var_count = static_cast<int>(r.I64());
  rule.canonical = r.Str();
  rule.tests = static_cast<std::uint32_t>(r.U64());
  rule.severity = static_cast<int>(r.I64());
  return rule;
}

void WriteCheck(Writer& w, const CheckResult& c) {
  w.U64(static_cast<std::uint64_t>(c.result));
  w.F64(c.ms);
  w.Str(c.reason);
  WriteStrings(w, c.rules);
  w.U64(c.rlimit_used);
  w.Bool(c.fallback_used);
  w.Str(c.method);
}

CheckResult ReadCheck(Reader& r) {
  CheckResult c;
  c.result = static_cast<Result>(r.U64());
  c.ms = r.F64();
  c.reason = r.Str();
  c.rules = ReadStrings(r);
  c.rlimit_used = r.U64();
  c.fallback_used = r.Bool();
  c.method = r.Str();
  return c;
}

void WriteDoubles(Writer& w, const std::vector<double>& v) {
  w.U64(v.size());
  for (double d : v) w.F64(d);
}

std::vector<double> ReadDoubles(Reader& r) {
  const std::uint64_t n = r.U64();
  std::vector<double> v;
  for (std::uint64_t i = 0; i < n && r.ok(); ++i) v.push_back(r.F64());
  return v;
}

void WriteWitness(Writer& w, const std::optional<DeadlockWitness>& witness) {
  w.Bool(witness.has_value());
  if (witness) {
    WriteDoubles(w, witness->observation);
    WriteStrings(w, witness->fired);
    w.Bool(witness->exact);
  }
}

std::optional<DeadlockWitness> ReadWitness(Reader& r) {
  if (!r.Bool()) return std::nullopt;
  DeadlockWitness w;
  w.observation = ReadDoubles(r);
  w.fired = ReadStrings(r);
  w.exact = r.Bool();
  return w;
}

void WriteDeadlock(Writer& w, const DeadlockResult& d) {
  WriteCheck(w, d.check);
  WriteWitness(w, d.witness);
  WriteWitness(w, d.existing);
  w.U64(static_cast<std::uint64_t>(d.resolution));
}

DeadlockResult ReadDeadlock(Reader& r) {
  DeadlockResult d;
  d.check = ReadCheck(r);
  d.witness = ReadWitness(r);
  d.existing = ReadWitness(r);
  d.resolution = static_cast<Result>(r.U64());
  return d;
}

bool SendFrame(int fd, const std::string& payload) {
  std::string frame(4, '\0');
  const std::uint32_t n = static_cast<std::uint32_t>(payload.size());
  std::memcpy(frame.data(), &n, 4);
  frame += payload;
  size_t sent = 0;
  while (sent < frame.size()) {
    const ssize_t k = ::send(fd, frame.data() + sent, frame.size() - sent, MSG_NOSIGNAL);
    if (k < 0 && errno == EINTR) continue;
    if (k <= 0) return false;
    sent += static_cast<size_t>(k);
  }
  return true;
}

bool ReceiveFrame(int fd, int timeout_ms, std::string* payload, bool* timed_out) {
  *timed_out = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  std::string buf;
  size_t want = 4;
  bool have_header = false;
  while (true) {
    if (buf.size() >= want) {
      if (have_header) {
        *payload = buf.substr(4, want - 4);
        return true;
      }
      std::uint32_t n = 0;
      std::memcpy(&n, buf.data(), 4);
      want = 4 + static_cast<size_t>(n);
      have_header = true;
      continue;
    }
    int wait = -1;
    if (timeout_ms >= 0) {
      const auto left =
          std::chrono::ceil<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now())
              .count();
      if (left <= 0) {
        *timed_out = true;
        return false;
      }
      wait = static_cast<int>(left);
    }
    pollfd p{fd, POLLIN, 0};
    const int ready = ::poll(&p, 1, wait);
    if (ready < 0 && errno == EINTR) continue;
    if (ready < 0) return false;
    if (ready == 0) {
      *timed_out = true;
      return false;
    }
    char chunk[65536];
    const ssize_t k = ::read(fd, chunk, sizeof chunk);
    if (k < 0 && errno == EINTR) continue;
    if (k <= 0) return false;
    buf.append(chunk, static_cast<size_t>(k));
  }
}

}  // namespace rbs::solver::wire
