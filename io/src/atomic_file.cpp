#include "cep/io/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <system_error>
#include <utility>


namespace cep::io {
namespace {

std::string osError(int err) { return std::error_code(err, std::generic_category()).message(); }

/// Owns a file descriptor; closes it (ignoring errors) unless released.
class FdGuard {
 public:
  explicit FdGuard(int fd) : fd_(fd) {}
  FdGuard(const FdGuard&) = delete;
  FdGuard& operator=(const FdGuard&) = delete;
  ~FdGuard() {
    if (fd_ >= 0) ::close(fd_);
  }
  int get() const noexcept { return fd_; }
  int release() noexcept { return std::exchange(fd_, -1); }

 private:
  int fd_;
};

}  // namespace

std::string readFile(const std::filesystem::path& path) {
  const auto fail = [&](int err) -> std::string { throw FileReadError(path, osError(err)); };
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw FileReadError(path, "it is a directory");
  FdGuard fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) return fail(errno);
  std::string text;
  char block[1 << 16];
  while (true) {
    const ssize_t n = ::read(fd.get(), block, sizeof block);
    if (n < 0) {
      if (errno == EINTR) continue;
      return fail(errno);
    }
    if (n == 0) break;
    text.append(block, static_cast<std::size_t>(n));
  }
  return text;
}

void writeFileAtomically(const std::filesystem::path& path, std::string_view bytes, std::string_view what) {
  std::filesystem::path tmp = path;
  tmp += ".tmp";
  const std::string prefix = std::string(what) + ": ";
  FdGuard fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
  if (fd.get() < 0) throw Error(prefix + "cannot create '" + tmp.string() + "': " + osError(errno));
  const auto failAndRemove = [&](const std::string& step, int err) {
    if (fd.get() >= 0) ::close(fd.release());
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw Error(prefix + "cannot " + step + " '" + tmp.string() + "': " + osError(err));
  };
  while (!bytes.empty()) {
    const ssize_t n = ::write(fd.get(), bytes.data(), bytes.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      failAndRemove("write", errno);
    }
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
  if (::fsync(fd.get()) != 0) failAndRemove("flush", errno);
  if (::close(fd.release()) != 0) failAndRemove("close", errno);
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    const std::string reason = ec.message();
    std::filesystem::remove(tmp, ec);
    throw Error(prefix + "cannot rename '" + tmp.string() + "' to '" + path.string() + "': " + reason);
  }
  // Make the rename itself durable; failing to sync the directory does not undo a complete file.
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

}  // namespace cep::io
