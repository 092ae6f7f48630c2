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
    channel_ = grpc::CreateChannel(o.server, rpc::channelCredentials(tls));
    const std::filesystem::path path =
        o.token_file == "default" ? std::filesystem::path("var/cep.token") : std::filesystem::path(o.token_file);
    if (o.token_file != "none" && (o.token_file != "default" || std::filesystem::exists(path))) {
      token_ = rpc::readClientToken(path, o.token_name);
    }
  }
  void prepare(grpc::ClientContext& ctx) const {
    ctx.set_deadline(std::chrono::system_clock::now() +
                     std::chrono::milliseconds(static_cast<long long>(o_.timeout_s * 1000.0)));
    if (!token_.empty()) rpc::addBearerToken(ctx, token_);
  }
  /// Throws Error naming the server, the call, the status code and the server's message.
  void check(const grpc::Status& s, const char* call) const {
    if (s.ok()) return;
    throw Error("cep: " + std::string(call) + " on " + o_.server + ": " +
                std::string(rpc::statusCodeName(s.error_code())) + ": " + s.error_message());
  }
  std::shared_ptr<grpc::Channel> channel() const { return channel_; }

 private:
  const OperatorOptions& o_;
  std::shared_ptr<grpc::Channel> channel_;
  std::string token_;
};

}  // namespace

int runModelsList(const OperatorOptions& o, std::ostream& out) {
  const Client client(o);
  auto stub = pb::Registry::NewStub(client.channel());
  grpc::ClientContext ctx;
  client.prepare(ctx);
  pb::ListModelsResponse response;
  client.check(stub->ListModels(&ctx, pb::ListModelsRequest{}, &response), "ListModels");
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
  const Client client(o);
  auto stub = pb::Registry::NewStub(client.channel());
  grpc::ClientContext ctx;
  client.prepare(ctx);
  pb::ActivateModelRequest req;
  req.set_version(version);
  req.set_reason(reason);
  req.set_force(force);
  pb::ActivateModelResponse response;
  client.check(stub->ActivateModel(&ctx, req, &response), "ActivateModel");
  out << "model " << version << " is active";
  if (response.previous_version() > 0) out << " (was " << response.previous_version() << ")";
  out << '\n';
  return 0;
}

int runModelsRollback(const OperatorOptions& o, const std::string& reason, std::ostream& out) {
  const Client client(o);
  auto stub = pb::Registry::NewStub(client.channel());
  grpc::ClientContext ctx;
  client.prepare(ctx);
  pb::RollbackRequest req;
  req.set_reason(reason);
  pb::RollbackResponse response;
  client.check(stub->Rollback(&ctx, req, &response), "Rollback");
  out << "rolled back from model " << response.previous_version() << " to model " << response.model().version()
      << '\n';
  return 0;
}

int runSessions(const OperatorOptions& o, std::ostream& out) {
  const Client client(o);
  auto stub = pb::Monitor::NewStub(client.channel());
  grpc::ClientContext ctx;
  client.prepare(ctx);
  pb::ListSessionsResponse response;
  client.check(stub->ListSessions(&ctx, pb::ListSessionsRequest{}, &response), "ListSessions");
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
  const Client client(o);
  auto stub = pb::Monitor::NewStub(client.channel());
  grpc::ClientContext ctx;
  client.prepare(ctx);
  pb::ResumeRequest req;
  req.set_robot_id(robot);
  req.set_reason(reason);
  pb::ResumeResponse response;
  client.check(stub->Resume(&ctx, req, &response), "Resume");
  out << "resumed " << robot << " (session " << response.session_id() << ") from "
      << enumName(pb::PolicyState_Name(response.before()), "POLICY_STATE_") << '\n';
  return 0;
}

}  // namespace cep::cli
