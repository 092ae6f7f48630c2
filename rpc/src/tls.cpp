#include "cep/rpc/tls.hpp"

#include <arpa/inet.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/security/server_credentials.h>
#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/x509.h>
#include <spdlog/spdlog.h>

#include <cerrno>
#include <fstream>
#include <memory>
#include <sstream>
#include <system_error>

#include "cep/core/error.hpp"
#include "cep/core/name_rule.hpp"
#include "cep/rpc/auth.hpp"

namespace cep::rpc {
namespace {

namespace fs = std::filesystem;

std::string quoted(const fs::path& path) {
  return "'" + quoteExcerpt(path.string(), 200) + "'";
}

/// The bytes of a PEM file; `what` names it in errors ("TLS certificate").
std::string readPem(const fs::path& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw Error(what + " file " + quoted(path) + ": cannot read it (" + std::generic_category().message(errno) + ")");
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error(what + " file " + quoted(path) + ": cannot read it");
  return text.str();
}

struct BioFree {
  void operator()(BIO* b) const { BIO_free(b); }
};
struct X509Free {
  void operator()(X509* x) const { X509_free(x); }
};
struct KeyFree {
  void operator()(EVP_PKEY* k) const { EVP_PKEY_free(k); }
};

std::unique_ptr<BIO, BioFree> bioOf(const std::string& pem) {
  return std::unique_ptr<BIO, BioFree>(BIO_new_mem_buf(pem.data(), static_cast<int>(pem.size())));
}

std::unique_ptr<X509, X509Free> firstCertificate(const std::string& pem, const fs::path& path,
                                                 const std::string& what) {
  auto bio = bioOf(pem);
  std::unique_ptr<X509, X509Free> cert(bio ? PEM_read_bio_X509(bio.get(), nullptr, nullptr, nullptr) : nullptr);
  ERR_clear_error();
  if (!cert) throw Error(what + " file " + quoted(path) + ": holds no PEM certificate");
  return cert;
}

/// Checks the certificate and key files and that the key is the certificate's: gRPC would only
/// fail to open the port, without saying why.
void checkKeyPair(const std::string& cert_pem, const fs::path& cert_path, const std::string& key_pem,
                  const fs::path& key_path) {
  const auto cert = firstCertificate(cert_pem, cert_path, "TLS certificate");
  auto bio = bioOf(key_pem);
  std::unique_ptr<EVP_PKEY, KeyFree> key(bio ? PEM_read_bio_PrivateKey(bio.get(), nullptr, nullptr, nullptr) : nullptr);
  ERR_clear_error();
  if (!key) throw Error("TLS key file " + quoted(key_path) + ": holds no PEM private key (or one with a passphrase)");
  const int matches = X509_check_private_key(cert.get(), key.get());
  ERR_clear_error();
  if (matches != 1) {
    throw Error("TLS key file " + quoted(key_path) + " is not the key of the certificate " + quoted(cert_path));
  }
}

void requirePair(const fs::path& cert, const fs::path& key, const std::string& who) {
  if (cert.empty() != key.empty()) {
    throw InvalidArgument(who + ": a TLS certificate needs its key and a key its certificate (got only the " +
                          (cert.empty() ? "key " + quoted(key) : "certificate " + quoted(cert)) + ")");
  }
}

/// The host part of "host:port", "[v6]:port" or "host".
std::string_view hostOf(std::string_view listen) {
  if (!listen.empty() && listen.front() == '[') {
    const auto close = listen.find(']');
    return close == std::string_view::npos ? listen.substr(1) : listen.substr(1, close - 1);
  }
  const auto colon = listen.rfind(':');
  if (colon != std::string_view::npos && listen.find(':') == colon) return listen.substr(0, colon);
  return listen;  // no port, or a bare IPv6 address
}

}  // namespace

std::shared_ptr<grpc::ServerCredentials> serverCredentials(const TlsOptions& tls) {
  requirePair(tls.cert, tls.key, "server");
  if (!tls.enabled()) {
    if (tls.mutual()) {
      throw InvalidArgument("server: a client CA " + quoted(tls.client_ca) +
                            " needs TLS: give the server's certificate and key too");
    }
    return grpc::InsecureServerCredentials();
  }
  grpc::SslServerCredentialsOptions ssl(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
  grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
  pair.cert_chain = readPem(tls.cert, "TLS certificate");
  pair.private_key = readPem(tls.key, "TLS key");
  checkKeyPair(pair.cert_chain, tls.cert, pair.private_key, tls.key);
  ssl.pem_key_cert_pairs.push_back(std::move(pair));
  if (tls.mutual()) {
    ssl.pem_root_certs = readPem(tls.client_ca, "TLS client CA");
    firstCertificate(ssl.pem_root_certs, tls.client_ca, "TLS client CA");
    ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  return grpc::SslServerCredentials(ssl);
}

std::shared_ptr<grpc::ChannelCredentials> channelCredentials(const ClientTlsOptions& tls) {
  requirePair(tls.cert, tls.key, "client");
  if (!tls.enabled()) return grpc::InsecureChannelCredentials();
  grpc::SslCredentialsOptions ssl;
  if (!tls.ca.empty()) {
    ssl.pem_root_certs = readPem(tls.ca, "TLS CA");
    firstCertificate(ssl.pem_root_certs, tls.ca, "TLS CA");
  }
  if (!tls.cert.empty()) {
    ssl.pem_cert_chain = readPem(tls.cert, "TLS certificate");
    ssl.pem_private_key = readPem(tls.key, "TLS key");
    checkKeyPair(ssl.pem_cert_chain, tls.cert, ssl.pem_private_key, tls.key);
  }
  return grpc::SslCredentials(ssl);
}

bool isLoopbackAddress(std::string_view listen) {
  if (listen.rfind("unix:", 0) == 0 || listen.rfind("unix-abstract:", 0) == 0) return true;
  const std::string host(hostOf(listen));
  if (host == "localhost") return true;
  in_addr v4{};
  if (::inet_pton(AF_INET, host.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
  in6_addr v6{};
  if (::inet_pton(AF_INET6, host.c_str(), &v6) == 1) {
    if (IN6_IS_ADDR_LOOPBACK(&v6)) return true;
    return IN6_IS_ADDR_V4MAPPED(&v6) && v6.s6_addr[12] == 127;
  }
  return false;
}

std::optional<std::string> exposureWarning(std::string_view listen, const TlsOptions& tls, bool tokens) {
  if (isLoopbackAddress(listen)) return std::nullopt;
  const bool open_admin = !tokens && !tls.mutual();
  if (tls.enabled() && !open_admin) return std::nullopt;
  std::string text = "listening on '" + quoteExcerpt(listen, 100) + "', which other machines can reach, ";
  if (!tls.enabled() && open_admin) {
    text +=
        "without TLS and without tokens: anyone who reaches it can read the traffic and call the admin RPCs "
        "(activate, rollback, training, uploads); use --tls-cert/--tls-key and --token-file";
  } else if (!tls.enabled()) {
    text += "without TLS: the tokens and the data cross the network in clear text; use --tls-cert/--tls-key";
  } else {
    text +=
        "without tokens: anyone who reaches it can call the admin RPCs (activate, rollback, training, uploads); "
        "use --token-file or --tls-client-ca";
  }
  return text + " (docs/security.md)";
}

std::optional<std::string> warnIfExposed(std::string_view listen, const TlsOptions& tls, const Authenticator& auth) {
  auto warning = exposureWarning(listen, tls, auth.enabled());
  if (warning) spdlog::warn("{}", *warning);
  return warning;
}

}  // namespace cep::rpc
