// cep-echo-server — the anchor of the load benchmark: a bare gRPC server with the Monitor
// service's Stream method, the threading model of cep-server (callback reactors, one per
// stream; read a request, write its one response, then read the next) and responses of the
// real server's shape and size, but no pipeline. cep-load against it measures what gRPC and
// the loopback cost by themselves; cep-server's figures are read as a ratio to these.
#include <grpcpp/grpcpp.h>
#include <signal.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <exception>
#include <iostream>
#include <memory>
#include <string>

#include "cep/v1/monitor.grpc.pb.h"

namespace {

namespace pb = cep::v1;

/// Constant verdict fields with the real server's shape: 4 probabilities, a 7-value retract
/// direction, every scalar non-zero so that protobuf encodes it as the real server's does.
void fillVerdict(const pb::Frame& frame, pb::Verdict* v) {
  v->set_seq(frame.seq());
  v->set_t(frame.t());
  v->set_label(pb::CONTACT_CLASS_TASK_CONTACT);
  if (v->probability_size() != 4) {
    v->clear_probability();
    for (const double p : {0.01, 0.96, 0.02, 0.01}) v->add_probability(p);
  }
  v->set_detected(true);
  v->set_classified(true);
  v->set_distance(1.2345678901234567);
  pb::Reaction* r = v->mutable_reaction();
  r->set_kind(pb::REACTION_KIND_CONTINUE);
  r->set_stiffness_scale(0.987654321);
  if (r->retract_direction_size() != 7) {
    r->clear_retract_direction();
    for (int j = 0; j < 7; ++j) r->add_retract_direction(0.3779644730092272);
  }
  r->set_retract_speed_rad_s(0.25);
  v->set_policy_state(pb::POLICY_STATE_NOMINAL);
  v->set_model_version(1);
  v->set_compute_us(12);
  v->set_window_ready(true);
}

/// One stream: never more than one read or one write in flight, so every request gets its
/// response before the next is read (the flow control of cep-server's session reactor).
class EchoStream final : public grpc::ServerBidiReactor<pb::StreamRequest, pb::StreamResponse> {
 public:
  explicit EchoStream(std::uint64_t id) : id_(id) { StartRead(&request_); }

  void OnReadDone(bool ok) override {
    if (!ok) {  // the client half-closed (or the call is cancelled)
      Finish(grpc::Status::OK);
      return;
    }
    const grpc::Status status = respond();
    if (!status.ok()) {
      Finish(status);
      return;
    }
    StartWrite(&response_);
  }

  void OnWriteDone(bool ok) override {
    if (!ok || closing_) {
      Finish(grpc::Status::OK);
      return;
    }
    StartRead(&request_);
  }

  void OnDone() override { delete this; }

 private:
  grpc::Status respond() {
    switch (request_.kind_case()) {
      case pb::StreamRequest::kOpen: {
        if (opened_) return {grpc::StatusCode::FAILED_PRECONDITION, "cep: echo: a second open on this stream"};
        opened_ = true;
        pb::StreamOpened* o = response_.mutable_opened();
        o->set_session_id("echo-" + std::to_string(id_));
        o->set_model_version(1);
        o->set_method(pb::DETECTION_METHOD_TBM);
        *o->mutable_model_channels() = request_.open().channels();
        o->set_window_length(85);
        o->set_sample_rate_hz(request_.open().sample_rate_hz());
        o->set_max_batch_frames(256);
        return grpc::Status::OK;
      }
      case pb::StreamRequest::kFrames: {
        if (!opened_) return {grpc::StatusCode::FAILED_PRECONDITION, "cep: echo: frames before open"};
        const auto& frames = request_.frames().frames();
        pb::VerdictBatch* batch = response_.mutable_verdicts();
        auto* verdicts = batch->mutable_verdicts();
        while (verdicts->size() > frames.size()) verdicts->RemoveLast();
        while (verdicts->size() < frames.size()) verdicts->Add();
        for (int i = 0; i < frames.size(); ++i) fillVerdict(frames[i], verdicts->Mutable(i));
        frames_ += static_cast<std::uint64_t>(frames.size());
        return grpc::Status::OK;
      }
      case pb::StreamRequest::kResume:
        response_.mutable_resumed()->set_before(pb::POLICY_STATE_NOMINAL);
        return grpc::Status::OK;
      case pb::StreamRequest::kClose:
        response_.mutable_closed()->set_frames(frames_);
        closing_ = true;
        return grpc::Status::OK;
      case pb::StreamRequest::KIND_NOT_SET:
        break;
    }
    return {grpc::StatusCode::INVALID_ARGUMENT, "cep: echo: a request without a kind"};
  }

  std::uint64_t id_;
  pb::StreamRequest request_;
  pb::StreamResponse response_;
  std::uint64_t frames_ = 0;
  bool opened_ = false;
  bool closing_ = false;
};

class EchoService final : public pb::Monitor::CallbackService {
 public:
  grpc::ServerBidiReactor<pb::StreamRequest, pb::StreamResponse>* Stream(grpc::CallbackServerContext*) override {
    return new EchoStream(next_id_.fetch_add(1, std::memory_order_relaxed) + 1);
  }

 private:
  std::atomic<std::uint64_t> next_id_{0};
};

/// HOST of "HOST:PORT" with the port the server bound.
std::string boundAddress(const std::string& listen, int port) {
  const auto colon = listen.rfind(':');
  return (colon == std::string::npos ? listen : listen.substr(0, colon)) + ":" + std::to_string(port);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cep-echo-server: a bare gRPC cep.v1.Monitor/Stream echo (the anchor of cep-load's benchmark)"};
  std::string listen = "127.0.0.1:0";
  app.add_option("--listen", listen, "HOST:PORT to listen on (port 0: any free port)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  // SIGINT/SIGTERM are taken synchronously by this thread (sigwait); gRPC's threads inherit the
  // blocked mask, so no handler runs inside them.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  try {
    EchoService service;
    grpc::ServerBuilder builder;
    builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
    int port = 0;
    builder.AddListeningPort(listen, grpc::InsecureServerCredentials(), &port);
    builder.RegisterService(&service);
    const std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
    if (!server || port == 0) {
      std::cerr << "cep-echo-server: cannot listen on '" << listen << "' (address in use or not a valid host:port)\n";
      return 1;
    }
    std::cout << "cep-echo-server: listening on " << boundAddress(listen, port) << std::endl;
    int signal_number = 0;
    while (sigwait(&signals, &signal_number) != 0) {
    }
    std::cerr << "cep-echo-server: " << (signal_number == SIGINT ? "SIGINT" : "SIGTERM") << " received, stopping\n";
    server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(1));
    server->Wait();
  } catch (const std::exception& e) {
    std::cerr << "cep-echo-server: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
