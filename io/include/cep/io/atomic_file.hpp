#pragma once
/// @file
/// Whole-file reads and atomic whole-file writes, with the OS reason in every error.

#include <filesystem>
#include <string>
#include <string_view>

#include "cep/core/error.hpp"

namespace cep::io {

/// A file could not be read; reason() is the OS reason alone ("No such file or directory",
/// "it is a directory").
class FileReadError : public Error {
 public:
  FileReadError(const std::filesystem::path& path, const std::string& reason)
      : Error("cannot read '" + path.string() + "': " + reason), reason_(reason) {}
  const std::string& reason() const noexcept { return reason_; }

 private:
  std::string reason_;
};

/// The whole content of the file at `path`. Throws FileReadError "cannot read '<path>': <OS
/// reason>" (also when `path` is a directory).
std::string readFile(const std::filesystem::path& path);

/// Writes `bytes` to `path` so that `path` is never seen half-written: the bytes go to
/// `path` + ".tmp", are flushed to disk (fsync), then renamed over `path`, and the directory is
/// synced. Throws cep::Error "<what>: cannot <step> '<file>': <OS reason>" when a step fails;
/// the temporary file is removed then and an existing `path` is left as it was.
void writeFileAtomically(const std::filesystem::path& path, std::string_view bytes, std::string_view what);

}  // namespace cep::io
