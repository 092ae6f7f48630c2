// An operator's resume from outside the stream (Monitor.Resume, `cep resume ROBOT`) and a
// session that starts stopped (OpenStream.start_stopped, a daemon reconnecting after a
// fail-safe stop), over a real loopback connection.
#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>
#include <sys/stat.h>

#include <fstream>

#include "cep/rpc/auth.hpp"
#include "server/server_fixture.hpp"
#include "support/test_model.hpp"

namespace cep::test {
namespace {

using OperatorResume = ServerFixture;

grpc::Status resume(pb::Monitor::Stub& stub, const std::string& robot, pb::ResumeResponse* out,
                    const std::string& token = "") {
  grpc::ClientContext ctx;
  if (!token.empty()) rpc::addBearerToken(ctx, token);
  pb::ResumeRequest req;
  req.set_robot_id(robot);
  req.set_reason("operator at the cell");
  return stub.Resume(&ctx, req, out);
}

TEST_F(OperatorResume, ASessionThatStartsStoppedHoldsTheRobotUntilTheOperatorResumesIt) {
  publish(tbmArtifact(), true);
  start();
  auto stub = this->stub();
  const Recording& r = task().free_air;
  pb::OpenStream open = openFor(r, "arm-1");
  open.set_start_stopped(true);
  open.set_start_stopped_reason("fail-safe stop: the stream ended");
  std::size_t resumed_at = 0;
  pb::ResumeResponse response;
  grpc::Status status;
  const StreamResult result = streamRecording(*stub, r, open, 20, [&](std::size_t sent) {
    if (resumed_at == 0 && sent >= 400) {
      status = resume(*stub, "arm-1", &response);
      resumed_at = sent;
    }
  });
  ASSERT_TRUE(result.status.ok()) << result.status.error_message();
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(result.opened.policy_state(), pb::POLICY_STATE_STOPPED);
  EXPECT_EQ(response.before(), pb::POLICY_STATE_STOPPED);
  EXPECT_EQ(response.session_id(), result.opened.session_id());
  ASSERT_EQ(result.verdicts.size(), r.frames.size());
  // Free air: before the resume every verdict holds the robot, after it every one lets it go.
  for (std::size_t i = 0; i < resumed_at; ++i) {
    ASSERT_EQ(result.verdicts[i].reaction().kind(), pb::REACTION_KIND_STOP) << "frame " << i;
    ASSERT_EQ(result.verdicts[i].policy_state(), pb::POLICY_STATE_STOPPED) << "frame " << i;
  }
  for (std::size_t i = resumed_at; i < r.frames.size(); ++i) {
    ASSERT_EQ(result.verdicts[i].reaction().kind(), pb::REACTION_KIND_CONTINUE) << "frame " << i;
  }
}

TEST_F(OperatorResume, ARobotWithoutALiveSessionOrWithABadNameIsRefused) {
  publish(tbmArtifact(), true);
  start();
  auto stub = this->stub();
  pb::ResumeResponse response;
  grpc::Status s = resume(*stub, "arm-9", &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(s.error_message().find("robot 'arm-9' has no live session"), std::string::npos) << s.error_message();
  s = resume(*stub, "../arm", &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
}

TEST_F(OperatorResume, NeedsTheOperatorsTokenWhenTheServerHasATokenFile) {
  publish(tbmArtifact(), true);
  const std::filesystem::path tokens = dir_ / "tokens";
  std::ofstream(tokens) << "operator 0123456789abcdef0123456789abcdef\n";
  ::chmod(tokens.c_str(), 0600);
  start([&](auto& o) { o.auth.token_file = tokens; });
  auto stub = this->stub();
  pb::ResumeResponse response;
  EXPECT_EQ(resume(*stub, "arm-1", &response).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(resume(*stub, "arm-1", &response, "wrong-token-wrong-token").error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  // With the token the call gets through to the lookup (no session here).
  EXPECT_EQ(resume(*stub, "arm-1", &response, "0123456789abcdef0123456789abcdef").error_code(),
            grpc::StatusCode::NOT_FOUND);
}

}  // namespace
}  // namespace cep::test
