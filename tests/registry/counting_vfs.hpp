#pragma once
/// @file
/// A test SQLite VFS that counts the bytes SQLite reads from files (database and WAL), to
/// check which tables a query touches without timing it. While a CountingVfs lives it is the
/// process's default VFS, so every connection opened meanwhile (a Registry, a server's
/// registry) goes through it; memory-mapped reads are declined so that every read is counted.
#include <sqlite3.h>

#include <atomic>
#include <cstdint>
#include <stdexcept>

namespace cep::test {

class CountingVfs {
 public:
  CountingVfs() {
    real_ = sqlite3_vfs_find(nullptr);
    if (real_ == nullptr) throw std::runtime_error("no default SQLite VFS");
    vfs_ = *real_;
    vfs_.szOsFile = static_cast<int>(sizeof(File)) + real_->szOsFile;
    vfs_.zName = "cep-counting";
    vfs_.pAppData = this;
    vfs_.xOpen = &open;
    instance_ = this;
    if (sqlite3_vfs_register(&vfs_, 1) != SQLITE_OK) throw std::runtime_error("cannot register the counting VFS");
  }
  ~CountingVfs() {
    sqlite3_vfs_unregister(&vfs_);
    sqlite3_vfs_register(real_, 1);
    instance_ = nullptr;
  }
  CountingVfs(const CountingVfs&) = delete;
  CountingVfs& operator=(const CountingVfs&) = delete;

  /// [bytes] read through this VFS since it was registered.
  std::uint64_t bytesRead() const noexcept { return bytes_read_.load(); }

 private:
  /// Our file header, followed in the same allocation by the real VFS's file.
  struct File {
    sqlite3_file base;
    sqlite3_file* real;
  };

  static sqlite3_file* realOf(sqlite3_file* f) { return reinterpret_cast<File*>(f)->real; }

  static int open(sqlite3_vfs* vfs, const char* name, sqlite3_file* file, int flags, int* out_flags) {
    auto* self = static_cast<CountingVfs*>(vfs->pAppData);
    auto* f = reinterpret_cast<File*>(file);
    f->real = reinterpret_cast<sqlite3_file*>(f + 1);
    const int rc = self->real_->xOpen(self->real_, name, f->real, flags, out_flags);
    f->base.pMethods = nullptr;
    if (f->real->pMethods == nullptr) return rc;
    if (f->real->pMethods->iVersion < 3) {  // the forwarding table below needs every method
      f->real->pMethods->xClose(f->real);
      return SQLITE_CANTOPEN;
    }
    f->base.pMethods = methods();
    return rc;
  }

  static const sqlite3_io_methods* methods() {
    static const sqlite3_io_methods v3 = {
        3,
        [](sqlite3_file* f) { return realOf(f)->pMethods->xClose(realOf(f)); },
        [](sqlite3_file* f, void* buf, int n, sqlite3_int64 at) {
          if (instance_ != nullptr) instance_->bytes_read_ += static_cast<std::uint64_t>(n);
          return realOf(f)->pMethods->xRead(realOf(f), buf, n, at);
        },
        [](sqlite3_file* f, const void* buf, int n, sqlite3_int64 at) {
          return realOf(f)->pMethods->xWrite(realOf(f), buf, n, at);
        },
        [](sqlite3_file* f, sqlite3_int64 size) { return realOf(f)->pMethods->xTruncate(realOf(f), size); },
        [](sqlite3_file* f, int flags) { return realOf(f)->pMethods->xSync(realOf(f), flags); },
        [](sqlite3_file* f, sqlite3_int64* size) { return realOf(f)->pMethods->xFileSize(realOf(f), size); },
        [](sqlite3_file* f, int lock) { return realOf(f)->pMethods->xLock(realOf(f), lock); },
        [](sqlite3_file* f, int lock) { return realOf(f)->pMethods->xUnlock(realOf(f), lock); },
        [](sqlite3_file* f, int* out) { return realOf(f)->pMethods->xCheckReservedLock(realOf(f), out); },
        [](sqlite3_file* f, int op, void* arg) { return realOf(f)->pMethods->xFileControl(realOf(f), op, arg); },
        [](sqlite3_file* f) { return realOf(f)->pMethods->xSectorSize(realOf(f)); },
        [](sqlite3_file* f) { return realOf(f)->pMethods->xDeviceCharacteristics(realOf(f)); },
        [](sqlite3_file* f, int region, int size, int extend, void volatile** out) {
          return realOf(f)->pMethods->xShmMap(realOf(f), region, size, extend, out);
        },
        [](sqlite3_file* f, int offset, int n, int flags) {
          return realOf(f)->pMethods->xShmLock(realOf(f), offset, n, flags);
        },
        [](sqlite3_file* f) { realOf(f)->pMethods->xShmBarrier(realOf(f)); },
        [](sqlite3_file* f, int remove) { return realOf(f)->pMethods->xShmUnmap(realOf(f), remove); },
        // No memory map: SQLite then reads through xRead, where the bytes are counted.
        [](sqlite3_file*, sqlite3_int64, int, void** out) {
          *out = nullptr;
          return SQLITE_OK;
        },
        [](sqlite3_file*, sqlite3_int64, void*) { return SQLITE_OK; },
    };
    return &v3;
  }

  sqlite3_vfs vfs_{};
  sqlite3_vfs* real_ = nullptr;
  std::atomic<std::uint64_t> bytes_read_{0};
  static inline CountingVfs* instance_ = nullptr;
};

}  // namespace cep::test
