// Tests of cep/rpc/tls.hpp: TLS and mTLS over real connections on 127.0.0.1 with certificates
// the `openssl` command makes in the test's directory, the errors for unusable files, and the
// decision to warn about an exposed listen address (no real non-loopback bind).
#include "cep/rpc/tls.hpp"

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "cep/core/error.hpp"
#include "cep/rpc/auth.hpp"
#include "rpc/identity_server.hpp"
#include "support/tls_files.hpp"

namespace cep {
namespace {

namespace fs = std::filesystem;
using rpc_test::Answer;
using rpc_test::ask;
using rpc_test::IdentityServer;
using rpc_test::insecureChannel;

template <class F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return {};
}

// --- The exposure warning -------------------------------------------------------------------

TEST(Tls, LoopbackAddressesAreTold) {
  for (const char* local : {"127.0.0.1:50061", "127.1.2.3:1", "localhost:50061", "[::1]:50061", "::1",
                            "[::ffff:127.0.0.1]:5", "unix:/run/cep.sock", "unix-abstract:cep", "127.0.0.1"}) {
    EXPECT_TRUE(rpc::isLoopbackAddress(local)) << local;
  }
  for (const char* exposed : {"0.0.0.0:50061", "[::]:50061", ":50061", "192.168.1.20:50061", "10.0.0.1:1",
                              "cell-7.example:50061", "[2001:db8::1]:50061", "128.0.0.1:1", "", "localhost.evil:1"}) {
    EXPECT_FALSE(rpc::isLoopbackAddress(exposed)) << exposed;
  }
}

TEST(Tls, WarnsAboutANonLoopbackAddressWithoutTlsOrTokens) {
  const rpc::TlsOptions none;
  const rpc::TlsOptions tls{.cert = "s.pem", .key = "s.key"};
  const rpc::TlsOptions mtls{.cert = "s.pem", .key = "s.key", .client_ca = "ca.pem"};
  // Loopback: never.
  EXPECT_FALSE(rpc::exposureWarning("127.0.0.1:50061", none, false));
  EXPECT_FALSE(rpc::exposureWarning("[::1]:50061", none, true));
  // Neither TLS nor tokens.
  const auto both = rpc::exposureWarning("0.0.0.0:50061", none, false);
  ASSERT_TRUE(both);
  EXPECT_NE(both->find("'0.0.0.0:50061'"), std::string::npos) << *both;
  EXPECT_NE(both->find("without TLS and without tokens"), std::string::npos) << *both;
  EXPECT_NE(both->find("--token-file"), std::string::npos) << *both;
  // Tokens in clear text.
  const auto clear = rpc::exposureWarning("192.168.1.20:50061", none, true);
  ASSERT_TRUE(clear);
  EXPECT_NE(clear->find("without TLS:"), std::string::npos) << *clear;
  EXPECT_NE(clear->find("--tls-cert"), std::string::npos) << *clear;
  // TLS, but anyone may call the admin RPCs.
  const auto open = rpc::exposureWarning("[::]:50061", tls, false);
  ASSERT_TRUE(open);
  EXPECT_NE(open->find("without tokens"), std::string::npos) << *open;
  // Protected: TLS with tokens, or mTLS (every client holds a certificate the CA signed).
  EXPECT_FALSE(rpc::exposureWarning("0.0.0.0:50061", tls, true));
  EXPECT_FALSE(rpc::exposureWarning("0.0.0.0:50061", mtls, false));
  // warnIfExposed decides the same from an Authenticator.
  EXPECT_TRUE(rpc::warnIfExposed("0.0.0.0:1", tls, rpc::Authenticator()));
  EXPECT_FALSE(rpc::warnIfExposed("127.0.0.1:1", none, rpc::Authenticator()));
}

// --- Real TLS -------------------------------------------------------------------------------

class TlsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("cep_rpc_tls_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    files_ = new test::TlsFiles(*dir_);
    files_->makeClient("robot", "robot-cell-1");
    files_->makeClient("rogue", "robot-cell-1", true);
  }
  static void TearDownTestSuite() {
    delete files_;
    fs::remove_all(*dir_);
    delete dir_;
  }

  static rpc::TlsOptions serverTls(bool mutual) {
    return {.cert = files_->serverCert(), .key = files_->serverKey(), .client_ca = mutual ? files_->ca() : fs::path()};
  }
  static std::shared_ptr<grpc::Channel> channel(const std::string& address, const rpc::ClientTlsOptions& tls) {
    return grpc::CreateChannel(address, rpc::channelCredentials(tls));
  }

  static fs::path* dir_;
  static test::TlsFiles* files_;
};

fs::path* TlsTest::dir_ = nullptr;
test::TlsFiles* TlsTest::files_ = nullptr;

TEST_F(TlsTest, AClientTrustingTheCaConnectsAnInsecureOneDoesNot) {
  IdentityServer server({}, serverTls(false));
  const Answer trusted = ask(channel(server.address(), {.ca = files_->ca()}), "");
  ASSERT_TRUE(trusted.status.ok()) << trusted.status.error_message();
  EXPECT_EQ(trusted.identity.rfind("peer:ipv4:127.0.0.1:", 0), 0U) << trusted.identity;

  const Answer plaintext = ask(insecureChannel(server.address()), "");
  EXPECT_EQ(plaintext.status.error_code(), grpc::StatusCode::UNAVAILABLE) << plaintext.status.error_message();
  // A CA that did not sign the server's certificate: the client refuses the server.
  const Answer wrong_ca = ask(channel(server.address(), {.ca = dir_->string() + "/rogue_ca.pem"}), "");
  EXPECT_EQ(wrong_ca.status.error_code(), grpc::StatusCode::UNAVAILABLE) << wrong_ca.status.error_message();
}

TEST_F(TlsTest, MutualTlsNamesTheCallerByItsCertificate) {
  IdentityServer server({.client_certificates = true}, serverTls(true));
  const rpc::ClientTlsOptions robot{.ca = files_->ca(), .cert = files_->cert("robot"), .key = files_->key("robot")};
  const Answer admin = ask(channel(server.address(), robot), "");
  ASSERT_TRUE(admin.status.ok()) << admin.status.error_message();
  EXPECT_EQ(admin.identity, "cert:robot-cell-1");
  EXPECT_EQ(ask(channel(server.address(), robot), "", true).identity, "cert:robot-cell-1");

  // No client certificate, or one another CA signed: no connection.
  const Answer anonymous = ask(channel(server.address(), {.ca = files_->ca()}), "");
  EXPECT_EQ(anonymous.status.error_code(), grpc::StatusCode::UNAVAILABLE) << anonymous.status.error_message();
  const rpc::ClientTlsOptions rogue{.ca = files_->ca(), .cert = files_->cert("rogue"), .key = files_->key("rogue")};
  const Answer impostor = ask(channel(server.address(), rogue), "");
  EXPECT_EQ(impostor.status.error_code(), grpc::StatusCode::UNAVAILABLE) << impostor.status.error_message();
}

TEST_F(TlsTest, WithTokensAndMutualTlsATokenNamesTheCallerFirst) {
  const fs::path token_file = *dir_ / "mtls.token";
  std::ofstream(token_file) << "alice alice-0123456789abcdef\n";
  fs::permissions(token_file, fs::perms::owner_read | fs::perms::owner_write);
  IdentityServer server({.token_file = token_file, .client_certificates = true}, serverTls(true));
  const rpc::ClientTlsOptions robot{.ca = files_->ca(), .cert = files_->cert("robot"), .key = files_->key("robot")};
  EXPECT_EQ(ask(channel(server.address(), robot), "Bearer alice-0123456789abcdef").identity, "token:alice");
  // The verified certificate alone is a credential too.
  EXPECT_EQ(ask(channel(server.address(), robot), "").identity, "cert:robot-cell-1");
  // A wrong token is refused even with a good certificate.
  EXPECT_EQ(ask(channel(server.address(), robot), "Bearer wrong-wrong-wrong-wrong").status.error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
}

TEST_F(TlsTest, ACertificateIsNoIdentityUnlessTheServerVerifiesThem) {
  // client_certificates off: even over mTLS the caller is its address (the options say whether
  // the server's credentials verify client certificates).
  IdentityServer server({}, serverTls(true));
  const rpc::ClientTlsOptions robot{.ca = files_->ca(), .cert = files_->cert("robot"), .key = files_->key("robot")};
  const Answer answer = ask(channel(server.address(), robot), "");
  ASSERT_TRUE(answer.status.ok()) << answer.status.error_message();
  EXPECT_EQ(answer.identity.rfind("peer:", 0), 0U) << answer.identity;
}

TEST_F(TlsTest, UnusableFilesAreNamed) {
  const fs::path missing = *dir_ / "missing.pem";
  std::string e = errorOf([&] { rpc::serverCredentials({.cert = missing, .key = files_->serverKey()}); });
  EXPECT_NE(e.find("TLS certificate file '" + missing.string() + "': cannot read it"), std::string::npos) << e;
  e = errorOf([&] { rpc::serverCredentials({.cert = files_->serverCert(), .key = missing}); });
  EXPECT_NE(e.find("TLS key file '" + missing.string() + "'"), std::string::npos) << e;
  // Another certificate's key.
  e = errorOf([&] { rpc::serverCredentials({.cert = files_->serverCert(), .key = files_->key("robot")}); });
  EXPECT_NE(e.find("is not the key of the certificate"), std::string::npos) << e;
  // Not PEM.
  const fs::path junk = *dir_ / "junk.pem";
  std::ofstream(junk) << "not a certificate\n";
  e = errorOf([&] { rpc::serverCredentials({.cert = junk, .key = files_->serverKey()}); });
  EXPECT_NE(e.find("'" + junk.string() + "': holds no PEM certificate"), std::string::npos) << e;
  e = errorOf(
      [&] { rpc::serverCredentials({.cert = files_->serverCert(), .key = files_->serverKey(), .client_ca = junk}); });
  EXPECT_NE(e.find("TLS client CA file '" + junk.string() + "'"), std::string::npos) << e;
  // Half a pair, a client CA without TLS.
  EXPECT_THROW(rpc::serverCredentials({.cert = files_->serverCert()}), InvalidArgument);
  EXPECT_THROW(rpc::serverCredentials({.client_ca = files_->ca()}), InvalidArgument);
  EXPECT_THROW(rpc::channelCredentials({.ca = files_->ca(), .cert = files_->cert("robot")}), InvalidArgument);
  e = errorOf([&] { rpc::channelCredentials({.ca = missing}); });
  EXPECT_NE(e.find("TLS CA file '" + missing.string() + "'"), std::string::npos) << e;
}

}  // namespace
}  // namespace cep
