// Tests of cep/rpc/auth.hpp: token files (format, mode, the embedded default) and the
// Authenticator over real gRPC calls on 127.0.0.1 (synchronous and callback handlers).
#include "cep/rpc/auth.hpp"

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include "cep/core/error.hpp"
#include "rpc/identity_server.hpp"

namespace cep {
namespace {

namespace fs = std::filesystem;
using rpc_test::Answer;
using rpc_test::ask;
using rpc_test::IdentityServer;
using rpc_test::insecureChannel;
using namespace std::chrono_literals;

constexpr const char* kAlice = "alice-0123456789abcdef";
constexpr const char* kBob = "bob-fedcba9876543210";

/// The message of what `f` throws as cep::Error ("" if it throws nothing).
template <class F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return {};
}

class TokenFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("cep_rpc_auth_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// Writes `text` to `name` in the test directory with `mode`.
  fs::path file(const std::string& name, const std::string& text, mode_t mode = 0600) const {
    const fs::path path = dir_ / name;
    std::ofstream(path) << text;
    ::chmod(path.c_str(), mode);
    return path;
  }

  fs::path dir_;
};

// --- Format ---------------------------------------------------------------------------------

TEST(TokenFile, ReadsNamedTokensSkippingCommentsAndBlankLines) {
  const std::string text = std::string("# who may administer the registry\n\n  alice   ") + kAlice +
                           "  \r\n\t# another comment\nbob\t" + kBob + "\n";
  const auto tokens = rpc::parseTokenFile(text, "t.token");
  ASSERT_EQ(tokens.size(), 2U);
  EXPECT_EQ(tokens[0].name, "alice");
  EXPECT_EQ(tokens[0].token, kAlice);
  EXPECT_EQ(tokens[1].name, "bob");
  EXPECT_EQ(tokens[1].token, kBob);
}

TEST(TokenFile, RefusesAMalformedLineNamingItsNumberWithoutQuotingTheToken) {
  const std::string secret = "s3cr3t-s3cr3t-s3cr3t";
  const std::string text = "# c\nalice " + std::string(kAlice) + "\nbob " + secret + " extra\n";
  const std::string e = errorOf([&] { rpc::parseTokenFile(text, "t.token"); });
  EXPECT_NE(e.find("t.token:3: expected 'NAME TOKEN', got 3 fields"), std::string::npos) << e;
  EXPECT_EQ(e.find(secret), std::string::npos) << e;
  const std::string one = errorOf([] { rpc::parseTokenFile("alice\n", "t.token"); });
  EXPECT_NE(one.find("t.token:1: expected 'NAME TOKEN', got 1 field"), std::string::npos) << one;
}

TEST(TokenFile, RefusesBadNamesShortOrUnprintableTokensAndRepeats) {
  const auto e = [](const std::string& text) { return errorOf([&] { rpc::parseTokenFile(text, "t"); }); };
  EXPECT_NE(e("al/ice " + std::string(kAlice)).find("t:1: token name 'al/ice'"), std::string::npos);
  const std::string short_token = e("alice short-secret");
  EXPECT_NE(short_token.find("t:1: the token of 'alice' is shorter than 16 characters (12)"), std::string::npos)
      << short_token;
  EXPECT_EQ(short_token.find("short-secret"), std::string::npos) << short_token;
  EXPECT_NE(e("alice " + std::string(kAlice) + "\x7f").find("not printable ASCII"), std::string::npos);
  const std::string name_twice = e("alice " + std::string(kAlice) + "\nalice " + kBob);
  EXPECT_NE(name_twice.find("t:2: token name 'alice' repeated (first on line 1)"), std::string::npos) << name_twice;
  const std::string token_twice = e("alice " + std::string(kAlice) + "\n\nbob " + kAlice);
  EXPECT_NE(token_twice.find("t:3: the token of 'bob' is the one of 'alice' (line 1)"), std::string::npos)
      << token_twice;
  EXPECT_EQ(token_twice.find(kAlice), std::string::npos) << token_twice;
  EXPECT_NE(e("# only comments\n\n").find("t: holds no token"), std::string::npos);
}

// --- Files ----------------------------------------------------------------------------------

TEST_F(TokenFileTest, RefusesAFileOthersMayReadNamingTheFileAndItsMode) {
  const fs::path open_file = file("open.token", std::string("alice ") + kAlice + "\n", 0644);
  const std::string e = errorOf([&] { rpc::readTokenFile(open_file); });
  EXPECT_NE(e.find(open_file.string()), std::string::npos) << e;
  EXPECT_NE(e.find("has mode 0644"), std::string::npos) << e;
  EXPECT_NE(e.find("chmod 600"), std::string::npos) << e;
  const fs::path group_writable = file("group.token", std::string("alice ") + kAlice + "\n", 0620);
  EXPECT_NE(errorOf([&] { rpc::readTokenFile(group_writable); }).find("has mode 0620"), std::string::npos);
  // The same file, private to its owner, is read.
  ::chmod(open_file.c_str(), 0600);
  EXPECT_EQ(rpc::readTokenFile(open_file).at(0).name, "alice");
  ::chmod(open_file.c_str(), 0400);
  EXPECT_EQ(rpc::readTokenFile(open_file).at(0).name, "alice");
}

TEST_F(TokenFileTest, NamesTheFileItCannotRead) {
  const fs::path missing = dir_ / "missing.token";
  const std::string e = errorOf([&] { rpc::readTokenFile(missing); });
  EXPECT_NE(e.find("token file '" + missing.string() + "'"), std::string::npos) << e;
  fs::create_directories(dir_ / "a_dir");
  ::chmod((dir_ / "a_dir").c_str(), 0700);
  EXPECT_NE(errorOf([&] { rpc::readTokenFile(dir_ / "a_dir"); }).find("not a regular file"), std::string::npos);
  const fs::path bad = file("bad.token", "alice\n");
  EXPECT_NE(errorOf([&] { rpc::readTokenFile(bad); }).find(bad.string() + ":1: expected"), std::string::npos);
}

TEST_F(TokenFileTest, EnsureCreatesAPrivateFileWithARandomOperatorTokenOnce) {
  const fs::path path = dir_ / "var" / "deeper" / "cep.token";
  ASSERT_TRUE(rpc::ensureTokenFile(path));
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600U);
  const auto tokens = rpc::readTokenFile(path);
  ASSERT_EQ(tokens.size(), 1U);
  EXPECT_EQ(tokens[0].name, "operator");
  EXPECT_EQ(tokens[0].token.size(), 2 * rpc::kGeneratedTokenBytes);
  EXPECT_EQ(tokens[0].token.find_first_not_of("0123456789abcdef"), std::string::npos) << tokens[0].token;

  // An existing file is left as it is.
  EXPECT_FALSE(rpc::ensureTokenFile(path));
  EXPECT_EQ(rpc::readTokenFile(path).at(0).token, tokens[0].token);
  // No temporary file is left next to it.
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(path.parent_path())) ++entries;
  EXPECT_EQ(entries, 1U);

  // Another default file gets another token.
  const fs::path other = dir_ / "other.token";
  ASSERT_TRUE(rpc::ensureTokenFile(other));
  EXPECT_NE(rpc::readTokenFile(other).at(0).token, tokens[0].token);
}

TEST(TokenFile, TheDefaultLivesNextToTheRegistry) {
  EXPECT_EQ(rpc::defaultTokenFile("var/cep.db"), fs::path("var/cep.token"));
  EXPECT_EQ(rpc::defaultTokenFile("/srv/cell/registry.db"), fs::path("/srv/cell/cep.token"));
  EXPECT_EQ(rpc::defaultTokenFile("cep.db"), fs::path("cep.token"));
}

TEST_F(TokenFileTest, AClientReadsItsTokenByNameOrTheFirst) {
  const fs::path path = file("client.token", std::string("alice ") + kAlice + "\nbob " + kBob + "\n");
  EXPECT_EQ(rpc::readClientToken(path), kAlice);
  EXPECT_EQ(rpc::readClientToken(path, "bob"), kBob);
  EXPECT_NE(errorOf([&] { rpc::readClientToken(path, "carol"); }).find("has no token named 'carol'"),
            std::string::npos);
}

// --- The Authenticator over gRPC ------------------------------------------------------------

class AuthenticatorTest : public TokenFileTest {
 protected:
  rpc::AuthOptions withTokens(bool streams = false) const {
    return {.token_file = file("server.token", std::string("alice ") + kAlice + "\nbob " + kBob + "\n"),
            .require_token_for_streams = streams};
  }
};

TEST_F(AuthenticatorTest, WithoutATokenFileEveryCallerIsItsPeerAddress) {
  const rpc::Authenticator none;
  EXPECT_FALSE(none.enabled());
  IdentityServer server({});
  const auto channel = insecureChannel(server.address());
  for (const std::string& authorization : {std::string(), std::string("Bearer ") + kAlice, std::string("Basic x")}) {
    const Answer admin = ask(channel, authorization);
    ASSERT_TRUE(admin.status.ok()) << admin.status.error_message();
    EXPECT_EQ(admin.identity.rfind("peer:ipv4:127.0.0.1:", 0), 0U) << admin.identity;
    const Answer stream = ask(channel, authorization, true);
    ASSERT_TRUE(stream.status.ok()) << stream.status.error_message();
    EXPECT_EQ(stream.identity.rfind("peer:ipv4:127.0.0.1:", 0), 0U) << stream.identity;
  }
}

TEST_F(AuthenticatorTest, AKnownTokenNamesItsHolder) {
  const auto options = withTokens();
  EXPECT_TRUE(rpc::Authenticator(options).enabled());
  EXPECT_EQ(rpc::Authenticator(options).tokenCount(), 2U);
  IdentityServer server(options);
  const auto channel = insecureChannel(server.address());
  EXPECT_EQ(ask(channel, std::string("Bearer ") + kAlice).identity, "token:alice");
  EXPECT_EQ(ask(channel, std::string("Bearer ") + kBob).identity, "token:bob");
  EXPECT_EQ(ask(channel, std::string("bearer  ") + kBob + " ").identity, "token:bob");  // scheme case, blanks
  EXPECT_EQ(ask(channel, std::string("Bearer ") + kBob, true).identity, "token:bob");

  // Through the client helpers.
  auto stub = rpc_test::pb::Registry::NewStub(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + 10s);
  rpc::addBearerToken(context, rpc::readClientToken(*options.token_file, "bob"));
  rpc_test::pb::ListModelsResponse response;
  ASSERT_TRUE(stub->ListModels(&context, {}, &response).ok());
  EXPECT_EQ(context.GetServerTrailingMetadata().find("cep-identity")->second, "token:bob");
}

TEST_F(AuthenticatorTest, NoTokenOrAWrongOneIsRefusedWithoutEchoingIt) {
  IdentityServer server(withTokens());
  const auto channel = insecureChannel(server.address());
  const Answer none = ask(channel, "");
  EXPECT_EQ(none.status.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(none.status.error_message().rfind("cep: no token", 0), 0U) << none.status.error_message();
  EXPECT_TRUE(none.identity.empty());

  const std::string wrong_token = "mallory-guess-0123456789";
  for (const std::string& authorization :
       {"Bearer " + wrong_token, "Bearer " + std::string(kAlice) + "x", "Bearer " + std::string(kAlice).substr(1),
        "Basic " + wrong_token, std::string("Bearer"), "Bearer " + std::string(5000, 'a')}) {
    const Answer refused = ask(channel, authorization);
    EXPECT_EQ(refused.status.error_code(), grpc::StatusCode::UNAUTHENTICATED) << authorization.substr(0, 40);
    EXPECT_EQ(refused.status.error_message().rfind("cep: wrong token", 0), 0U) << refused.status.error_message();
    EXPECT_EQ(refused.status.error_message().find(wrong_token), std::string::npos);
    EXPECT_EQ(refused.status.error_message().find(kAlice + 1), std::string::npos);
    EXPECT_TRUE(refused.identity.empty());
  }
}

TEST_F(AuthenticatorTest, StreamsNeedATokenOnlyWhenConfigured) {
  {
    IdentityServer open_streams(withTokens(false));
    const auto channel = insecureChannel(open_streams.address());
    const Answer anonymous = ask(channel, "", true);
    ASSERT_TRUE(anonymous.status.ok()) << anonymous.status.error_message();
    EXPECT_EQ(anonymous.identity.rfind("peer:", 0), 0U) << anonymous.identity;
    EXPECT_EQ(ask(channel, std::string("Bearer ") + kAlice, true).identity, "token:alice");
    // A wrong token is refused even where none is needed: the client is misconfigured.
    EXPECT_EQ(ask(channel, "Bearer not-a-token-of-the-server", true).status.error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
  }
  IdentityServer closed_streams(withTokens(true));
  EXPECT_TRUE(rpc::Authenticator(withTokens(true)).streamsRequireToken());
  const auto channel = insecureChannel(closed_streams.address());
  EXPECT_EQ(ask(channel, "", true).status.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(ask(channel, std::string("Bearer ") + kBob, true).identity, "token:bob");
}

TEST_F(AuthenticatorTest, ABadTokenFileStopsTheServerFromStarting) {
  const fs::path open_file = file("open.token", std::string("alice ") + kAlice + "\n", 0640);
  EXPECT_THROW(rpc::Authenticator({.token_file = open_file}), Error);
  EXPECT_THROW(rpc::Authenticator({.token_file = dir_ / "missing.token"}), Error);
}

}  // namespace
}  // namespace cep
