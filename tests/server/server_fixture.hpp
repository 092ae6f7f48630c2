#pragma once
/// @file
/// A real classifier server for tests: a registry file in a fresh temporary directory with
/// synthetic models and task references, a ClassifierServer on 127.0.0.1 (any free port), and
/// a Monitor client that streams a recording and collects every response.

#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "cep/core/contact_event_pipeline.hpp"
#include "cep/core/model_artifact.hpp"
#include "cep/core/recording.hpp"
#include "cep/server/classifier_server.hpp"
#include "cep/v1/monitor.grpc.pb.h"
#include "support/test_model.hpp"

namespace cep::test {

namespace pb = ::cep::v1;

/// The synthetic task of seed 7 (support/test_model.hpp), built once per process.
const SyntheticTask& task();
/// A TBM artifact trained on it (seed 7), built once per process.
const ModelArtifact& tbmArtifact();

/// Everything one Monitor.Stream call returned.
struct StreamResult {
  pb::StreamOpened opened;
  std::vector<pb::Verdict> verdicts;             ///< in frame order
  std::vector<pb::ModelSwitched> switches;
  std::vector<std::size_t> switch_before;        ///< verdicts received before each switch message
  bool closed = false;                           ///< the server answered `close`
  std::vector<std::size_t> resumed_before;       ///< with resume_after_stop: frame indexes a resume preceded
  grpc::Status status;
};

/// One Monitor.Stream call driven by hand (open, frames, finish), for tests that keep a
/// stream open while they do something else. Its deadline is 60 s.
struct LiveStream {
  explicit LiveStream(pb::Monitor::Stub& stub) : stream(stub.Stream(&context)) {
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  }
  bool send(const pb::StreamRequest& r) { return stream->Write(r); }
  /// Sends `open`; true when `opened` came back (it is in `response`).
  bool open(const pb::OpenStream& o) {
    pb::StreamRequest r;
    *r.mutable_open() = o;
    return send(r) && stream->Read(&response) && response.has_opened();
  }
  /// Sends frames, returns the verdicts of their response (empty when the stream ended).
  std::vector<pb::Verdict> frames(const pb::StreamRequest& r) {
    if (!send(r)) return {};
    while (stream->Read(&response)) {
      if (response.has_verdicts()) return {response.verdicts().verdicts().begin(), response.verdicts().verdicts().end()};
    }
    return {};
  }
  /// Half-closes, reads what is left, returns the status.
  grpc::Status finish() {
    stream->WritesDone();
    while (stream->Read(&response)) {
    }
    return stream->Finish();
  }
  grpc::ClientContext context;
  std::unique_ptr<grpc::ClientReaderWriter<pb::StreamRequest, pb::StreamResponse>> stream;
  pb::StreamResponse response;
};

/// The open request for streaming `r` (all its channels, in canonical order).
pb::OpenStream openFor(const Recording& r, const std::string& robot, const std::string& task = "");
/// One batch of frames [first, first + count) of `r`, seq = index + 1.
pb::StreamRequest framesOf(const Recording& r, std::size_t first, std::size_t count);

/// Streams `r` lock-step (a batch, then its responses), closes, and reads the status.
/// `between` (optional) runs after each batch with the number of frames sent so far. With
/// `resume_after_stop`, a batch whose verdicts end stopped is followed by a resume (an
/// operator's), as open-loop replays re-arm the policy.
StreamResult streamRecording(pb::Monitor::Stub& stub, const Recording& r, const pb::OpenStream& open,
                             std::size_t batch = 16, const std::function<void(std::size_t)>& between = {},
                             bool resume_after_stop = false);

/// The offline replay of `r` through a ContactEventPipeline, from frame `first` (with the
/// stream's time origin, as a pipeline that joins the stream there), with the reactions
/// re-armed before each frame index in `resumes`.
std::vector<PipelineStep> offlineReplay(std::shared_ptr<const PipelineModel> model, const Recording& r,
                                        std::shared_ptr<const Recording> reference = nullptr, std::size_t first = 0,
                                        const std::vector<std::size_t>& resumes = {});

/// Asserts that `v` is the verdict `step` describes (label, probabilities within 1e-12,
/// detection, distance, reaction).
void expectVerdictEquals(const pb::Verdict& v, const PipelineStep& step, const std::string& where);

class ServerFixture : public ::testing::Test {
 protected:
  void SetUp() override;
  void TearDown() override;

  /// Publishes `artifact` into the registry (activated when `activate`); returns its version.
  std::int64_t publish(const ModelArtifact& artifact, bool activate);
  /// Publishes bytes that are not an artifact (a corrupt model); returns its version.
  std::int64_t publishCorrupt();
  /// Imports `free_air` as the reference run of `task`.
  void importReference(Recording free_air, const std::string& task);
  /// Starts the server (options adjusted by `tweak`).
  server::ClassifierServer& start(const std::function<void(server::ClassifierServer::Options&)>& tweak = {});
  std::shared_ptr<grpc::Channel> channel() const;
  std::unique_ptr<pb::Monitor::Stub> stub() const;

  std::filesystem::path dir_;
  std::filesystem::path db_;
  std::unique_ptr<server::ClassifierServer> server_;
};

}  // namespace cep::test
