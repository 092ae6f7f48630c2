#include "sqlite.hpp"

#include <sqlite3.h>

#include <utility>

namespace cep::registry::sqlite {
namespace {

/// The SQL shortened for error messages (whole statements can be long).
std::string shortSql(std::string_view sql) {
  constexpr std::size_t kMax = 80;
  std::string s(sql.substr(0, kMax));
  for (char& c : s) {
    if (c == '\n' || c == '\t') c = ' ';
  }
  if (sql.size() > kMax) s += "...";
  return s;
}

}  // namespace

void throwFor(int rc, const std::string& message) {
  switch (rc & 0xff) {  // the primary result code of an extended one
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      throw StorageError(message, StorageError::Cause::kBusy);
    case SQLITE_FULL:
      throw StorageError(message, StorageError::Cause::kFull);
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      throw DataCorruptionError(message);
    default:
      throw StorageError(message, StorageError::Cause::kFailure);
  }
}

// ---- Database -------------------------------------------------------------------------------

Database::Database(const std::string& path) {
  const int rc =
      sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    // sqlite3_open_v2 allocates a handle even on failure (except out of memory); it carries the message.
    const std::string msg = db_ != nullptr ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
    sqlite3_close_v2(db_);
    db_ = nullptr;
    throwFor(rc, "sqlite: open '" + path + "': " + msg);
  }
  sqlite3_extended_result_codes(db_, 1);
}

Database::~Database() {
  // close_v2 defers the close until every statement is finalized; Statements never outlive
  // their Database in the registry, so this closes now.
  if (db_ != nullptr) sqlite3_close_v2(db_);
}

Database::Database(Database&& other) noexcept : db_(std::exchange(other.db_, nullptr)) {}

Database& Database::operator=(Database&& other) noexcept {
  if (this != &other) {
    if (db_ != nullptr) sqlite3_close_v2(db_);
    db_ = std::exchange(other.db_, nullptr);
  }
  return *this;
}

void Database::exec(std::string_view sql) {
  char* err = nullptr;
  const std::string text(sql);
  const int rc = sqlite3_exec(db_, text.c_str(), nullptr, nullptr, &err);
  if (rc != SQLITE_OK) {
    const std::string msg = err != nullptr ? err : sqlite3_errstr(rc);
    sqlite3_free(err);
    throwFor(rc, "sqlite: exec \"" + shortSql(sql) + "\": " + msg);
  }
}

std::string Database::queryText(std::string_view sql) {
  Statement st(*this, sql);
  if (!st.step()) throw RegistryError("sqlite: query \"" + shortSql(sql) + "\": no row returned");
  return st.columnText(0);
}

std::int64_t Database::queryInt(std::string_view sql) {
  Statement st(*this, sql);
  if (!st.step()) throw RegistryError("sqlite: query \"" + shortSql(sql) + "\": no row returned");
  return st.columnInt64(0);
}

void Database::setBusyTimeout(int ms) {
  const int rc = sqlite3_busy_timeout(db_, ms);
  if (rc != SQLITE_OK) fail(rc, "busy_timeout");
}

std::int64_t Database::lastInsertRowid() const noexcept {
  return sqlite3_last_insert_rowid(db_);
}

int Database::changes() const noexcept {
  return sqlite3_changes(db_);
}

std::string Database::errorMessage() const {
  return db_ != nullptr ? sqlite3_errmsg(db_) : "no connection";
}

void Database::fail(int rc, std::string_view operation) const {
  std::string msg = errorMessage();
  if (msg == "not an error") msg = sqlite3_errstr(rc);
  throwFor(rc, "sqlite: " + std::string(operation) + ": " + msg);
}

// ---- Statement ------------------------------------------------------------------------------

Statement::Statement(Database& db, std::string_view sql) : db_(&db), sql_(sql) {
  const int rc = sqlite3_prepare_v2(db.handle(), sql_.data(), static_cast<int>(sql_.size()), &stmt_, nullptr);
  if (rc != SQLITE_OK) db.fail(rc, "prepare \"" + shortSql(sql_) + "\"");
  if (stmt_ == nullptr) throw RegistryError("sqlite: prepare \"" + shortSql(sql_) + "\": no statement in the text");
}

Statement::~Statement() {
  if (stmt_ != nullptr) sqlite3_finalize(stmt_);
}

Statement::Statement(Statement&& other) noexcept
    : db_(other.db_), stmt_(std::exchange(other.stmt_, nullptr)), sql_(std::move(other.sql_)) {}

void Statement::fail(int rc, std::string_view operation) const {
  db_->fail(rc, std::string(operation) + " \"" + shortSql(sql_) + "\"");
}

void Statement::check(int rc, std::string_view operation) const {
  if (rc != SQLITE_OK) fail(rc, operation);
}

Statement& Statement::bind(int index, std::int64_t value) {
  check(sqlite3_bind_int64(stmt_, index, value), "bind");
  return *this;
}

Statement& Statement::bind(int index, double value) {
  check(sqlite3_bind_double(stmt_, index, value), "bind");
  return *this;
}

Statement& Statement::bind(int index, std::string_view text) {
  check(sqlite3_bind_text64(stmt_, index, text.data(), text.size(), SQLITE_TRANSIENT, SQLITE_UTF8), "bind");
  return *this;
}

Statement& Statement::bind(int index, std::optional<std::int64_t> value) {
  return value ? bind(index, *value) : bindNull(index);
}

Statement& Statement::bindBlob(int index, std::string_view bytes) {
  // A zero-length blob with a null pointer would be bound as NULL; "" keeps it a blob.
  const char* data = bytes.empty() ? "" : bytes.data();
  check(sqlite3_bind_blob64(stmt_, index, data, bytes.size(), SQLITE_TRANSIENT), "bind");
  return *this;
}

Statement& Statement::bindNull(int index) {
  check(sqlite3_bind_null(stmt_, index), "bind");
  return *this;
}

bool Statement::step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  // Reset so the statement can be reused; the error message stays on the connection.
  std::string msg = db_->errorMessage();
  sqlite3_reset(stmt_);
  throwFor(rc, "sqlite: step \"" + shortSql(sql_) + "\": " + msg);
}

void Statement::run() {
  if (step()) throw RegistryError("sqlite: step \"" + shortSql(sql_) + "\": unexpected result row");
}

void Statement::reset() noexcept {
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
}

bool Statement::isNull(int column) const noexcept {
  return sqlite3_column_type(stmt_, column) == SQLITE_NULL;
}

std::int64_t Statement::columnInt64(int column) const noexcept {
  return sqlite3_column_int64(stmt_, column);
}

int Statement::columnInt(int column) const noexcept {
  return sqlite3_column_int(stmt_, column);
}

double Statement::columnDouble(int column) const noexcept {
  return sqlite3_column_double(stmt_, column);
}

std::string Statement::columnText(int column) const {
  const auto* p = sqlite3_column_text(stmt_, column);
  const int n = sqlite3_column_bytes(stmt_, column);  // after _text, as the API requires
  return p != nullptr ? std::string(reinterpret_cast<const char*>(p), static_cast<std::size_t>(n)) : std::string();
}

std::string Statement::columnBlob(int column) const {
  const void* p = sqlite3_column_blob(stmt_, column);
  const int n = sqlite3_column_bytes(stmt_, column);
  return p != nullptr ? std::string(static_cast<const char*>(p), static_cast<std::size_t>(n)) : std::string();
}

std::optional<std::int64_t> Statement::columnOptionalInt64(int column) const noexcept {
  if (isNull(column)) return std::nullopt;
  return columnInt64(column);
}

// ---- Transaction ----------------------------------------------------------------------------

Transaction::Transaction(Database& db, Mode mode) : db_(db) {
  db_.exec(mode == Mode::kImmediate ? "BEGIN IMMEDIATE" : "BEGIN");
}

Transaction::~Transaction() {
  rollback();
}

void Transaction::commit() {
  if (!open_) throw RegistryError("sqlite: commit: the transaction has already ended");
  db_.exec("COMMIT");
  open_ = false;
}

void Transaction::rollback() noexcept {
  if (!open_) return;
  open_ = false;
  // Errors here mean SQLite already rolled back (e.g. after SQLITE_FULL); nothing to report.
  sqlite3_exec(db_.handle(), "ROLLBACK", nullptr, nullptr, nullptr);
}

}  // namespace cep::registry::sqlite
