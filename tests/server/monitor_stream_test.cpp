// The Monitor service over a real loopback connection: every verdict equals the offline
// replay through the core pipeline; Watch, ListSessions, health, reflection, metrics, drain.
#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cstdio>
#include <thread>

#include "cep/core/contact_event_pipeline.hpp"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpc/reflection/v1alpha/reflection.pb.h"
#include "server/server_fixture.hpp"
#include "support/cli_run.hpp"
#include "support/test_model.hpp"

namespace cep::test {
namespace {

const ModelArtifact& dbmArtifact() {
  static const ModelArtifact a = trainedTestArtifact(DetectionMethod::kDbm, 7);
  return a;
}

using MonitorStream = ServerFixture;

TEST_F(MonitorStream, EveryVerdictOfATbmModelEqualsTheOfflineReplay) {
  publish(tbmArtifact(), true);
  start();
  auto stub = this->stub();
  const auto model = std::make_shared<const PipelineModel>(tbmArtifact());
  for (const Recording* r : {&task().collision, &task().control, &task().task}) {
    const StreamResult result = streamRecording(*stub, *r, openFor(*r, "arm-1"), 25);
    ASSERT_TRUE(result.status.ok()) << result.status.error_message();
    EXPECT_TRUE(result.closed);
    EXPECT_EQ(result.opened.model_version(), 1);
    EXPECT_EQ(result.opened.method(), pb::DETECTION_METHOD_TBM);
    EXPECT_EQ(result.opened.window_length(), tbmArtifact().features.window);
    const std::vector<PipelineStep> expected = offlineReplay(model, *r);
    ASSERT_EQ(result.verdicts.size(), expected.size());
    std::size_t classified = 0, contact = 0;
    for (std::size_t i = 0; i < expected.size(); ++i) {
      expectVerdictEquals(result.verdicts[i], expected[i], r->meta("kind").value_or("") + " frame " + std::to_string(i));
      EXPECT_EQ(result.verdicts[i].seq(), i + 1);
      EXPECT_EQ(result.verdicts[i].model_version(), 1);
      classified += expected[i].classified ? 1 : 0;
      contact += expected[i].verdict != ContactClass::kNone ? 1 : 0;
    }
    EXPECT_GT(classified, 100U) << "the recording must exercise the classifier";
    EXPECT_GT(contact, 50U) << "the recording must have contact verdicts";
  }
}

TEST_F(MonitorStream, ADbmModelAlignsWithTheTasksReferenceFromTheRegistry) {
  publish(dbmArtifact(), true);
  importReference(task().free_air, "synthetic");
  start();
  auto stub = this->stub();
  const auto model = std::make_shared<const PipelineModel>(dbmArtifact());
  const auto reference = std::make_shared<const Recording>(task().free_air);
  const Recording& r = task().collision;
  const StreamResult result = streamRecording(*stub, r, openFor(r, "arm-1", "synthetic"), 40);
  ASSERT_TRUE(result.status.ok()) << result.status.error_message();
  EXPECT_EQ(result.opened.method(), pb::DETECTION_METHOD_DBM);
  EXPECT_EQ(result.opened.reference_name(), "synthetic_reference");
  EXPECT_GT(result.opened.reference_recording_id(), 0);
  const std::vector<PipelineStep> expected = offlineReplay(model, r, reference);
  ASSERT_EQ(result.verdicts.size(), expected.size());
  double largest_distance = 0.0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    expectVerdictEquals(result.verdicts[i], expected[i], "frame " + std::to_string(i));
    largest_distance = std::max(largest_distance, expected[i].distance);
  }
  EXPECT_GT(largest_distance, 0.0);
}

TEST_F(MonitorStream, WatchReportsSessionsContactsAndThinnedVerdicts) {
  publish(tbmArtifact(), true);
  start();
  auto stub = this->stub();
  grpc::ClientContext watch_context;
  pb::WatchRequest request;
  request.set_robot_id("arm-7");
  request.set_verdict_rate_hz(10.0);
  auto watch = stub->Watch(&watch_context, request);
  // The watcher is registered once its call is on the server: wait until /metrics says so.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (server_->metricsText().find("cep_watchers 1") == std::string::npos && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_NE(server_->metricsText().find("cep_watchers 1"), std::string::npos);
  const Recording& r = task().collision;
  const StreamResult other = streamRecording(*stub, r, openFor(r, "arm-8"), 50);  // filtered out
  const StreamResult result = streamRecording(*stub, r, openFor(r, "arm-7"), 50);
  ASSERT_TRUE(result.status.ok());
  ASSERT_TRUE(other.status.ok());

  std::vector<pb::WatchEvent> events;
  pb::WatchEvent e;
  while (watch->Read(&e)) {
    EXPECT_EQ(e.robot_id(), "arm-7");
    events.push_back(e);
    if (e.has_session_closed()) break;
  }
  watch_context.TryCancel();
  watch->Finish();
  ASSERT_FALSE(events.empty());
  EXPECT_TRUE(events.front().has_session_opened());
  EXPECT_EQ(events.front().session_opened().robot_id(), "arm-7");
  ASSERT_TRUE(events.back().has_session_closed());
  EXPECT_EQ(events.back().session_closed().frames(), r.frames.size());
  std::size_t started = 0, ended = 0, verdicts = 0, changes = 0;
  for (const auto& ev : events) {
    started += ev.has_contact_started() ? 1 : 0;
    verdicts += ev.has_verdict() ? 1 : 0;
    changes += ev.has_reaction_changed() ? 1 : 0;
    if (ev.has_contact_ended()) {
      ++ended;
      EXPECT_GE(ev.contact_ended().end_t(), ev.contact_ended().start_t());
      EXPECT_GT(ev.contact_ended().peak_tau_ext_norm_nm(), 0.0);
    }
  }
  // The events agree with the verdicts the stream got.
  std::size_t onsets = 0, reaction_changes = 0;
  for (std::size_t i = 0; i < result.verdicts.size(); ++i) {
    const bool before = i > 0 && result.verdicts[i - 1].detected();
    onsets += result.verdicts[i].detected() && !before ? 1 : 0;
    const int previous = i > 0 ? result.verdicts[i - 1].reaction().kind() : pb::REACTION_KIND_CONTINUE;
    reaction_changes += result.verdicts[i].reaction().kind() != previous ? 1 : 0;
  }
  EXPECT_GT(onsets, 0U);
  EXPECT_EQ(started, onsets);
  EXPECT_EQ(ended, onsets);
  EXPECT_EQ(changes, reaction_changes);
  // 10 Hz of an 8 s recording's robot time: about 80 verdicts, never one per frame.
  const double seconds = r.frames.back().t - r.frames.front().t;
  EXPECT_GE(verdicts, static_cast<std::size_t>(seconds * 10.0) - 2);
  EXPECT_LE(verdicts, static_cast<std::size_t>(seconds * 10.0) + 2);
}

TEST_F(MonitorStream, ListSessionsShowsALiveStream) {
  publish(tbmArtifact(), true);
  start();
  auto stub = this->stub();
  grpc::ClientContext context;
  auto stream = stub->Stream(&context);
  const Recording& r = task().control;
  pb::StreamRequest open;
  *open.mutable_open() = openFor(r, "arm-3", "");
  pb::StreamResponse resp;
  ASSERT_TRUE(stream->Write(open) && stream->Read(&resp) && resp.has_opened());
  ASSERT_TRUE(stream->Write(framesOf(r, 0, 100)) && stream->Read(&resp) && resp.has_verdicts());
  grpc::ClientContext list_context;
  pb::ListSessionsResponse sessions;
  ASSERT_TRUE(stub->ListSessions(&list_context, {}, &sessions).ok());
  ASSERT_EQ(sessions.sessions_size(), 1);
  const pb::SessionInfo& s = sessions.sessions(0);
  EXPECT_EQ(s.robot_id(), "arm-3");
  EXPECT_EQ(s.session_id(), resp.has_opened() ? resp.opened().session_id() : s.session_id());
  EXPECT_EQ(s.frames(), 100U);
  EXPECT_EQ(s.model_version(), 1);
  EXPECT_EQ(s.sample_rate_hz(), r.sampleRateHz());
  stream->WritesDone();
  while (stream->Read(&resp)) {
  }
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(MonitorStream, HealthReflectionAndMetricsDescribeTheServer) {
  start();  // no model yet
  auto channel = this->channel();
  auto health_stub = grpc::health::v1::Health::NewStub(channel);
  const auto health = [&](const std::string& service) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::health::v1::HealthCheckResponse response;
    const grpc::Status status = health_stub->Check(&context, request, &response);
    return status.ok() ? static_cast<int>(response.status()) : -static_cast<int>(status.error_code());
  };
  using Serving = grpc::health::v1::HealthCheckResponse;
  EXPECT_EQ(health("cep.v1.Monitor"), Serving::NOT_SERVING) << "no active model: NOT_SERVING";
  publish(tbmArtifact(), true);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (health("cep.v1.Monitor") != Serving::SERVING && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(health("cep.v1.Monitor"), Serving::SERVING) << "an activated model makes Monitor SERVING without a restart";
  EXPECT_EQ(health(""), Serving::SERVING);

  // Reflection: the services the server offers (what grpcurl or grpc_cli list).
  using ReflectionRequest = cep_test::reflection::ServerReflectionRequest;
  using ReflectionResponse = cep_test::reflection::ServerReflectionResponse;
  const grpc::internal::RpcMethod method("/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
                                         grpc::internal::RpcMethod::BIDI_STREAMING, channel);
  grpc::ClientContext reflection_context;
  std::unique_ptr<grpc::ClientReaderWriter<ReflectionRequest, ReflectionResponse>> info(
      grpc::internal::ClientReaderWriterFactory<ReflectionRequest, ReflectionResponse>::Create(channel.get(), method,
                                                                                            &reflection_context));
  ReflectionRequest list;
  list.set_list_services("");
  ASSERT_TRUE(info->Write(list));
  info->WritesDone();
  ReflectionResponse listed;
  ASSERT_TRUE(info->Read(&listed));
  while (info->Read(&listed)) {
  }
  EXPECT_TRUE(info->Finish().ok());
  std::vector<std::string> services;
  for (const auto& s : listed.list_services_response().service()) services.push_back(s.name());
  EXPECT_NE(std::find(services.begin(), services.end(), "cep.v1.Monitor"), services.end());
  EXPECT_NE(std::find(services.begin(), services.end(), "grpc.health.v1.Health"), services.end());

  // /metrics in the Prometheus text format, checked by promtool when it is installed.
  const Recording& r = task().collision;
  auto stub = this->stub();
  ASSERT_TRUE(streamRecording(*stub, r, openFor(r, "arm-1"), 64).status.ok());
  const std::string metrics = server_->metricsText();
  EXPECT_NE(metrics.find("cep_frames_total " + std::to_string(r.frames.size())), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("cep_frame_compute_seconds_count " + std::to_string(r.frames.size())), std::string::npos);
  EXPECT_NE(metrics.find("cep_active_model_version 1"), std::string::npos);
  const auto file = dir_ / "metrics.txt";
  {
    std::FILE* f = std::fopen(file.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs(metrics.c_str(), f);
    std::fclose(f);
  }
  if (std::system("command -v promtool > /dev/null 2>&1") != 0) GTEST_SKIP() << "promtool is not installed";
  const std::string command = "promtool check metrics < " + file.string() + " > " + (dir_ / "promtool.txt").string() + " 2>&1";
  EXPECT_EQ(std::system(command.c_str()), 0) << slurp(dir_ / "promtool.txt");
}

TEST_F(MonitorStream, ShutdownEndsOpenStreamsWithUnavailableAndAReason) {
  publish(tbmArtifact(), true);
  start([](auto& o) { o.shutdown_grace_ms = 2000; });
  auto stub = this->stub();
  grpc::ClientContext context;
  auto stream = stub->Stream(&context);
  const Recording& r = task().control;
  pb::StreamRequest open;
  *open.mutable_open() = openFor(r, "arm-1");
  pb::StreamResponse resp;
  ASSERT_TRUE(stream->Write(open) && stream->Read(&resp) && resp.has_opened());
  const auto t0 = std::chrono::steady_clock::now();
  std::thread stopper([&] { server_->shutdown(); });
  while (stream->Read(&resp)) {
  }
  const grpc::Status status = stream->Finish();
  stopper.join();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
  EXPECT_NE(status.error_message().find("shutting down"), std::string::npos) << status.error_message();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
}

}  // namespace
}  // namespace cep::test
