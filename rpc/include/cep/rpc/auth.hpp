#pragma once
/// @file
/// Who is calling: named bearer tokens and client certificates (docs/security.md).
///
/// A token file is text, one `NAME TOKEN` per line (`#` starts a comment line); only its owner
/// may read it (mode 0600 or stricter). A client sends the metadata
/// `authorization: Bearer TOKEN`; the server's Authenticator turns it into the identity
/// "token:NAME". Over mTLS the verified client certificate's common name is an identity too
/// ("cert:CN"). Without a token file a server is open (its default listen address is loopback
/// only) and names callers by their address ("peer:ipv4:127.0.0.1:51234"), which nothing
/// authenticates.

#include <array>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace grpc {
class ClientContext;
class ServerContextBase;
}  // namespace grpc

namespace cep::rpc {

/// One line of a token file.
struct NamedToken {
  std::string name;   ///< the name rule (1 to 128 of A-Z a-z 0-9 _ - .); the identity is "token:<name>"
  std::string token;  ///< the secret: at least kMinTokenLength printable ASCII characters, no blanks
};

/// [characters] shortest token a token file may hold.
inline constexpr std::size_t kMinTokenLength = 16;
/// [bytes] random bytes (from /dev/urandom) in the token ensureTokenFile() writes, as hex.
inline constexpr std::size_t kGeneratedTokenBytes = 32;
/// The name of the token ensureTokenFile() writes.
inline constexpr std::string_view kDefaultTokenName = "operator";

/// The tokens of a token file's text; `source` names it in errors. Throws Error
/// "SOURCE:LINE: ..." for a line that is not `NAME TOKEN`, a name that breaks the name rule, a
/// token that is short or not printable, a repeated name or token (never quoting a token), and
/// "SOURCE: holds no token" for a file without one.
std::vector<NamedToken> parseTokenFile(std::string_view text, const std::string& source);

/// Reads a token file: Error naming the file when it cannot be read, is not a regular file, is
/// larger than 1 MiB, or may be read or written by its group or others ("mode 0644"), plus the
/// errors of parseTokenFile().
std::vector<NamedToken> readTokenFile(const std::filesystem::path& path);

/// The embedded default: when `path` does not exist, creates it (and its parent directories)
/// with mode 0600 and one token named "operator" of kGeneratedTokenBytes random bytes as hex;
/// returns true when it created the file (callers print where it is), false when it existed
/// (left unchanged and unchecked; readTokenFile() checks it). Two processes racing create it
/// once. Throws Error naming the path when it cannot be created.
bool ensureTokenFile(const std::filesystem::path& path);

/// Where the embedded default token file of a registry lives: "cep.token" in the registry's
/// directory (var/cep.token for var/cep.db).
std::filesystem::path defaultTokenFile(const std::filesystem::path& registry);

/// How a server authenticates its callers.
struct AuthOptions {
  /// The token file (readTokenFile()); nullopt = no tokens: admin calls are open (see
  /// Authenticator::identify).
  std::optional<std::filesystem::path> token_file{};
  /// Streams (the Monitor's Stream and Watch) need a token as well, not only admin calls.
  bool require_token_for_streams = false;
  /// The server verifies client certificates against a CA (TlsOptions::client_ca set, mTLS): the
  /// certificate's common name is an identity ("cert:CN"), accepted like a token.
  bool client_certificates = false;
};

/// Identifies the caller of a server call. Immutable after construction: one object may be
/// shared by every service and thread of a server.
class Authenticator {
 public:
  /// Reads the token file if one is given (throws what readTokenFile() throws).
  explicit Authenticator(AuthOptions options = {});

  /// True when a token file is configured: admin calls need a token (or a verified client
  /// certificate).
  bool enabled() const noexcept { return !tokens_.empty(); }
  /// True when streams need a credential too (AuthOptions::require_token_for_streams and enabled()).
  bool streamsRequireToken() const noexcept { return enabled() && options_.require_token_for_streams; }
  /// The options it was built with.
  const AuthOptions& options() const noexcept { return options_; }
  /// Number of tokens of the token file (0 without one).
  std::size_t tokenCount() const noexcept { return tokens_.size(); }

  /// The identity of the caller of an admin call:
  /// - a bearer token (metadata `authorization: Bearer TOKEN`) of the token file: "token:NAME";
  /// - else a client certificate the server verified (AuthOptions::client_certificates): "cert:CN";
  /// - else, without a token file: "peer:<context.peer()>" (unauthenticated; the call is allowed).
  /// Throws UnauthenticatedError when a token file is configured and the call has no credential
  /// ("no token") or a token that is not in the file, or malformed metadata ("wrong token");
  /// the message never repeats what the client sent. Refusals are logged with the peer.
  /// Tokens are compared through their SHA-256 in constant time. Thread-safe.
  std::string identify(const grpc::ServerContextBase& context) const;

  /// The identity of the caller of a stream (Stream, Watch): identify() when
  /// streamsRequireToken(), or when the caller presents a token (a wrong one is refused); else
  /// the certificate's or the peer's identity as identify() would give it, never refused.
  std::string identifyStream(const grpc::ServerContextBase& context) const;

 private:
  struct Entry {
    std::string name;
    std::array<unsigned char, 32> digest{};  ///< SHA-256 of the token
  };
  std::optional<std::string> certificateIdentity(const grpc::ServerContextBase& context) const;

  AuthOptions options_;
  std::vector<Entry> tokens_;
};

/// Adds `authorization: Bearer <token>` to a client call's metadata (before the call starts).
void addBearerToken(grpc::ClientContext& context, std::string_view token);

/// The token a client sends, read from a token file (readTokenFile(): same format and mode
/// check): the one named `name`, or the first one when `name` is empty. Throws Error when the
/// file holds no token of that name.
std::string readClientToken(const std::filesystem::path& path, std::string_view name = {});

}  // namespace cep::rpc
