// The robot daemon against a real cep-server on 127.0.0.1 (in this process), with a recording
// played back as the robot (ReplayRobot): every verdict's reaction reaches the robot in order;
// a server that goes away stops the robot, the daemon reconnects, and the new session holds
// the robot until an operator's resume (Monitor.Resume).
#include "cep/robotd/robot_daemon.hpp"

#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "cep/robotd/replay_robot.hpp"
#include "server/server_fixture.hpp"
#include "support/test_model.hpp"

namespace cep::test {
namespace {

using RobotDaemonTest = ServerFixture;

robotd::DaemonOptions optionsFor(const server::ClassifierServer& server) {
  robotd::DaemonOptions o;
  o.link.server = server.address();
  o.robot_id = "arm-1";
  o.backoff_initial = std::chrono::milliseconds(50);
  o.backoff_max = std::chrono::milliseconds(200);
  return o;
}

TEST_F(RobotDaemonTest, LockStepAppliesEveryVerdictsReactionInOrder) {
  publish(tbmArtifact(), true);
  start();
  const Recording& r = task().collision;
  robotd::ReplayRobot robot(r);
  robotd::DaemonOptions o = optionsFor(*server_);
  o.lockstep = true;
  o.deadline = std::chrono::seconds(2);  // lock-step on a loaded machine: the deadline is not under test here
  robotd::RobotDaemon daemon(robot, o);
  const robotd::DaemonSummary s = daemon.run();
  EXPECT_TRUE(s.completed) << s.stopped_by;
  EXPECT_EQ(s.mode, "lock-step");
  EXPECT_EQ(s.frames, r.frames.size());
  EXPECT_EQ(s.sent, r.frames.size());
  EXPECT_EQ(s.verdicts, r.frames.size());
  EXPECT_EQ(s.not_sent, 0U);
  EXPECT_TRUE(s.fail_safe_stops.empty());
  EXPECT_EQ(s.latency_us.size(), r.frames.size());
  EXPECT_EQ(s.model_versions, std::vector<std::int64_t>{1});

  // The commands the robot got are the offline pipeline's, frame by frame.
  const std::vector<PipelineStep> expected = offlineReplay(std::make_shared<const PipelineModel>(tbmArtifact()), r);
  ASSERT_EQ(robot.applied().size(), expected.size());
  std::size_t stops = 0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    ASSERT_EQ(robot.applied()[i].reaction, expected[i].command.reaction) << "frame " << i;
    EXPECT_DOUBLE_EQ(robot.applied()[i].stiffness_scale, expected[i].command.stiffness_scale) << "frame " << i;
    stops += expected[i].command.reaction == Reaction::kStop ? 1 : 0;
  }
  EXPECT_GT(stops, 0U) << "the collision recording must make the policy stop";
  ASSERT_FALSE(s.reactions.empty());
  EXPECT_EQ(s.reactions.front().reaction, Reaction::kContinue);
}

TEST_F(RobotDaemonTest, PacedRunAnswersEveryFrameWithoutAFailSafeStop) {
  publish(tbmArtifact(), true);
  start();
  const Recording r = syntheticTask(7, 4.0).task;
  robotd::ReplayRobot robot(r);
  robotd::DaemonOptions o = optionsFor(*server_);
  o.speed = 1.0;                                    // real time: 500 Hz, within a sanitizer build's reach
  o.deadline = std::chrono::seconds(2);             // generous: a loaded or sanitizer build must not trip it
  robotd::RobotDaemon daemon(robot, o);
  const robotd::DaemonSummary s = daemon.run();
  EXPECT_TRUE(s.completed) << s.stopped_by;
  EXPECT_EQ(s.mode, "paced");
  EXPECT_EQ(s.frames, r.frames.size());
  EXPECT_TRUE(s.fail_safe_stops.empty()) << s.fail_safe_stops.front().reason;
  EXPECT_EQ(s.links_opened, 1U);
  // Paced: the last frames' verdicts may still be in flight when the recording ends.
  EXPECT_GE(s.verdicts + 16, s.frames);
  // Paced at the recording's rate: its duration at least.
  EXPECT_GE(s.wall_s, static_cast<double>(r.frames.size()) / r.sampleRateHz() * 0.95);
}

TEST_F(RobotDaemonTest, AServerThatGoesAwayStopsTheRobotAndTheNextSessionHoldsItUntilAResume) {
  publish(tbmArtifact(), true);
  start();
  const std::string address = server_->address();
  Recording r = task().free_air;  // no contact: every verdict of a running policy is continue
  robotd::ReplayRobot robot(r);
  robotd::DaemonOptions o = optionsFor(*server_);
  o.deadline = std::chrono::milliseconds(500);
  robotd::RobotDaemon daemon(robot, o);

  std::atomic<bool> resumed{false};
  grpc::Status resume_status;
  std::thread operator_thread([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    server_->shutdown();  // the server goes away mid-run
    server_.reset();
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    start([&](server::ClassifierServer::Options& so) { so.listen = address; });
    // Wait for the daemon's new session, then resume it as an operator would.
    auto stub = this->stub();
    for (int i = 0; i < 100 && !resumed.load(); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      grpc::ClientContext ctx;
      pb::ResumeRequest req;
      req.set_robot_id("arm-1");
      req.set_reason("test operator");
      pb::ResumeResponse resp;
      resume_status = stub->Resume(&ctx, req, &resp);
      if (resume_status.ok()) {
        EXPECT_EQ(resp.before(), pb::POLICY_STATE_STOPPED) << "the new session must start stopped";
        resumed.store(true);
      }
    }
  });
  const robotd::DaemonSummary s = daemon.run();
  operator_thread.join();
  ASSERT_TRUE(resumed.load()) << resume_status.error_message();
  EXPECT_TRUE(s.completed) << s.stopped_by;
  ASSERT_EQ(s.fail_safe_stops.size(), 1U);
  EXPECT_NE(s.fail_safe_stops[0].reason.find("the stream ended"), std::string::npos) << s.fail_safe_stops[0].reason;
  EXPECT_EQ(s.links_opened, 2U);
  EXPECT_EQ(s.resumes, 1U);
  EXPECT_GT(s.not_sent, 0U) << "frames read while no server answered are counted";
  EXPECT_EQ(s.frames, r.frames.size());

  // The robot's commands: continue, the fail-safe stop, stops from the held session, then
  // continue again after the resume, and nothing else.
  std::vector<Reaction> changes;
  for (const ReactionCommand& c : robot.applied()) {
    if (changes.empty() || changes.back() != c.reaction) changes.push_back(c.reaction);
  }
  EXPECT_EQ(changes, (std::vector<Reaction>{Reaction::kContinue, Reaction::kStop, Reaction::kContinue}));
  ASSERT_GE(s.reactions.size(), 3U);
  EXPECT_TRUE(s.reactions[1].fail_safe);
  EXPECT_EQ(s.reactions[1].reaction, Reaction::kStop);
}

TEST_F(RobotDaemonTest, TheFirstConnectionFailingThrowsBeforeTheRobotMoves) {
  const Recording& r = task().free_air;
  robotd::ReplayRobot robot(r);
  robotd::DaemonOptions o;
  o.link.server = "127.0.0.1:1";
  o.link.open_timeout = std::chrono::milliseconds(1000);
  robotd::RobotDaemon daemon(robot, o);
  try {
    daemon.run();
    FAIL() << "no server, yet run() returned";
  } catch (const robotd::LinkError& e) {
    EXPECT_NE(std::string(e.what()).find("server 127.0.0.1:1: UNAVAILABLE"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(robot.applied().empty());
  EXPECT_EQ(robot.taskProgress().value_or(-1.0), 0.0) << "no frame was read";
}

TEST(RobotDaemonOptions, RefuseWhatCannotRun) {
  robotd::ReplayRobot robot(syntheticTask(7, 1.0).free_air);
  robotd::DaemonOptions o;
  o.deadline = std::chrono::microseconds(0);
  EXPECT_THROW(robotd::RobotDaemon(robot, o), InvalidArgument);
  o = {};
  o.robot_id = "-bad";
  EXPECT_THROW(robotd::RobotDaemon(robot, o), InvalidArgument);
  o = {};
  o.speed = 0.0;
  EXPECT_THROW(robotd::RobotDaemon(robot, o), InvalidArgument);
}

}  // namespace
}  // namespace cep::test
