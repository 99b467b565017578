#pragma once
// Thin RAII wrappers over the SQLite C API (private to rulebase/: the store's implementation).
#include <sqlite3.h>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "rulebase/store.h"

namespace rbs::rulebase::sqlite {

// A prepared statement; Step() returns true while there is a row.
class Stmt {
 public:
  Stmt() = default;
  Stmt(sqlite3* db, const std::string& sql);
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  Stmt(Stmt&& o) noexcept : db_(o.db_), stmt_(o.stmt_) { o.stmt_ = nullptr; }
  Stmt& operator=(Stmt&& o) noexcept;
  ~Stmt();

  Stmt& Bind(int i, std::int64_t v);
  Stmt& Bind(int i, double v);
  Stmt& Bind(int i, const std::string& v);
  Stmt& BindBlob(int i, const void* data, std::size_t size);
  Stmt& BindNull(int i);
  bool Step();           // throws StoreError on failure
  void Run() { while (Step()) {} Reset(); }
  void Reset();          // reset and clear bindings

  std::int64_t Int(int col) const { return sqlite3_column_int64(stmt_, col); }
  double Real(int col) const { return sqlite3_column_double(stmt_, col); }
  bool IsNull(int col) const { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }
  std::string Text(int col) const;
  std::string Blob(int col) const;
  // The column's bytes without a copy; valid until the next Step() or Reset().
  std::string_view BlobView(int col) const {
    const void* b = sqlite3_column_blob(stmt_, col);
    const int n = sqlite3_column_bytes(stmt_, col);
    return b == nullptr ? std::string_view() : std::string_view(static_cast<const char*>(b),
                                                                static_cast<std::size_t>(n));
  }

 private:
  sqlite3* db_ = nullptr;
  sqlite3_stmt* stmt_ = nullptr;
};

// Throws StoreError with `what` and SQLite's message when rc is an error.
void Check(sqlite3* db, int rc, const std::string& what);

// Runs SQL without results (may hold several statements).
void Exec(sqlite3* db, const std::string& sql);

// BEGIN IMMEDIATE ... COMMIT; rolls back when destroyed without Commit().
class Transaction {
 public:
  explicit Transaction(sqlite3* db);
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  ~Transaction();
  void Commit();

 private:
  sqlite3* db_;
  bool done_ = false;
};

// ISO-8601 UTC with milliseconds: "2026-12-12T07:43:29.123Z".
std::string NowUtc();

// Little-endian encodings for BLOB columns.
std::string EncodeFloat32(const std::vector<double>& v);
std::vector<double> DecodeFloat32(const std::string& blob);
std::string EncodeInt64(const std::vector<std::int64_t>& v);
std::vector<std::int64_t> DecodeInt64(const std::string& blob);
std::string EncodeFloat64(const std::vector<double>& v);
std::vector<double> DecodeFloat64(const std::string& blob);
// Actions as one byte each (action indices are < 256).
std::string EncodeActions(const std::vector<int>& actions);
std::vector<int> DecodeActions(std::string_view blob);

// 64-bit FNV-1a as 16 hex digits.
std::string HashHex(std::string_view text);

}  // namespace rbs::rulebase::sqlite
