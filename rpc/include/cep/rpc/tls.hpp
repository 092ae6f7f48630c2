#pragma once
/// @file
/// Transport security of CEP's gRPC servers and clients (docs/security.md): TLS with PEM files,
/// mTLS when the server is given a CA for client certificates, and the warning for a server
/// that listens beyond the loopback interface without TLS or without tokens.

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace grpc {
class ChannelCredentials;
class ServerCredentials;
}  // namespace grpc

namespace cep::rpc {

class Authenticator;

/// A server's TLS files (PEM). All empty = no TLS (plaintext).
struct TlsOptions {
  std::filesystem::path cert{};  ///< the server's certificate chain; set = TLS
  std::filesystem::path key{};   ///< the private key of `cert`
  std::filesystem::path
      client_ca{};  ///< CA certificates of the clients; set = mTLS (every client needs a certificate it signed)
  /// TLS is on (`cert` given).
  bool enabled() const noexcept { return !cert.empty(); }
  /// Client certificates are required and verified (`client_ca` given).
  bool mutual() const noexcept { return !client_ca.empty(); }
};

/// The credentials of a server's listening port: insecure when `tls` is empty; else TLS with
/// `cert` and `key`, and with `client_ca` every client must present a certificate signed by it
/// (mTLS: the handshake fails otherwise). Throws InvalidArgument for `cert` without `key` (or
/// the reverse) or `client_ca` without `cert`, Error naming the file that cannot be read, holds
/// no PEM certificate (key), or a key that does not belong to the certificate.
std::shared_ptr<grpc::ServerCredentials> serverCredentials(const TlsOptions& tls);

/// A client's TLS files (PEM). All empty = plaintext.
struct ClientTlsOptions {
  std::filesystem::path ca{};    ///< CA certificates to trust for the server ("" = the system's roots)
  std::filesystem::path cert{};  ///< the client's certificate for mTLS ("" = none)
  std::filesystem::path key{};   ///< its private key
  /// TLS is on (a CA or a client certificate given).
  bool enabled() const noexcept { return !ca.empty() || !cert.empty(); }
};

/// The credentials of a client channel: insecure when `tls` is empty; else TLS trusting `ca`
/// (or the system's roots), presenting `cert`/`key` when given. Throws as serverCredentials()
/// for an unreadable file or an unpaired cert/key.
std::shared_ptr<grpc::ChannelCredentials> channelCredentials(const ClientTlsOptions& tls);

/// True when `listen` ("host:port", "[v6]:port", "unix:PATH") can only be reached from this
/// machine: 127.0.0.0/8, ::1, "localhost", or a Unix socket. "0.0.0.0", "[::]", ":port", other
/// addresses and host names are not loopback.
bool isLoopbackAddress(std::string_view listen);

/// The warning a server prints before listening on `listen`, or nullopt when there is nothing
/// to warn about: a non-loopback address without TLS (traffic and tokens in clear text), or
/// without tokens and without mTLS (anyone who reaches it may call the admin RPCs). Pure.
std::optional<std::string> exposureWarning(std::string_view listen, const TlsOptions& tls, bool tokens);

/// exposureWarning(listen, tls, auth.enabled()), logged with spdlog::warn when there is one;
/// returns it.
std::optional<std::string> warnIfExposed(std::string_view listen, const TlsOptions& tls, const Authenticator& auth);

}  // namespace cep::rpc
