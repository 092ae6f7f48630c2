#pragma once
/// @file
/// A real gRPC server on 127.0.0.1 for the cep::rpc tests: `cep.v1.Registry` with two methods
/// that only say who called. ListModels (a synchronous handler) answers Authenticator::identify,
/// GetModel (a callback handler, as the Monitor's reactors use) identifyStream; the identity
/// travels in the trailing metadata "cep-identity", a refusal as the call's status.
#include <grpcpp/grpcpp.h>

#include <chrono>
#include <memory>
#include <string>

#include "cep/rpc/auth.hpp"
#include "cep/rpc/status.hpp"
#include "cep/rpc/tls.hpp"
#include "cep/v1/registry.grpc.pb.h"

namespace cep::rpc_test {

namespace pb = ::cep::v1;
using namespace std::chrono_literals;

class IdentityService final : public pb::Registry::WithCallbackMethod_GetModel<pb::Registry::Service> {
 public:
  explicit IdentityService(const rpc::Authenticator& auth) : auth_(auth) {}

  grpc::Status ListModels(grpc::ServerContext* context, const pb::ListModelsRequest*,
                          pb::ListModelsResponse*) override {
    return rpc::guarded("ListModels", [&] {
      context->AddTrailingMetadata("cep-identity", auth_.identify(*context));
      return grpc::Status::OK;
    });
  }

  grpc::ServerUnaryReactor* GetModel(grpc::CallbackServerContext* context, const pb::GetModelRequest*,
                                     pb::GetModelResponse*) override {
    auto* reactor = context->DefaultReactor();
    reactor->Finish(rpc::guarded("GetModel", [&] {
      context->AddTrailingMetadata("cep-identity", auth_.identifyStream(*context));
      return grpc::Status::OK;
    }));
    return reactor;
  }

 private:
  const rpc::Authenticator& auth_;
};

/// The service on 127.0.0.1:<any port>, with the given credentials.
class IdentityServer {
 public:
  explicit IdentityServer(rpc::AuthOptions auth, const rpc::TlsOptions& tls = {})
      : auth_(std::move(auth)), service_(auth_) {
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", rpc::serverCredentials(tls), &port_);
    builder.RegisterService(&service_);
    server_ = builder.BuildAndStart();
    if (!server_ || port_ == 0) throw std::runtime_error("the identity server did not start");
  }
  ~IdentityServer() { server_->Shutdown(std::chrono::system_clock::now() + 2s); }

  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }

 private:
  rpc::Authenticator auth_;
  IdentityService service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
};

/// What a call learnt: its status and, when it succeeded, the identity the server gave it.
struct Answer {
  grpc::Status status;
  std::string identity;
};

/// Calls ListModels (stream = false: identify) or GetModel (stream = true: identifyStream) with
/// `authorization` metadata if given ("" = none).
inline Answer ask(const std::shared_ptr<grpc::Channel>& channel, const std::string& authorization,
                  bool stream = false) {
  auto stub = pb::Registry::NewStub(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + 10s);
  if (!authorization.empty()) context.AddMetadata("authorization", authorization);
  Answer answer;
  if (stream) {
    pb::GetModelResponse response;
    answer.status = stub->GetModel(&context, {}, &response);
  } else {
    pb::ListModelsResponse response;
    answer.status = stub->ListModels(&context, {}, &response);
  }
  const auto& trailers = context.GetServerTrailingMetadata();
  if (const auto it = trailers.find("cep-identity"); it != trailers.end()) {
    answer.identity.assign(it->second.data(), it->second.size());
  }
  return answer;
}

inline std::shared_ptr<grpc::Channel> insecureChannel(const std::string& address) {
  return grpc::CreateChannel(address, grpc::InsecureChannelCredentials());
}

}  // namespace cep::rpc_test
