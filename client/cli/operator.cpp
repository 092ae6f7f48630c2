#include "operator.hpp"

#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>

#include "cep/core/error.hpp"
#include "cep/rpc/auth.hpp"
#include "cep/rpc/status.hpp"
#include "cep/rpc/tls.hpp"
#include "cep/v1/monitor.grpc.pb.h"
#include "cep/v1/registry.grpc.pb.h"

namespace cep::cli {
namespace {

namespace pb = ::cep::v1;

/// "MODEL_STATUS_ACTIVE" → "active" (the prefix is everything up to the enum's own name).
std::string enumName(const std::string& full, const std::string& prefix) {
  std::string s = full.rfind(prefix, 0) == 0 ? full.substr(prefix.size()) : full;
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

/// A channel and the call settings every command shares.
class Client {
 public:
  explicit Client(const OperatorOptions& o) : o_(o) {
    rpc::ClientTlsOptions tls;
    tls.ca = o.tls_ca;
    const auto channel = grpc::CreateChannel(o.server, rpc::channelCredentials(tls));
    registry_ = pb::Registry::NewStub(channel);
    monitor_ = pb::Monitor::NewStub(channel);
    const std::filesystem::path path =
        o.token_file == "default" ? std::filesystem::path("var/cep.token") : std::filesystem::path(o.token_file);
    if (o.token_file != "none" && (o.token_file != "default" || std::filesystem::exists(path))) {
      token_ = rpc::readClientToken(path, o.token_name);
    }
  }
  /// Makes one unary call `method` of `stub` with the deadline and the token; throws Error
  /// naming the call, the server, the status code and the server's message when it fails.
  template <class Stub, class Request, class Response>
  void call(Stub& stub, grpc::Status (Stub::*method)(grpc::ClientContext*, const Request&, Response*),
            const char* name, const Request& request, Response* response) const {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() +
                     std::chrono::milliseconds(static_cast<long long>(o_.timeout_s * 1000.0)));
    if (!token_.empty()) rpc::addBearerToken(ctx, token_);
    const grpc::Status s = (stub.*method)(&ctx, request, response);
    if (s.ok()) return;
    throw Error("cep: " + std::string(name) + " on " + o_.server + ": " +
                std::string(rpc::statusCodeName(s.error_code())) + ": " + s.error_message());
  }
  pb::Registry::Stub& registry() { return *registry_; }
  pb::Monitor::Stub& monitor() { return *monitor_; }

 private:
  const OperatorOptions& o_;
  std::unique_ptr<pb::Registry::Stub> registry_;
  std::unique_ptr<pb::Monitor::Stub> monitor_;
  std::string token_;
};

}  // namespace

int runModelsList(const OperatorOptions& o, std::ostream& out) {
  Client client(o);
  pb::ListModelsResponse response;
  client.call(client.registry(), &pb::Registry::Stub::ListModels, "ListModels", pb::ListModelsRequest{}, &response);
  out << "version  status   method  created (UTC)         training recordings\n";
  for (const pb::Model& m : response.models()) {
    const std::time_t t = static_cast<std::time_t>(m.created_at_unix_ms() / 1000);
    char when[32];
    std::strftime(when, sizeof(when), "%Y-%m-%d %H:%M:%S", std::gmtime(&t));
    char line[256];
    std::snprintf(line, sizeof(line), "%7lld  %-7s  %-6s  %s   %d", static_cast<long long>(m.version()),
                  enumName(pb::ModelStatus_Name(m.status()), "MODEL_STATUS_").c_str(),
                  enumName(pb::DetectionMethod_Name(m.method()), "DETECTION_METHOD_").c_str(), when,
                  m.training_recordings_size());
    out << line << (m.hold_reason().empty() ? "" : "  held: " + m.hold_reason()) << '\n';
  }
  if (response.models().empty()) out << "(no models: train one with cep-trainer train)\n";
  return 0;
}

int runModelsActivate(const OperatorOptions& o, std::int64_t version, const std::string& reason, bool force,
                      std::ostream& out) {
  Client client(o);
  pb::ActivateModelRequest req;
  req.set_version(version);
  req.set_reason(reason);
  req.set_force(force);
  pb::ActivateModelResponse response;
  client.call(client.registry(), &pb::Registry::Stub::ActivateModel, "ActivateModel", req, &response);
  out << "model " << version << " is active";
  if (response.previous_version() > 0) out << " (was " << response.previous_version() << ")";
  out << '\n';
  return 0;
}

int runModelsRollback(const OperatorOptions& o, const std::string& reason, std::ostream& out) {
  Client client(o);
  pb::RollbackRequest req;
  req.set_reason(reason);
  pb::RollbackResponse response;
  client.call(client.registry(), &pb::Registry::Stub::Rollback, "Rollback", req, &response);
  out << "rolled back from model " << response.previous_version() << " to model " << response.model().version()
      << '\n';
  return 0;
}

int runSessions(const OperatorOptions& o, std::ostream& out) {
  Client client(o);
  pb::ListSessionsResponse response;
  client.call(client.monitor(), &pb::Monitor::Stub::ListSessions, "ListSessions", pb::ListSessionsRequest{},
              &response);
  out << "session  robot  task  model  frames  rate [Hz]  policy  label  reaction\n";
  for (const pb::SessionInfo& s : response.sessions()) {
    char line[512];
    std::snprintf(line, sizeof(line), "%s  %s  %s  %lld%s  %llu  %.0f  %s  %s  %s", s.session_id().c_str(),
                  s.robot_id().c_str(), s.task().empty() ? "-" : s.task().c_str(),
                  static_cast<long long>(s.model_version()), s.pinned() ? " (pinned)" : "",
                  static_cast<unsigned long long>(s.frames()), s.frame_rate_hz(),
                  enumName(pb::PolicyState_Name(s.policy_state()), "POLICY_STATE_").c_str(),
                  enumName(pb::ContactClass_Name(s.label()), "CONTACT_CLASS_").c_str(),
                  enumName(pb::ReactionKind_Name(s.reaction()), "REACTION_KIND_").c_str());
    out << line << '\n';
  }
  if (response.sessions().empty()) out << "(no live sessions)\n";
  return 0;
}

int runResume(const OperatorOptions& o, const std::string& robot, const std::string& reason, std::ostream& out) {
  Client client(o);
  pb::ResumeRequest req;
  req.set_robot_id(robot);
  req.set_reason(reason);
  pb::ResumeResponse response;
  client.call(client.monitor(), &pb::Monitor::Stub::Resume, "Resume", req, &response);
  out << "resumed " << robot << " (session " << response.session_id() << ") from "
      << enumName(pb::PolicyState_Name(response.before()), "POLICY_STATE_") << '\n';
  return 0;
}

}  // namespace cep::cli
