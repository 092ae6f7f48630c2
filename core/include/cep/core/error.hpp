#pragma once
/// @file
/// The exception hierarchy of CEP. Every message starts with "cep: " and names
/// what was wrong (file and line, field, size), so it can be shown to a user as is.

#include <stdexcept>
#include <string>

namespace cep {

/// Base of every error CEP throws on purpose.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(prefixed(what)) {}

 private:
  static std::string prefixed(const std::string& what) {
    return what.rfind("cep: ", 0) == 0 ? what : "cep: " + what;
  }
};

/// The message of a caught error without its "cep: " prefix, to embed in another error's message.
inline std::string reason(const std::exception& e) {
  const std::string w = e.what();
  return w.rfind("cep: ", 0) == 0 ? w.substr(5) : w;
}

/// A caller passed a value that is out of range, of the wrong size, NaN or infinite.
class InvalidArgument : public Error {
 public:
  using Error::Error;
};

/// A recording (CSV file or stream) is malformed. The message names source, line and reason.
class RecordingError : public Error {
 public:
  RecordingError(const std::string& source, std::size_t line, const std::string& reason)
      : Error(source + ":" + std::to_string(line) + ": " + reason), source_(source), line_(line), reason_(reason) {}
  const std::string& source() const noexcept { return source_; }
  /// 1-based line number in the source; 0 when the problem concerns the whole file.
  std::size_t line() const noexcept { return line_; }
  const std::string& reason() const noexcept { return reason_; }

 private:
  std::string source_;
  std::size_t line_;
  std::string reason_;
};

/// A model artifact is corrupt, truncated, of an unknown version, or inconsistent.
class ModelError : public Error {
 public:
  using Error::Error;
};

}  // namespace cep
