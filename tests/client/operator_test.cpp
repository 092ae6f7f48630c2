// The operator's commands of `cep` (models list|activate|rollback, sessions, resume) against a
// real ClassifierServer on 127.0.0.1 with a token file: what they print, and that admin
// commands without the token are refused and change nothing.
#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>
#include <sys/stat.h>

#include <fstream>

#include "cep/registry/registry.hpp"
#include "server/server_fixture.hpp"
#include "support/cli_run.hpp"

namespace cep::test {
namespace {

const std::string kCep = std::string(CEP_BIN_DIR) + "/cep";
const std::string kToken = "0123456789abcdef0123456789abcdef";

class OperatorCommands : public ServerFixture {
 protected:
  void startWithTokens() {
    tokens_ = dir_ / "tokens";
    std::ofstream(tokens_) << "operator " << kToken << "\n";
    ::chmod(tokens_.c_str(), 0600);
    start([&](auto& o) { o.auth.token_file = tokens_; });
  }
  CliRun cep(const std::string& args, bool with_token) {
    const std::string auth = with_token ? " --token-file " + tokens_.string() : " --token-file none";
    return runCli(kCep, args + " --server " + server_->address() + auth, dir_);
  }
  std::filesystem::path tokens_;
};

TEST_F(OperatorCommands, ModelsListActivateAndRollbackWithTheOperatorsToken) {
  publish(tbmArtifact(), true);
  publish(tbmArtifact(), false);
  startWithTokens();
  CliRun r = cep("models list", false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("      1  active   tbm"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("      2  staged   tbm"), std::string::npos) << r.out;

  // Without the token: refused, and the active model stays.
  r = cep("models activate 2", false);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("ActivateModel on " + server_->address() + ": UNAUTHENTICATED"), std::string::npos) << r.err;
  EXPECT_EQ(registry::Registry(db_).activeModel()->version, 1);

  r = cep("models activate 2 --reason 'operator test'", true);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "model 2 is active (was 1)\n");
  EXPECT_EQ(registry::Registry(db_).activeModel()->version, 2);
  r = cep("models rollback", true);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "rolled back from model 2 to model 1\n");
  r = cep("models activate 9", true);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("NOT_FOUND"), std::string::npos) << r.err;
}

TEST_F(OperatorCommands, SessionsListsALiveStreamAndResumeReachesIt) {
  publish(tbmArtifact(), true);
  startWithTokens();
  auto stub = this->stub();
  LiveStream stream(*stub);
  ASSERT_TRUE(stream.open(openFor(task().free_air, "arm-1")));
  const std::string session = stream.response.opened().session_id();

  CliRun r = cep("sessions", false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find(session + "  arm-1  -  1  0"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("nominal"), std::string::npos) << r.out;

  r = cep("resume arm-1", false);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("UNAUTHENTICATED"), std::string::npos) << r.err;
  r = cep("resume arm-1 --reason 'hand on the button'", true);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "resumed arm-1 (session " + session + ") from nominal\n");
  ASSERT_TRUE(stream.stream->Read(&stream.response));
  EXPECT_TRUE(stream.response.has_resumed()) << "the robot is told on its stream";
  r = cep("resume arm-9", true);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("NOT_FOUND: cep: resume: robot 'arm-9' has no live session"), std::string::npos) << r.err;

  EXPECT_TRUE(stream.finish().ok());
}

TEST_F(OperatorCommands, AnUnreachableServerIsNamed) {
  publish(tbmArtifact(), true);
  startWithTokens();
  const CliRun r = runCli(kCep, "sessions --server 127.0.0.1:1 --token-file none --timeout 2", dir_);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("ListSessions on 127.0.0.1:1: UNAVAILABLE"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace cep::test
