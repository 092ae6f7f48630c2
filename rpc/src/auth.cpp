#include "cep/rpc/auth.hpp"

#include <fcntl.h>
#include <grpc/grpc_security_constants.h>
#include <grpcpp/client_context.h>
#include <grpcpp/server_context.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>
#include <utility>

#include "cep/core/error.hpp"
#include "cep/core/name_rule.hpp"
#include "cep/rpc/status.hpp"

namespace cep::rpc {
namespace {

namespace fs = std::filesystem;

/// [bytes] largest token file read.
constexpr std::uintmax_t kMaxTokenFileBytes = 1u << 20;
/// [characters] longest token a client may present; longer ones are wrong without hashing them.
constexpr std::size_t kMaxPresentedToken = 4096;

std::string quoted(const fs::path& path) {
  return "'" + quoteExcerpt(path.string(), 200) + "'";
}

std::string octalMode(mode_t mode) {
  char text[8];
  std::snprintf(text, sizeof text, "%04o", static_cast<unsigned>(mode & 07777));
  return text;
}

std::array<unsigned char, 32> sha256(std::string_view text) {
  std::array<unsigned char, 32> digest{};
  unsigned int size = 0;
  if (EVP_Digest(text.data(), text.size(), digest.data(), &size, EVP_sha256(), nullptr) != 1 || size != digest.size()) {
    throw Error("token check: SHA-256 failed");
  }
  return digest;
}

bool blank(char c) {
  return c == ' ' || c == '\t';
}

/// The blank-separated fields of a line.
std::vector<std::string_view> fieldsOf(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t at = 0;
  while (at < line.size()) {
    while (at < line.size() && blank(line[at])) ++at;
    const std::size_t start = at;
    while (at < line.size() && !blank(line[at])) ++at;
    if (at > start) fields.push_back(line.substr(start, at - start));
  }
  return fields;
}

/// Why `token` cannot be a token ("" if it can); never quotes it.
std::string tokenProblem(std::string_view token) {
  if (token.size() < kMinTokenLength) {
    return "is shorter than " + std::to_string(kMinTokenLength) + " characters (" + std::to_string(token.size()) + ")";
  }
  for (const char c : token) {
    if (c < 0x21 || c > 0x7e) return "holds a byte that is not printable ASCII";
  }
  return {};
}

std::string errnoText(int error) {
  return std::generic_category().message(error);
}

/// `n` bytes from /dev/urandom.
std::string randomBytes(std::size_t n) {
  const int fd = ::open("/dev/urandom", O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error("token file: cannot open /dev/urandom: " + errnoText(errno));
  std::string bytes(n, '\0');
  std::size_t got = 0;
  while (got < n) {
    const ssize_t r = ::read(fd, bytes.data() + got, n - got);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) {
      const int error = errno;
      ::close(fd);
      throw Error("token file: cannot read /dev/urandom: " + (r == 0 ? std::string("end of file") : errnoText(error)));
    }
    got += static_cast<std::size_t>(r);
  }
  ::close(fd);
  return bytes;
}

std::string hex(std::string_view bytes) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out;
  out.reserve(bytes.size() * 2);
  for (const char c : bytes) {
    const auto b = static_cast<unsigned char>(c);
    out += kDigits[b >> 4];
    out += kDigits[b & 15];
  }
  return out;
}

/// Writes `text` to a new file `path` (O_EXCL, mode 0600), flushed to disk.
void writeNewPrivateFile(const fs::path& path, const std::string& text) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) throw Error("token file " + quoted(path) + ": cannot create it: " + errnoText(errno));
  // The umask can only remove bits; fchmod makes the mode exactly 0600 whatever it is.
  bool ok = ::fchmod(fd, 0600) == 0;
  std::size_t written = 0;
  while (ok && written < text.size()) {
    const ssize_t w = ::write(fd, text.data() + written, text.size() - written);
    if (w < 0 && errno == EINTR) continue;
    ok = w > 0;
    if (ok) written += static_cast<std::size_t>(w);
  }
  ok = ok && ::fsync(fd) == 0;
  const int error = errno;
  ::close(fd);
  if (!ok) {
    ::unlink(path.c_str());
    throw Error("token file " + quoted(path) + ": cannot write it: " + errnoText(error));
  }
}

/// The token of `authorization: Bearer <token>`, "" when the call has no such metadata;
/// UnauthenticatedError for malformed metadata.
std::string_view presentedToken(const grpc::ServerContextBase& context) {
  const auto& metadata = context.client_metadata();
  const auto it = metadata.find("authorization");
  if (it == metadata.end()) return {};
  const std::string_view value(it->second.data(), it->second.size());
  constexpr std::string_view kScheme = "bearer ";
  if (value.size() <= kScheme.size())
    throw UnauthenticatedError("wrong token: expected 'authorization: Bearer <token>'");
  for (std::size_t i = 0; i < kScheme.size(); ++i) {
    const char c = value[i];
    if ((c >= 'A' && c <= 'Z' ? static_cast<char>(c - 'A' + 'a') : c) != kScheme[i]) {
      throw UnauthenticatedError("wrong token: expected 'authorization: Bearer <token>'");
    }
  }
  std::string_view token = value.substr(kScheme.size());
  while (!token.empty() && blank(token.front())) token.remove_prefix(1);
  while (!token.empty() && blank(token.back())) token.remove_suffix(1);
  if (token.empty()) throw UnauthenticatedError("wrong token: expected 'authorization: Bearer <token>'");
  return token;
}

}  // namespace

std::vector<NamedToken> parseTokenFile(std::string_view text, const std::string& source) {
  std::vector<NamedToken> tokens;
  std::vector<std::size_t> lines;  // where each token was
  std::size_t number = 0;
  while (!text.empty()) {
    const auto nl = text.find('\n');
    std::string_view line = text.substr(0, nl);
    text.remove_prefix(nl == std::string_view::npos ? text.size() : nl + 1);
    ++number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const auto fields = fieldsOf(line);
    if (fields.empty() || fields[0].front() == '#') continue;
    const std::string where = source + ":" + std::to_string(number) + ": ";
    if (fields.size() != 2) {
      throw Error(where + "expected 'NAME TOKEN', got " + std::to_string(fields.size()) + " field" +
                  (fields.size() == 1 ? "" : "s"));
    }
    if (const std::string problem = nameProblem(fields[0]); !problem.empty()) {
      throw Error(where + "token name '" + quoteExcerpt(fields[0]) + "': " + problem);
    }
    const std::string name(fields[0]);
    if (const std::string problem = tokenProblem(fields[1]); !problem.empty()) {
      throw Error(where + "the token of '" + name + "' " + problem);
    }
    for (std::size_t i = 0; i < tokens.size(); ++i) {
      if (tokens[i].name == name) {
        throw Error(where + "token name '" + name + "' repeated (first on line " + std::to_string(lines[i]) + ")");
      }
      if (tokens[i].token == fields[1]) {
        throw Error(where + "the token of '" + name + "' is the one of '" + tokens[i].name + "' (line " +
                    std::to_string(lines[i]) + "): each name needs its own token");
      }
    }
    tokens.push_back({name, std::string(fields[1])});
    lines.push_back(number);
  }
  if (tokens.empty()) throw Error(source + ": holds no token (expected lines 'NAME TOKEN')");
  return tokens;
}

std::vector<NamedToken> readTokenFile(const fs::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw Error("token file " + quoted(path) + ": " + errnoText(errno));
  if (!S_ISREG(st.st_mode)) throw Error("token file " + quoted(path) + ": not a regular file");
  if ((st.st_mode & 077) != 0) {
    throw Error("token file " + quoted(path) + " has mode " + octalMode(st.st_mode) +
                ": its group or others may access it; a token file must be private to its owner (chmod 600 " +
                quoted(path) + ")");
  }
  if (static_cast<std::uintmax_t>(st.st_size) > kMaxTokenFileBytes) {
    throw Error("token file " + quoted(path) + ": " + std::to_string(st.st_size) +
                " bytes, more than the 1 MiB allowed");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("token file " + quoted(path) + ": cannot open it");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error("token file " + quoted(path) + ": cannot read it");
  return parseTokenFile(text.str(), quoteExcerpt(path.string(), 200));
}

bool ensureTokenFile(const fs::path& path) {
  std::error_code ec;
  if (fs::exists(fs::symlink_status(path, ec))) return false;
  if (path.has_parent_path()) {
    fs::create_directories(path.parent_path(), ec);
    if (ec) throw Error("token file " + quoted(path) + ": cannot create its directory: " + ec.message());
  }
  const std::string text =
      "# CEP bearer tokens (docs/security.md): one 'NAME TOKEN' per line; keep this file mode 0600.\n"
      "# A client sends 'authorization: Bearer TOKEN'; the audit log names it 'token:NAME'.\n" +
      std::string(kDefaultTokenName) + " " + hex(randomBytes(kGeneratedTokenBytes)) + "\n";
  // Written whole under a temporary name, then linked into place: link() fails if the file
  // appeared meanwhile, so a racing process never sees a half-written file nor loses its token.
  fs::path temporary = path;
  temporary += ".tmp." + std::to_string(::getpid());
  ::unlink(temporary.c_str());
  writeNewPrivateFile(temporary, text);
  const int linked = ::link(temporary.c_str(), path.c_str());
  const int error = errno;
  ::unlink(temporary.c_str());
  if (linked == 0) return true;
  if (error == EEXIST) return false;
  throw Error("token file " + quoted(path) + ": cannot create it: " + errnoText(error));
}

fs::path defaultTokenFile(const fs::path& registry) {
  return registry.parent_path() / "cep.token";
}

Authenticator::Authenticator(AuthOptions options) : options_(std::move(options)) {
  if (!options_.token_file) return;
  for (auto& t : readTokenFile(*options_.token_file)) tokens_.push_back({t.name, sha256(t.token)});
}

std::optional<std::string> Authenticator::certificateIdentity(const grpc::ServerContextBase& context) const {
  if (!options_.client_certificates) return std::nullopt;
  const auto auth = context.auth_context();
  if (!auth || !auth->IsPeerAuthenticated()) return std::nullopt;
  const auto names = auth->FindPropertyValues(GRPC_X509_CN_PROPERTY_NAME);
  if (names.empty()) return std::nullopt;
  return "cert:" + quoteExcerpt(std::string_view(names.front().data(), names.front().size()), 128);
}

std::string Authenticator::identify(const grpc::ServerContextBase& context) const {
  std::string_view token;
  try {
    token = presentedToken(context);
  } catch (const UnauthenticatedError& e) {
    if (enabled()) {
      spdlog::warn("refused a call from {}: {}", context.peer(), reason(e));
      throw;
    }
  }
  if (!token.empty() && enabled()) {
    if (token.size() <= kMaxPresentedToken) {
      const auto digest = sha256(token);
      const Entry* match = nullptr;
      for (const Entry& entry : tokens_) {
        // Every entry is compared, in constant time, so the time taken says nothing about which
        // digest bytes matched.
        if (CRYPTO_memcmp(entry.digest.data(), digest.data(), digest.size()) == 0) match = &entry;
      }
      if (match) return "token:" + match->name;
    }
    spdlog::warn("refused a call from {}: wrong token", context.peer());
    throw UnauthenticatedError("wrong token: it is not one of the server's tokens");
  }
  if (auto cert = certificateIdentity(context)) return *std::move(cert);
  if (enabled()) {
    spdlog::warn("refused a call from {}: no token", context.peer());
    throw UnauthenticatedError(
        "no token: this call needs the metadata 'authorization: Bearer <token>' with a token of the server's token "
        "file (docs/security.md)");
  }
  return "peer:" + context.peer();
}

std::string Authenticator::identifyStream(const grpc::ServerContextBase& context) const {
  if (streamsRequireToken() || context.client_metadata().count("authorization") > 0) return identify(context);
  if (auto cert = certificateIdentity(context)) return *std::move(cert);
  return "peer:" + context.peer();
}

void addBearerToken(grpc::ClientContext& context, std::string_view token) {
  context.AddMetadata("authorization", "Bearer " + std::string(token));
}

std::string readClientToken(const fs::path& path, std::string_view name) {
  const auto tokens = readTokenFile(path);
  if (name.empty()) return tokens.front().token;
  for (const auto& t : tokens) {
    if (t.name == name) return t.token;
  }
  throw Error("token file " + quoted(path) + " has no token named '" + quoteExcerpt(name) + "'");
}

}  // namespace cep::rpc
