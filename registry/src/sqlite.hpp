#pragma once
/// @file
/// A small private RAII wrapper of the SQLite C API for the registry: a connection, a prepared
/// statement and a transaction. Every SQLite failure throws the RegistryError subclass its result
/// code calls for (throwFor()), whose message names the operation (and the SQL) and carries
/// sqlite3_errmsg().
/// Not thread-safe: the Registry serialises its use of one connection with a mutex.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "cep/registry/registry.hpp"

struct sqlite3;
struct sqlite3_stmt;

namespace cep::registry::sqlite {

/// Throws the error for SQLite result code `rc` (extended codes allowed) with `message`:
/// StorageError kBusy for SQLITE_BUSY and SQLITE_LOCKED, kFull for SQLITE_FULL,
/// DataCorruptionError for SQLITE_CORRUPT and SQLITE_NOTADB, StorageError kFailure otherwise.
[[noreturn]] void throwFor(int rc, const std::string& message);

/// One connection (sqlite3*). Closed in the destructor.
class Database {
 public:
  /// Opens `path` (":memory:" for a private in-memory database) for reading and writing,
  /// creating the file if needed; extended result codes on. Throws RegistryError naming the path.
  explicit Database(const std::string& path);
  ~Database();
  Database(Database&& other) noexcept;
  Database& operator=(Database&& other) noexcept;
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  sqlite3* handle() const noexcept { return db_; }
  /// Runs one or more SQL statements without results (sqlite3_exec).
  void exec(std::string_view sql);
  /// Runs a statement that returns one row of one column (e.g. a PRAGMA) and gives that value as text.
  std::string queryText(std::string_view sql);
  /// Runs a statement that returns one row of one integer column.
  std::int64_t queryInt(std::string_view sql);
  /// sqlite3_busy_timeout [ms].
  void setBusyTimeout(int ms);
  std::int64_t lastInsertRowid() const noexcept;
  /// Rows changed by the last INSERT/UPDATE/DELETE.
  int changes() const noexcept;
  /// sqlite3_errmsg of the connection.
  std::string errorMessage() const;
  /// Throws throwFor(rc, "sqlite: <operation>: <errmsg>").
  [[noreturn]] void fail(int rc, std::string_view operation) const;

 private:
  sqlite3* db_ = nullptr;
};

/// A prepared statement. Parameters are 1-based (as in SQLite), columns 0-based.
class Statement {
 public:
  Statement(Database& db, std::string_view sql);
  ~Statement();
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&&) = delete;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& bind(int index, std::int64_t value);
  Statement& bind(int index, int value) { return bind(index, static_cast<std::int64_t>(value)); }
  Statement& bind(int index, double value);
  /// Binds TEXT (copied).
  Statement& bind(int index, std::string_view text);
  Statement& bind(int index, const std::string& text) { return bind(index, std::string_view(text)); }
  Statement& bind(int index, const char* text) { return bind(index, std::string_view(text)); }
  /// Binds the integer, or NULL for nullopt.
  Statement& bind(int index, std::optional<std::int64_t> value);
  /// Binds a BLOB (copied).
  Statement& bindBlob(int index, std::string_view bytes);
  Statement& bindNull(int index);

  /// Executes one step: true when a row is available, false when the statement is done.
  bool step();
  /// step() for a statement that must not return rows (INSERT, UPDATE, ...).
  void run();
  /// Resets for another execution and clears the bindings.
  void reset() noexcept;

  bool isNull(int column) const noexcept;
  std::int64_t columnInt64(int column) const noexcept;
  int columnInt(int column) const noexcept;
  double columnDouble(int column) const noexcept;
  /// TEXT ("" for NULL).
  std::string columnText(int column) const;
  /// BLOB bytes ("" for NULL or an empty blob).
  std::string columnBlob(int column) const;
  /// nullopt for NULL, else the integer.
  std::optional<std::int64_t> columnOptionalInt64(int column) const noexcept;

  const std::string& sql() const noexcept { return sql_; }

 private:
  [[noreturn]] void fail(int rc, std::string_view operation) const;
  void check(int rc, std::string_view operation) const;

  Database* db_;
  sqlite3_stmt* stmt_ = nullptr;
  std::string sql_;
};

/// A transaction: begins in the constructor, commit() ends it; the destructor rolls back a
/// transaction that was not committed (including when an exception unwinds through it).
class Transaction {
 public:
  enum class Mode : std::uint8_t {
    kImmediate,  ///< BEGIN IMMEDIATE: takes the write lock now (waits up to the busy timeout)
    kDeferred,   ///< BEGIN: a read snapshot (WAL) until the first write
  };
  explicit Transaction(Database& db, Mode mode = Mode::kImmediate);
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;

  void commit();
  /// Rolls back now (no-op when already ended).
  void rollback() noexcept;

 private:
  Database& db_;
  bool open_ = true;
};

}  // namespace cep::registry::sqlite
