// Bad input over a real loopback connection: each case gets its own precise status or
// verdict error, and the server goes on serving a healthy stream afterwards.
#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <thread>

#include "server/server_fixture.hpp"
#include "support/test_model.hpp"

namespace cep::test {
namespace {

class MonitorErrors : public ServerFixture {
 protected:
  void SetUp() override {
    ServerFixture::SetUp();
    publish(tbmArtifact(), true);
  }
  /// A healthy stream still gets every verdict.
  void expectServerStillServes() {
    auto s = stub();
    const Recording& r = task().collision;
    const StreamResult result = streamRecording(*s, r, openFor(r, "healthy"), 32);
    EXPECT_TRUE(result.status.ok()) << result.status.error_message();
    EXPECT_EQ(result.verdicts.size(), r.frames.size());
  }
  /// The status a stream ends with when `requests` are sent after nothing (no open).
  grpc::Status endOf(const std::vector<pb::StreamRequest>& requests) {
    auto s = stub();
    LiveStream stream(*s);
    for (const auto& r : requests) {
      if (!stream.send(r)) break;
    }
    return stream.finish();
  }
  grpc::Status openStatus(const pb::OpenStream& o) {
    pb::StreamRequest r;
    *r.mutable_open() = o;
    return endOf({r});
  }
};

void expectStatus(const grpc::Status& s, grpc::StatusCode code, const std::string& text) {
  EXPECT_EQ(s.error_code(), code) << s.error_message();
  EXPECT_NE(s.error_message().find(text), std::string::npos) << "'" << s.error_message() << "' lacks '" << text << "'";
}

TEST_F(MonitorErrors, FramesOrResumeBeforeOpenAndASecondOpenEndTheStream) {
  start();
  const Recording& r = task().control;
  expectStatus(endOf({framesOf(r, 0, 4)}), grpc::StatusCode::FAILED_PRECONDITION, "frames before open");
  pb::StreamRequest resume;
  resume.mutable_resume();
  expectStatus(endOf({resume}), grpc::StatusCode::FAILED_PRECONDITION, "resume before open");
  expectStatus(endOf({pb::StreamRequest{}}), grpc::StatusCode::INVALID_ARGUMENT, "none of open, frames");
  pb::StreamRequest open;
  *open.mutable_open() = openFor(r, "arm-1");
  expectStatus(endOf({open, open}), grpc::StatusCode::FAILED_PRECONDITION, "a second open");
  expectServerStillServes();
}

TEST_F(MonitorErrors, BadFramesGetAVerdictWithTheirErrorAndTheStreamGoesOn) {
  start();
  auto s = stub();
  LiveStream stream(*s);
  const Recording& r = task().collision;
  ASSERT_TRUE(stream.open(openFor(r, "arm-1")));
  ASSERT_EQ(stream.frames(framesOf(r, 0, 10)).size(), 10U);

  pb::StreamRequest bad = framesOf(r, 10, 5);
  auto* frames = bad.mutable_frames()->mutable_frames();
  frames->Mutable(0)->mutable_values()->RemoveLast();                                       // wrong value count
  frames->Mutable(1)->set_values(3, std::numeric_limits<double>::quiet_NaN());              // NaN in tau1
  frames->Mutable(2)->set_t(frames->Get(2).t() - 1.0);                                     // time going back
  frames->Mutable(3)->set_values(4, std::numeric_limits<double>::infinity());               // infinite in tau2
  frames->Mutable(4)->set_seq(3);                                                          // sequence not increasing
  const std::vector<pb::Verdict> v = stream.frames(bad);
  ASSERT_EQ(v.size(), 5U);
  EXPECT_NE(v[0].error().find("values, the stream declared"), std::string::npos) << v[0].error();
  EXPECT_NE(v[1].error().find("NaN"), std::string::npos) << v[1].error();
  EXPECT_NE(v[2].error().find("does not increase"), std::string::npos) << v[2].error();
  EXPECT_NE(v[3].error().find("infinite"), std::string::npos) << v[3].error();
  EXPECT_NE(v[4].error().find("sequence number 3 does not increase"), std::string::npos) << v[4].error();
  for (const auto& verdict : v) EXPECT_EQ(verdict.model_version(), 1) << "a rejected frame still says who answers";

  // A gap: seq 15 came as 3 (rejected) and 16..20 never arrive; the next verdict counts 15..20.
  const std::vector<pb::Verdict> after = stream.frames(framesOf(r, 20, 10));
  ASSERT_EQ(after.size(), 10U);
  EXPECT_EQ(after[0].dropped_before(), 6U);
  EXPECT_TRUE(after[0].error().empty()) << after[0].error();
  EXPECT_EQ(after[1].dropped_before(), 0U);
  EXPECT_TRUE(stream.finish().ok());

  const std::string metrics = server_->metricsText();
  EXPECT_NE(metrics.find("cep_frames_rejected_total 5"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("cep_frames_dropped_total 6"), std::string::npos) << metrics;
  expectServerStillServes();
}

TEST_F(MonitorErrors, AnOpenTheServerCannotServeIsRefusedWithItsReason) {
  importReference(task().free_air, "synthetic");
  start();
  const Recording& r = task().collision;
  pb::OpenStream lacking = openFor(r, "arm-1");
  lacking.mutable_channels()->clear_columns();
  for (const char* c : {"tau1", "tau2", "tau3"}) lacking.mutable_channels()->add_columns(c);
  expectStatus(openStatus(lacking), grpc::StatusCode::INVALID_ARGUMENT, "the stream lacks channels the model needs: px,py,pz,qw,qx,qy,qz,tau4");

  pb::OpenStream pinned = openFor(r, "arm-1");
  pinned.set_model_version(42);
  expectStatus(openStatus(pinned), grpc::StatusCode::NOT_FOUND, "no model version 42");
  expectStatus(openStatus(openFor(r, "arm-1", "painting")), grpc::StatusCode::NOT_FOUND, "unknown task 'painting'");
  expectStatus(openStatus(openFor(r, "arm/1")), grpc::StatusCode::INVALID_ARGUMENT, "robot id 'arm/1'");
  pb::OpenStream rate = openFor(r, "arm-1");
  rate.set_sample_rate_hz(1000.0);
  expectStatus(openStatus(rate), grpc::StatusCode::INVALID_ARGUMENT, "the stream runs at 1000");
  pb::OpenStream unknown = openFor(r, "arm-1");
  unknown.mutable_channels()->add_columns("tau9");
  expectStatus(openStatus(unknown), grpc::StatusCode::INVALID_ARGUMENT, "unknown column 'tau9'");
  pb::OpenStream policy = openFor(r, "arm-1");
  policy.mutable_policy()->set_compliant_stiffness_scale(2.0);
  expectStatus(openStatus(policy), grpc::StatusCode::INVALID_ARGUMENT, "compliant_stiffness_scale");

  // A DBM model needs the task's reference: a task without one is named.
  const std::int64_t dbm = publish(trainedTestArtifact(DetectionMethod::kDbm, 7), false);
  pb::OpenStream no_task = openFor(r, "arm-1");
  no_task.set_model_version(dbm);
  expectStatus(openStatus(no_task), grpc::StatusCode::NOT_FOUND, "name the task in open.task");
  pb::OpenStream with_task = openFor(r, "arm-1", "synthetic");
  with_task.set_model_version(dbm);
  auto s = stub();
  LiveStream ok(*s);
  EXPECT_TRUE(ok.open(with_task)) << "a pinned DBM model with the task's reference opens";
  EXPECT_EQ(ok.response.opened().model_version(), dbm);
  EXPECT_TRUE(ok.response.opened().pinned());
  EXPECT_TRUE(ok.finish().ok());
  expectServerStillServes();
}

TEST_F(MonitorErrors, WithoutAnActiveModelOpenNamesTheFix) {
  db_ = dir_ / "empty.db";  // a registry with nothing in it
  start();
  expectStatus(openStatus(openFor(task().control, "arm-1")), grpc::StatusCode::FAILED_PRECONDITION,
               "cep-trainer activate VERSION");
}

TEST_F(MonitorErrors, AnOversizedMessageOrBatchIsRefused) {
  start([](auto& o) {
    o.max_message_bytes = 64 * 1024;
    o.max_batch_frames = 50;
  });
  const Recording& r = task().collision;
  auto s = stub();
  {
    LiveStream stream(*s);
    ASSERT_TRUE(stream.open(openFor(r, "arm-1")));
    EXPECT_TRUE(stream.frames(framesOf(r, 0, 51)).empty());
    expectStatus(stream.finish(), grpc::StatusCode::INVALID_ARGUMENT, "a batch of 51 frames; at most 50");
  }
  {
    LiveStream stream(*s);
    ASSERT_TRUE(stream.open(openFor(r, "arm-1")));
    pb::StreamRequest huge = framesOf(r, 0, 1);
    for (int i = 0; i < 20000; ++i) huge.mutable_frames()->mutable_frames(0)->add_values(1.0);
    EXPECT_TRUE(stream.frames(huge).empty());
    EXPECT_EQ(stream.finish().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  }
  expectServerStillServes();
}

TEST_F(MonitorErrors, TheSessionLimitRefusesOneMoreAndFreesOnClose) {
  start([](auto& o) { o.max_sessions = 2; });
  const Recording& r = task().control;
  auto s = stub();
  auto a = std::make_unique<LiveStream>(*s);
  LiveStream b(*s);
  ASSERT_TRUE(a->open(openFor(r, "arm-1")));
  ASSERT_TRUE(b.open(openFor(r, "arm-2")));
  expectStatus(openStatus(openFor(r, "arm-3")), grpc::StatusCode::RESOURCE_EXHAUSTED, "limit of 2 sessions");
  EXPECT_TRUE(a->finish().ok());
  a.reset();
  // The slot is free once the server has seen the stream end.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (server_->metricsText().find("cep_sessions 1\n") == std::string::npos && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  expectServerStillServes();
  EXPECT_TRUE(b.finish().ok());
}

TEST_F(MonitorErrors, AClientThatStopsReadingLosesOnlyItsOwnStream) {
  // The stalled-stream cancel (next test) is kept out of the way: on a slow (sanitizer) build
  // the checks below can take longer than its 5 s, and this test is about the status.
  start([](auto& o) {
    o.max_queued_responses = 4;
    o.stalled_stream_ms = 10 * 60 * 1000;
  });
  const Recording& r = task().collision;
  auto s = stub();
  LiveStream stuck(*s);
  ASSERT_TRUE(stuck.open(openFor(r, "stuck")));
  std::thread writer([&] {
    // Frames go on (the recording loops, time and seq keep increasing); nobody reads.
    const std::size_t n = r.frames.size();
    for (std::size_t batch = 0; batch < 20000; ++batch) {
      pb::StreamRequest req;
      for (std::size_t k = 0; k < 200; ++k) {
        const std::size_t i = batch * 200 + k;
        pb::StreamRequest one = framesOf(r, i % n, 1);
        pb::Frame* f = req.mutable_frames()->add_frames();
        *f = one.frames().frames(0);
        f->set_seq(i + 1);
        f->set_t(static_cast<double>(i) / r.sampleRateHz());
      }
      if (!stuck.send(req)) break;
    }
  });
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (server_->metricsText().find("cep_errors_total{kind=\"slow_reader\"} 1") == std::string::npos &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_NE(server_->metricsText().find("cep_errors_total{kind=\"slow_reader\"} 1"), std::string::npos);
  expectServerStillServes();  // while the stuck stream is stuck
  // Read what waits (no WritesDone: the writer may still be blocked in a write), then the status.
  while (stuck.stream->Read(&stuck.response)) {
  }
  writer.join();
  const grpc::Status status = stuck.stream->Finish();
  expectStatus(status, grpc::StatusCode::RESOURCE_EXHAUSTED, "does not read its verdicts");
}

TEST_F(MonitorErrors, AClientThatNeverReadsAgainIsEndedAndFreesItsSlot) {
  start([](auto& o) {
    o.max_queued_responses = 4;
    o.max_sessions = 1;
    o.stalled_stream_ms = 300;
  });
  const Recording& r = task().collision;
  auto s = stub();
  auto stuck = std::make_unique<LiveStream>(*s);
  ASSERT_TRUE(stuck->open(openFor(r, "stuck")));
  std::thread writer([&] {
    const std::size_t n = r.frames.size();
    for (std::size_t batch = 0; batch < 20000; ++batch) {
      pb::StreamRequest req;
      for (std::size_t k = 0; k < 200; ++k) {
        const std::size_t i = batch * 200 + k;
        pb::Frame* f = req.mutable_frames()->add_frames();
        *f = framesOf(r, i % n, 1).frames().frames(0);
        f->set_seq(i + 1);
        f->set_t(static_cast<double>(i) / r.sampleRateHz());
      }
      if (!stuck->send(req)) break;
    }
  });
  // Nobody reads: the server cancels the stream, its one session slot frees, a robot gets in.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (server_->metricsText().find("cep_sessions 0\n") == std::string::npos && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  writer.join();  // its writes fail once the call is cancelled
  EXPECT_NE(server_->metricsText().find("cep_errors_total{kind=\"slow_reader\"} 1"), std::string::npos);
  expectServerStillServes();
  while (stuck->stream->Read(&stuck->response)) {
  }
  // CANCELLED when the server had to cancel it; RESOURCE_EXHAUSTED when the client's transport
  // took the write in flight after all (its buffers, not the application, read it).
  const grpc::StatusCode code = stuck->stream->Finish().error_code();
  EXPECT_TRUE(code == grpc::StatusCode::CANCELLED || code == grpc::StatusCode::RESOURCE_EXHAUSTED) << code;
}

}  // namespace
}  // namespace cep::test
