// cep-server's edge: the Registry service it hosts refuses admin calls without the right token
// and changes nothing; the audit names the token; streams can require a token; TLS with a
// certificate made by openssl; the binary's embedded default token file and its SIGTERM drain.
#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <thread>

#include "cep/registry/registry.hpp"
#include "cep/rpc/auth.hpp"
#include "cep/rpc/tls.hpp"
#include "cep/v1/registry.grpc.pb.h"
#include "server/server_fixture.hpp"
#include "support/cli_run.hpp"
#include "support/test_model.hpp"
#include "support/tls_files.hpp"

namespace cep::test {
namespace {

class ServerSecurity : public ServerFixture {
 protected:
  void SetUp() override {
    ServerFixture::SetUp();
    publish(trainedTestArtifact(DetectionMethod::kTbm, 7), true);
    publish(trainedTestArtifact(DetectionMethod::kTbm, 11), false);
    token_file_ = dir_ / "tokens";
    {
      std::ofstream(token_file_) << "operator 0123456789abcdef0123456789abcdef\n";
    }
    ::chmod(token_file_.c_str(), 0600);
  }
  grpc::Status activate(const std::string& token, std::int64_t version) {
    auto registry = pb::Registry::NewStub(channel());
    grpc::ClientContext context;
    if (!token.empty()) rpc::addBearerToken(context, token);
    pb::ActivateModelRequest request;
    request.set_version(version);
    request.set_actor("root");
    request.set_reason("security test");
    pb::ActivateModelResponse response;
    return registry->ActivateModel(&context, request, &response);
  }
  std::filesystem::path token_file_;
  const std::string token_ = "0123456789abcdef0123456789abcdef";
};

TEST_F(ServerSecurity, TheHostedRegistryRefusesAdminCallsWithoutTheTokenAndChangesNothing) {
  start([&](auto& o) { o.auth.token_file = token_file_; });
  const auto auditBefore = registry::Registry(db_).auditLog().size();
  EXPECT_EQ(activate("", 2).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(activate("not-the-token-not-the-token", 2).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  {
    registry::Registry reg(db_);
    EXPECT_EQ(reg.activeModel()->version, 1) << "a refused activation changes nothing";
    EXPECT_EQ(reg.auditLog().size(), auditBefore);
  }
  // Read-only calls stay open; a stream needs no token unless asked to.
  auto registry = pb::Registry::NewStub(channel());
  grpc::ClientContext list_context;
  pb::ListModelsResponse models;
  EXPECT_TRUE(registry->ListModels(&list_context, {}, &models).ok());
  EXPECT_EQ(models.models_size(), 2);
  auto s = stub();
  EXPECT_TRUE(streamRecording(*s, task().control, openFor(task().control, "arm-1"), 100).status.ok());

  ASSERT_TRUE(activate(token_, 2).ok());
  registry::Registry reg(db_);
  EXPECT_EQ(reg.activeModel()->version, 2);
  const auto audit = reg.auditLog();
  ASSERT_EQ(audit.size(), auditBefore + 1);
  EXPECT_EQ(audit.back().actor, "token:operator") << "the identity, not the request's 'root'";
}

TEST_F(ServerSecurity, StreamsCanRequireAToken) {
  start([&](auto& o) {
    o.auth.token_file = token_file_;
    o.auth.require_token_for_streams = true;
  });
  auto s = stub();
  const Recording& r = task().control;
  const StreamResult refused = streamRecording(*s, r, openFor(r, "arm-1"), 100);
  EXPECT_EQ(refused.status.error_code(), grpc::StatusCode::UNAUTHENTICATED) << refused.status.error_message();
  EXPECT_TRUE(refused.verdicts.empty());
  grpc::ClientContext watch_context;
  auto watch = s->Watch(&watch_context, {});
  pb::WatchEvent event;
  EXPECT_FALSE(watch->Read(&event));
  EXPECT_EQ(watch->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);

  grpc::ClientContext context;
  rpc::addBearerToken(context, token_);
  auto stream = s->Stream(&context);
  pb::StreamRequest open;
  *open.mutable_open() = openFor(r, "arm-1");
  pb::StreamResponse resp;
  ASSERT_TRUE(stream->Write(open) && stream->Read(&resp) && resp.has_opened());
  grpc::ClientContext list_context;
  rpc::addBearerToken(list_context, token_);
  pb::ListSessionsResponse sessions;
  ASSERT_TRUE(s->ListSessions(&list_context, {}, &sessions).ok());
  ASSERT_EQ(sessions.sessions_size(), 1);
  EXPECT_EQ(sessions.sessions(0).identity(), "token:operator");
  stream->WritesDone();
  while (stream->Read(&resp)) {
  }
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(ServerSecurity, StreamsOverTlsWithACertificateMadeByOpenssl) {
  const TlsFiles tls(dir_ / "tls");
  start([&](auto& o) {
    o.tls.cert = tls.serverCert();
    o.tls.key = tls.serverKey();
  });
  rpc::ClientTlsOptions trust;
  trust.ca = tls.ca();
  auto secure = pb::Monitor::NewStub(grpc::CreateChannel(server_->address(), rpc::channelCredentials(trust)));
  const Recording& r = task().collision;
  const StreamResult result = streamRecording(*secure, r, openFor(r, "arm-1"), 100);
  ASSERT_TRUE(result.status.ok()) << result.status.error_message();
  EXPECT_EQ(result.verdicts.size(), r.frames.size());
  // A plaintext client gets nothing.
  auto plain = pb::Monitor::NewStub(grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  pb::ListSessionsResponse sessions;
  EXPECT_FALSE(plain->ListSessions(&context, {}, &sessions).ok());
}

TEST(CepServerBinary, CreatesItsTokenFileOnceAndDrainsOnSigterm) {
  const auto dir = freshTestDir("cep_server_binary");
  const auto out = dir / "out.txt";
  const auto start = [&] {
    const pid_t pid = ::fork();
    if (pid == 0) {
      const std::string bin = std::string(CEP_BIN_DIR) + "/cep-server";
      const std::string registry = (dir / "var" / "cep.db").string();
      std::freopen(out.c_str(), "a", stdout);
      std::freopen((dir / "err.txt").c_str(), "a", stderr);
      ::execl(bin.c_str(), bin.c_str(), "--registry", registry.c_str(), "--listen", "127.0.0.1:0", "--http",
              "127.0.0.1:0", static_cast<char*>(nullptr));
      ::_exit(127);
    }
    return pid;
  };
  const auto waitFor = [&](const std::string& text, int count) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    for (;;) {
      const std::string s = slurp(out);
      std::size_t n = 0;
      for (auto at = s.find(text); at != std::string::npos; at = s.find(text, at + 1)) ++n;
      if (static_cast<int>(n) >= count) return true;
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  };
  const auto stop = [&](pid_t pid) {
    const auto t0 = std::chrono::steady_clock::now();
    ::kill(pid, SIGTERM);
    int status = 0;
    ::waitpid(pid, &status, 0);
    EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5)) << "SIGTERM drains within 5 s";
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  const pid_t first = start();
  ASSERT_TRUE(waitFor("cep-server: listening on 127.0.0.1:", 1)) << slurp(out) << slurp(dir / "err.txt");
  const auto token = dir / "var" / "cep.token";
  EXPECT_NE(slurp(out).find("created the token file " + token.string()), std::string::npos) << slurp(out);
  struct stat st{};
  ASSERT_EQ(::stat(token.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600U);
  EXPECT_NE(slurp(token).find("operator "), std::string::npos);
  EXPECT_NE(slurp(out).find("/metrics"), std::string::npos);
  EXPECT_EQ(stop(first), 0);
  const std::string token_text = slurp(token);
  const pid_t second = start();
  ASSERT_TRUE(waitFor("cep-server: listening on 127.0.0.1:", 2)) << slurp(out) << slurp(dir / "err.txt");
  EXPECT_EQ(stop(second), 0);
  EXPECT_EQ(slurp(token), token_text) << "the second start keeps the token";
  std::size_t created = 0;
  const std::string s = slurp(out);
  for (auto at = s.find("created the token file"); at != std::string::npos; at = s.find("created the token file", at + 1)) ++created;
  EXPECT_EQ(created, 1U);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cep::test
