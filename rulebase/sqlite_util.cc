#include "rulebase/sqlite_util.h"

#include <bit>
#include <chrono>
#include <cstring>
#include <ctime>

namespace rbs::rulebase::sqlite {

static_assert(std::endian::native == std::endian::little,
              "the store writes little-endian BLOBs with memcpy");

void Check(sqlite3* db, int rc, const std::string& what) {
  if (rc == SQLITE_OK || rc == SQLITE_ROW || rc == SQLITE_DONE) return;
  std::string msg = what + ": " + (db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(rc));
  if (rc == SQLITE_BUSY || rc == SQLITE_LOCKED) msg += " (another process holds the database)";
  if ((rc & 0xff) == SQLITE_CORRUPT) msg += " (the database file is damaged: restore it from a backup)";
  if ((rc & 0xff) == SQLITE_FULL) msg += " (nothing was changed; free some space and retry)";
  if ((rc & 0xff) == SQLITE_READONLY) msg += " (the file or its directory cannot be written)";
  throw StoreError(msg);
}

Stmt::Stmt(sqlite3* db, const std::string& sql) : db_(db) {
  Check(db, sqlite3_prepare_v2(db, sql.c_str(), static_cast<int>(sql.size()), &stmt_, nullptr),
        "preparing \"" + sql.substr(0, 60) + "\"");
}

Stmt& Stmt::operator=(Stmt&& o) noexcept {
  if (this != &o) {
    sqlite3_finalize(stmt_);
    db_ = o.db_;
    stmt_ = o.stmt_;
    o.stmt_ = nullptr;
  }
  return *this;
}

Stmt::~Stmt() { sqlite3_finalize(stmt_); }

Stmt& Stmt::Bind(int i, std::int64_t v) {
  Check(db_, sqlite3_bind_int64(stmt_, i, v), "binding");
  return *this;
}
Stmt& Stmt::Bind(int i, double v) {
  Check(db_, sqlite3_bind_double(stmt_, i, v), "binding");
  return *this;
}
Stmt& Stmt::Bind(int i, const std::string& v) {
  Check(db_, sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT),
        "binding");
  return *this;
}
Stmt& Stmt::BindBlob(int i, const void* data, std::size_t size) {
  Check(db_, sqlite3_bind_blob64(stmt_, i, size == 0 ? "" : data, size, SQLITE_TRANSIENT),
        "binding");
  return *this;
}
Stmt& Stmt::BindNull(int i) {
  Check(db_, sqlite3_bind_null(stmt_, i), "binding");
  return *this;
}

bool Stmt::Step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  const std::string sql = sqlite3_sql(stmt_) != nullptr ? sqlite3_sql(stmt_) : "";
  sqlite3_reset(stmt_);
  Check(db_, rc, "running \"" + sql.substr(0, 60) + "\"");
  return false;
}

void Stmt::Reset() {
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
}

std::string Stmt::Text(int col) const {
  const unsigned char* t = sqlite3_column_text(stmt_, col);
  return t == nullptr ? std::string() : std::string(reinterpret_cast<const char*>(t),
                                                    static_cast<std::size_t>(
                                                        sqlite3_column_bytes(stmt_, col)));
}

std::string Stmt::Blob(int col) const {
  const void* b = sqlite3_column_blob(stmt_, col);
  const int n = sqlite3_column_bytes(stmt_, col);
  return b == nullptr ? std::string() : std::string(static_cast<const char*>(b),
                                                    static_cast<std::size_t>(n));
}

void Exec(sqlite3* db, const std::string& sql) {
  char* err = nullptr;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err);
  if (rc != SQLITE_OK) {
    std::string msg = err != nullptr ? err : sqlite3_errstr(rc);
    sqlite3_free(err);
    if (rc == SQLITE_BUSY) msg += " (another process holds the database)";
    if ((rc & 0xff) == SQLITE_FULL) msg += " (nothing was changed; free some space and retry)";
    if ((rc & 0xff) == SQLITE_READONLY) msg += " (the file or its directory cannot be written)";
    throw StoreError("running \"" + sql.substr(0, 60) + "\": " + msg);
  }
}

Transaction::Transaction(sqlite3* db) : db_(db) { Exec(db, "BEGIN IMMEDIATE"); }
Transaction::~Transaction() {
  if (!done_) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
}
void Transaction::Commit() {
  try {
    Exec(db_, "COMMIT");
  } catch (const StoreError& e) {
    const char* file = sqlite3_db_filename(db_, "main");
    std::string msg = e.what();
    const std::string prefix = "running \"COMMIT\": ";
    if (msg.rfind(prefix, 0) == 0) msg = msg.substr(prefix.size());
    throw StoreError("cannot commit to '" + std::string(file != nullptr ? file : "?") + "': " +
                     msg);
  }
  done_ = true;
}

std::string NowUtc() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                      now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<int>(ms));
  return buf;
}

std::string EncodeFloat32(const std::vector<double>& v) {
  std::string out(v.size() * 4, '\0');
  for (std::size_t i = 0; i < v.size(); ++i) {
    const float f = static_cast<float>(v[i]);
    std::memcpy(out.data() + i * 4, &f, 4);
  }
  return out;
}

std::vector<double> DecodeFloat32(const std::string& blob) {
  std::vector<double> out(blob.size() / 4);
  for (std::size_t i = 0; i < out.size(); ++i) {
    float f;
    std::memcpy(&f, blob.data() + i * 4, 4);
    out[i] = f;
  }
  return out;
}

std::string EncodeInt64(const std::vector<std::int64_t>& v) {
  std::string out(v.size() * 8, '\0');
  if (!v.empty()) std::memcpy(out.data(), v.data(), out.size());
  return out;
}

std::vector<std::int64_t> DecodeInt64(const std::string& blob) {
  std::vector<std::int64_t> out(blob.size() / 8);
  if (!out.empty()) std::memcpy(out.data(), blob.data(), out.size() * 8);
  return out;
}

std::string EncodeFloat64(const std::vector<double>& v) {
  std::string out(v.size() * 8, '\0');
  if (!v.empty()) std::memcpy(out.data(), v.data(), out.size());
  return out;
}

std::vector<double> DecodeFloat64(const std::string& blob) {
  std::vector<double> out(blob.size() / 8);
  if (!out.empty()) std::memcpy(out.data(), blob.data(), out.size() * 8);
  return out;
}

std::string HashHex(std::string_view text) {
  std::uint64_t h = 1469598103934665603ull;
  for (const char c : text) {
    h ^= static_cast<unsigned char>(c);
    h *= 1099511628211ull;
  }
  char buf[20];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

std::string EncodeActions(const std::vector<int>& actions) {
  std::string out(actions.size(), '\0');
  for (std::size_t i = 0; i < actions.size(); ++i) out[i] = static_cast<char>(actions[i]);
  return out;
}

std::vector<int> DecodeActions(std::string_view blob) {
  std::vector<int> out(blob.size());
  for (std::size_t i = 0; i < blob.size(); ++i) out[i] = static_cast<unsigned char>(blob[i]);
  return out;
}

}  // namespace rbs::rulebase::sqlite
