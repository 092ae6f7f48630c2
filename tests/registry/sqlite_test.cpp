// Tests of the private SQLite wrapper of cep::registry (registry/src/sqlite.hpp).
#include "../../registry/src/sqlite.hpp"

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cstdio>
#include <optional>
#include <string>

namespace cep::registry::sqlite {
namespace {

/// The message of `fn`'s RegistryError ("" if it did not throw one).
template <typename Fn>
std::string errorOf(Fn&& fn) {
  try {
    fn();
  } catch (const RegistryError& e) {
    return e.what();
  }
  return "";
}

std::int64_t countRows(Database& db) {
  return db.queryInt("SELECT count(*) FROM t");
}

TEST(SqliteStatement, BindsStepsAndReadsColumns) {
  Database db(":memory:");
  db.exec("CREATE TABLE t (i INTEGER, d REAL, s TEXT, b BLOB, n INTEGER)");
  Statement ins(db, "INSERT INTO t VALUES (?, ?, ?, ?, ?)");
  const std::string blob("a\0b\xff", 4);
  ins.bind(1, std::int64_t{1} << 40).bind(2, 2.5).bind(3, "text").bindBlob(4, blob).bind(5, std::nullopt);
  ins.run();
  EXPECT_EQ(db.changes(), 1);
  EXPECT_EQ(db.lastInsertRowid(), 1);

  Statement sel(db, "SELECT i, d, s, b, n FROM t");
  ASSERT_TRUE(sel.step());
  EXPECT_EQ(sel.columnInt64(0), std::int64_t{1} << 40);
  EXPECT_DOUBLE_EQ(sel.columnDouble(1), 2.5);
  EXPECT_EQ(sel.columnText(2), "text");
  EXPECT_EQ(sel.columnBlob(3), blob);
  EXPECT_TRUE(sel.isNull(4));
  EXPECT_EQ(sel.columnOptionalInt64(4), std::nullopt);
  EXPECT_EQ(sel.columnOptionalInt64(0), std::int64_t{1} << 40);
  EXPECT_FALSE(sel.step());
}

TEST(SqliteStatement, EmptyBlobIsNotNull) {
  Database db(":memory:");
  db.exec("CREATE TABLE t (b BLOB NOT NULL)");
  Statement ins(db, "INSERT INTO t VALUES (?)");
  ins.bindBlob(1, "").run();
  EXPECT_EQ(db.queryInt("SELECT count(*) FROM t WHERE b IS NOT NULL"), 1);
}

TEST(SqliteStatement, ResetAllowsReuseWithNewBindings) {
  Database db(":memory:");
  db.exec("CREATE TABLE t (i INTEGER)");
  Statement ins(db, "INSERT INTO t VALUES (?)");
  for (int i = 0; i < 5; ++i) {
    ins.bind(1, i).run();
    ins.reset();
  }
  EXPECT_EQ(countRows(db), 5);
  EXPECT_EQ(db.queryInt("SELECT sum(i) FROM t"), 10);
}

TEST(SqliteTransaction, RollsBackInDestructorUnlessCommitted) {
  Database db(":memory:");
  db.exec("CREATE TABLE t (i INTEGER)");
  {
    Transaction tx(db);
    db.exec("INSERT INTO t VALUES (1)");
    EXPECT_EQ(countRows(db), 1);
  }
  EXPECT_EQ(countRows(db), 0);
  {
    Transaction tx(db);
    db.exec("INSERT INTO t VALUES (2)");
    tx.commit();
  }
  EXPECT_EQ(countRows(db), 1);
  EXPECT_THROW(
      {
        Transaction tx(db);
        db.exec("INSERT INTO t VALUES (3)");
        throw RegistryError("boom");
      },
      RegistryError);
  EXPECT_EQ(countRows(db), 1);
}

TEST(SqliteTransaction, CommitTwiceThrows) {
  Database db(":memory:");
  Transaction tx(db);
  tx.commit();
  EXPECT_THROW(tx.commit(), RegistryError);
}

TEST(SqliteErrors, MessagesNameTheOperationAndSqliteText) {
  Database db(":memory:");
  db.exec("CREATE TABLE t (i INTEGER UNIQUE)");
  const std::string prepare = errorOf([&] { Statement st(db, "SELEC 1"); });
  EXPECT_NE(prepare.find("cep: sqlite: prepare"), std::string::npos) << prepare;
  EXPECT_NE(prepare.find("SELEC 1"), std::string::npos) << prepare;
  EXPECT_NE(prepare.find("syntax error"), std::string::npos) << prepare;

  db.exec("INSERT INTO t VALUES (1)");
  Statement ins(db, "INSERT INTO t VALUES (1)");
  const std::string step = errorOf([&] { ins.run(); });
  EXPECT_NE(step.find("step"), std::string::npos) << step;
  EXPECT_NE(step.find("UNIQUE constraint failed: t.i"), std::string::npos) << step;

  const std::string exec = errorOf([&] { db.exec("DROP TABLE nope"); });
  EXPECT_NE(exec.find("exec"), std::string::npos) << exec;
  EXPECT_NE(exec.find("no such table: nope"), std::string::npos) << exec;

  const std::string bind = errorOf([&] {
    Statement st(db, "SELECT ?");
    st.bind(2, 1);
  });
  EXPECT_NE(bind.find("bind"), std::string::npos) << bind;
  EXPECT_NE(bind.find("column index out of range"), std::string::npos) << bind;
}

TEST(SqliteDatabase, OpenFailureNamesThePath) {
  const std::string msg = errorOf([] { Database db("/nonexistent-cep-dir/sub/x.db"); });
  EXPECT_NE(msg.find("/nonexistent-cep-dir/sub/x.db"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unable to open"), std::string::npos) << msg;
}

TEST(SqliteErrors, ResultCodesChooseTheErrorClass) {
  const auto causeOf = [](int rc) -> std::optional<StorageError::Cause> {
    try {
      throwFor(rc, "sqlite: test");
    } catch (const StorageError& e) {
      return e.cause();
    } catch (const RegistryError&) {
    }
    return std::nullopt;
  };
  EXPECT_EQ(causeOf(SQLITE_BUSY), StorageError::Cause::kBusy);
  EXPECT_EQ(causeOf(SQLITE_BUSY_SNAPSHOT), StorageError::Cause::kBusy);  // extended codes by their primary code
  EXPECT_EQ(causeOf(SQLITE_LOCKED), StorageError::Cause::kBusy);
  EXPECT_EQ(causeOf(SQLITE_FULL), StorageError::Cause::kFull);
  EXPECT_EQ(causeOf(SQLITE_IOERR_READ), StorageError::Cause::kFailure);
  EXPECT_EQ(causeOf(SQLITE_CANTOPEN), StorageError::Cause::kFailure);
  EXPECT_THROW(throwFor(SQLITE_CORRUPT, "sqlite: test"), DataCorruptionError);
  EXPECT_THROW(throwFor(SQLITE_NOTADB, "sqlite: test"), DataCorruptionError);
  EXPECT_EQ(errorOf([] { throwFor(SQLITE_FULL, "sqlite: insert: database or disk is full"); }),
            "cep: sqlite: insert: database or disk is full");
}

TEST(SqliteErrors, ABusyWriterGetsABusyStorageError) {
  // Two connections need a file.
  const std::string path = ::testing::TempDir() + "cep_sqlite_busy_test_" + std::to_string(::getpid()) + ".db";
  const auto removeFiles = [&] {
    for (const char* suffix : {"", "-wal", "-shm"}) std::remove((path + suffix).c_str());
  };
  removeFiles();
  {
    Database first(path);
    Database second(path);
    second.setBusyTimeout(20);
    first.exec("PRAGMA journal_mode=WAL");
    Transaction holding(first);
    try {
      Transaction blocked(second);
      ADD_FAILURE() << "a second writer got the lock";
    } catch (const StorageError& e) {
      EXPECT_EQ(e.cause(), StorageError::Cause::kBusy) << e.what();
    }
    holding.rollback();
  }
  removeFiles();  // after both connections closed, which is when SQLite stops using -wal and -shm
}

}  // namespace
}  // namespace cep::registry::sqlite
