#pragma once
/// @file
/// Client-side helpers of the trainer service tests (trainer_service_test.cpp against the real
/// binary, trainer_service_errors_test.cpp against an in-process server): the generated stubs
/// on one channel, a synthetic training set, and one function per RPC with a deadline, so a
/// broken server fails a test instead of hanging it.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "cep/core/recording_csv.hpp"
#include "cep/v1/registry.grpc.pb.h"
#include "cep/v1/trainer.grpc.pb.h"
#include "support/test_data.hpp"

namespace cep::service_test {

namespace pb = ::cep::v1;
using namespace std::chrono_literals;

// A small, fast training run: 3-fold CV over a 2 x 2 grid, every 10th window.
inline const std::string kFastSpec =
    R"({"method": "tbm", "folds": 3, "log2_c": [1, 3], "log2_gamma": [-7, -5], "stride": 10, "split": "", "threads": 2})";
// Long enough that progress is reported many times (about 2 s).
inline const std::string kMediumSpec =
    R"({"method": "tbm", "folds": 3, "log2_c": [1, 3, 5], "log2_gamma": [-7, -5, -3], "stride": 2, "split": "", "threads": 2})";
// A run long enough to be cancelled or killed while it runs (over a minute on 2 cores):
// 5-fold CV (the 6 contact recordings allow at most 6 grouped folds) over the full default grid
// for both CV kinds on every window, with the parameter sweep, on one thread.
inline const std::string kSlowSpec =
    R"({"method": "tbm", "folds": 5, "stride": 1, "split": "", "threads": 1, "full_grid_both": true, "analysis": true})";

inline void setDeadline(grpc::ClientContext& context, std::chrono::milliseconds timeout) {
  context.set_deadline(std::chrono::system_clock::now() + timeout);
}

/// Stubs of both services on one channel.
struct Client {
  explicit Client(const std::string& address)
      : channel(grpc::CreateChannel(address, grpc::InsecureChannelCredentials())),
        trainer(pb::Trainer::NewStub(channel)),
        registry(pb::Registry::NewStub(channel)) {}
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<pb::Trainer::Stub> trainer;
  std::unique_ptr<pb::Registry::Stub> registry;
};

// --- Helpers ------------------------------------------------------------------------------------

inline std::string csvOf(const Recording& r) {
  std::ostringstream out;
  writeRecordingCsv(r, out);
  return out.str();
}

/// Named recordings of one task: free-air runs, control contacts (slow, long pushes) and
/// collisions (short, sharp impacts), all with ground truth for their contacts.
inline std::vector<std::pair<std::string, std::string>> trainingSet() {
  std::vector<std::pair<std::string, std::string>> set;
  for (std::uint32_t i = 0; i < 3; ++i) {
    Recording r = test::syntheticRecording(3.0, 500.0, 100 + i);
    r.setMeta("kind", "free_air");
    r.setMeta("task", "pick");
    set.emplace_back("free_air_" + std::to_string(i), csvOf(r));
  }
  for (std::uint32_t i = 0; i < 3; ++i) {
    const std::vector<test::SyntheticContact> pushes = {
        {.start_s = 0.5, .duration_s = 0.8, .amplitude = 6.0, .rise_s = 0.25, .label = ContactClass::kControlContact},
        {.start_s = 1.8, .duration_s = 0.8, .amplitude = 8.0, .rise_s = 0.3, .label = ContactClass::kControlContact}};
    Recording r = test::syntheticRecording(3.0, 500.0, 200 + i, pushes);
    r.setMeta("kind", "control_contact");
    r.setMeta("task", "pick");
    set.emplace_back("control_" + std::to_string(i), csvOf(r));
  }
  for (std::uint32_t i = 0; i < 3; ++i) {
    const std::vector<test::SyntheticContact> hits = {
        {.start_s = 0.6, .duration_s = 0.3, .amplitude = 20.0, .rise_s = 0.02, .label = ContactClass::kCollision},
        {.start_s = 1.9, .duration_s = 0.3, .amplitude = 25.0, .rise_s = 0.02, .label = ContactClass::kCollision}};
    Recording r = test::syntheticRecording(3.0, 500.0, 300 + i, hits);
    r.setMeta("kind", "collision");
    r.setMeta("task", "pick");
    set.emplace_back("collision_" + std::to_string(i), csvOf(r));
  }
  return set;
}

struct UploadOptions {
  bool header = true;
  std::uint64_t total_bytes = 0;
  std::size_t chunk = 4096;  ///< [bytes]
  std::string split{};
  std::string request_id{};
  std::chrono::milliseconds deadline = 20s;
};

inline grpc::Status upload(pb::Trainer::Stub& stub, const std::string& name, const std::string& csv,
                           pb::UploadRecordingResponse* response, const UploadOptions& o = {}) {
  grpc::ClientContext context;
  setDeadline(context, o.deadline);
  auto writer = stub.UploadRecording(&context, response);
  bool ok = true;
  if (o.header) {
    pb::UploadRecordingChunk first;
    first.mutable_header()->set_name(name);
    first.mutable_header()->set_split(o.split);
    first.mutable_header()->set_total_bytes(o.total_bytes);
    first.mutable_header()->set_request_id(o.request_id);
    ok = writer->Write(first);
  }
  for (std::size_t at = 0; ok && at < csv.size(); at += o.chunk) {
    pb::UploadRecordingChunk chunk;
    chunk.set_data(csv.substr(at, o.chunk));
    ok = writer->Write(chunk);  // false: the server already ended the call (its status says why)
  }
  writer->WritesDone();
  return writer->Finish();
}

inline grpc::Status startTraining(pb::Trainer::Stub& stub, const std::string& spec, std::int64_t* job_id) {
  grpc::ClientContext context;
  setDeadline(context, 10s);
  pb::StartTrainingRequest request;
  request.set_spec_json(spec);
  pb::StartTrainingResponse response;
  const grpc::Status s = stub.StartTraining(&context, request, &response);
  *job_id = response.job_id();
  return s;
}

/// WatchJob until the stream ends (the job is final) or `timeout`.
inline grpc::Status watchJob(pb::Trainer::Stub& stub, std::int64_t job_id, std::vector<pb::JobProgress>* messages,
                             std::chrono::milliseconds timeout = 40s) {
  grpc::ClientContext context;
  setDeadline(context, timeout);
  pb::WatchJobRequest request;
  request.set_job_id(job_id);
  auto reader = stub.WatchJob(&context, request);
  pb::JobProgress message;
  while (reader->Read(&message)) messages->push_back(message);
  return reader->Finish();
}

/// Watches `job_id` until it is running with at least `min_progress` (or final); returns its state then.
inline pb::JobState waitUntilRunning(pb::Trainer::Stub& stub, std::int64_t job_id, double min_progress = 0.0) {
  grpc::ClientContext context;
  setDeadline(context, 20s);
  pb::WatchJobRequest request;
  request.set_job_id(job_id);
  auto reader = stub.WatchJob(&context, request);
  pb::JobProgress message;
  pb::JobState state = pb::JOB_STATE_UNSPECIFIED;
  while (reader->Read(&message)) {
    state = message.job().state();
    if (state != pb::JOB_STATE_QUEUED && (state != pb::JOB_STATE_RUNNING || message.job().progress() >= min_progress)) {
      break;
    }
  }
  context.TryCancel();
  reader->Finish();
  return state;
}

inline std::vector<pb::RecordingInfo> listRecordings(pb::Trainer::Stub& stub) {
  grpc::ClientContext context;
  setDeadline(context, 10s);
  pb::ListRecordingsResponse response;
  EXPECT_TRUE(stub.ListRecordings(&context, {}, &response).ok());
  return {response.recordings().begin(), response.recordings().end()};
}

inline std::vector<pb::Job> listJobs(pb::Trainer::Stub& stub) {
  grpc::ClientContext context;
  setDeadline(context, 10s);
  pb::ListJobsResponse response;
  EXPECT_TRUE(stub.ListJobs(&context, {}, &response).ok());
  return {response.jobs().begin(), response.jobs().end()};
}

inline std::vector<pb::Model> listModels(pb::Registry::Stub& stub) {
  grpc::ClientContext context;
  setDeadline(context, 10s);
  pb::ListModelsResponse response;
  EXPECT_TRUE(stub.ListModels(&context, {}, &response).ok());
  return {response.models().begin(), response.models().end()};
}

inline grpc::Status cancelJob(pb::Trainer::Stub& stub, std::int64_t job_id, pb::CancelJobResponse* response) {
  grpc::ClientContext context;
  setDeadline(context, 10s);
  pb::CancelJobRequest request;
  request.set_job_id(job_id);
  request.set_reason("test");
  return stub.CancelJob(&context, request, response);
}

inline grpc::Status activate(pb::Registry::Stub& stub, std::int64_t version, pb::ActivateModelResponse* response) {
  grpc::ClientContext context;
  setDeadline(context, 10s);
  pb::ActivateModelRequest request;
  request.set_version(version);
  request.set_actor("test");
  request.set_reason("end-to-end test");
  return stub.ActivateModel(&context, request, response);
}

inline void uploadTrainingSet(pb::Trainer::Stub& stub) {
  for (const auto& [name, csv] : trainingSet()) {
    pb::UploadRecordingResponse response;
    const grpc::Status s = upload(stub, name, csv, &response, {.total_bytes = csv.size()});
    ASSERT_TRUE(s.ok()) << name << ": " << s.error_message();
    ASSERT_FALSE(response.duplicate()) << name;
  }
}

/// Trains with `spec` and watches it to the end; returns the published version (0 on failure).
/// Checks the stream: progress never decreases and ends at 1, only the last message is final.
inline std::int64_t trainAndWatch(pb::Trainer::Stub& stub, const std::string& spec, std::size_t min_messages = 2) {
  std::int64_t job_id = 0;
  const grpc::Status started = startTraining(stub, spec, &job_id);
  EXPECT_TRUE(started.ok()) << started.error_message();
  std::vector<pb::JobProgress> messages;
  const grpc::Status watched = watchJob(stub, job_id, &messages);
  EXPECT_TRUE(watched.ok()) << watched.error_message();
  if (messages.empty()) {
    ADD_FAILURE() << "WatchJob sent nothing";
    return 0;
  }
  double progress = 0.0;
  for (const auto& m : messages) {
    EXPECT_EQ(m.job().id(), job_id);
    EXPECT_GE(m.job().progress(), progress) << "progress went backwards at stage '" << m.job().stage() << "'";
    progress = m.job().progress();
  }
  EXPECT_GE(messages.size(), min_messages) << "at least the state when watching began and the final one";
  std::size_t log_lines = 0;
  for (const auto& m : messages) log_lines += static_cast<std::size_t>(m.log_lines_size());
  EXPECT_GT(log_lines, 0U) << "the job's log lines are streamed";
  const pb::JobProgress& last = messages.back();
  EXPECT_TRUE(last.is_final());
  EXPECT_EQ(last.job().state(), pb::JOB_STATE_SUCCEEDED) << last.job().error();
  EXPECT_DOUBLE_EQ(last.job().progress(), 1.0);
  for (std::size_t i = 0; i + 1 < messages.size(); ++i) EXPECT_FALSE(messages[i].is_final());
  return last.job().model_version();
}

}  // namespace cep::service_test
