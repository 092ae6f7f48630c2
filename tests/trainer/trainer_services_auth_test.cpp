// Security of the trainer's services (issue #16 §6, acceptance 5) over real gRPC on 127.0.0.1
// with a real SQLite file: admin calls without or with a wrong token are refused with
// UNAUTHENTICATED and change nothing in the registry; with the right token the audit actor is
// the token's name whatever the request claims; over mTLS it is the client certificate's common
// name. And TrainerServices hosted by a server the test builds itself, in the documented order.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "cep/registry/registry.hpp"
#include "cep/rpc/auth.hpp"
#include "cep/rpc/tls.hpp"
#include "cep/trainer/trainer_service.hpp"
#include "cep/trainer/trainer_services.hpp"
#include "support/tls_files.hpp"
#include "trainer/trainer_service_support.hpp"

namespace cep {
namespace {

using namespace service_test;
namespace fs = std::filesystem;
using grpc::StatusCode;

const std::string kOperatorToken = "operator-5f1c0e6a9b2d4c7e";
const std::string kAliceToken = "alice-0a1b2c3d4e5f6a7b8c9d";

registry::NewModel fakeModel(const std::string& artifact) {
  registry::NewModel m;
  m.method = "tbm";
  m.params_json = "{}";
  m.channels = "tau1";
  m.metrics_json = "{}";
  m.artifact = artifact;
  return m;
}

/// A client context with a deadline and, unless `token` is empty, the bearer token.
std::unique_ptr<grpc::ClientContext> callContext(const std::string& token) {
  auto context = std::make_unique<grpc::ClientContext>();
  setDeadline(*context, 10s);
  if (!token.empty()) rpc::addBearerToken(*context, token);
  return context;
}

grpc::Status activateAs(Client& c, const std::string& token, std::int64_t version, const std::string& actor,
                        const std::string& reason = "promote") {
  const auto context = callContext(token);
  pb::ActivateModelRequest request;
  request.set_version(version);
  request.set_actor(actor);
  request.set_reason(reason);
  pb::ActivateModelResponse response;
  return c.registry->ActivateModel(context.get(), request, &response);
}

grpc::Status rollbackAs(Client& c, const std::string& token, const std::string& actor) {
  const auto context = callContext(token);
  pb::RollbackRequest request;
  request.set_actor(actor);
  request.set_reason("back");
  pb::RollbackResponse response;
  return c.registry->Rollback(context.get(), request, &response);
}

grpc::Status startTrainingAs(Client& c, const std::string& token, std::int64_t* job_id = nullptr) {
  const auto context = callContext(token);
  pb::StartTrainingRequest request;
  request.set_spec_json(kFastSpec);
  pb::StartTrainingResponse response;
  const grpc::Status s = c.trainer->StartTraining(context.get(), request, &response);
  if (job_id) *job_id = response.job_id();
  return s;
}

grpc::Status cancelAs(Client& c, const std::string& token, std::int64_t job, const std::string& actor,
                      pb::CancelJobResponse* response) {
  const auto context = callContext(token);
  pb::CancelJobRequest request;
  request.set_job_id(job);
  request.set_actor(actor);
  request.set_reason("wrong set");
  return c.trainer->CancelJob(context.get(), request, response);
}

grpc::Status uploadAs(Client& c, const std::string& token, const std::string& name, const std::string& csv) {
  const auto context = callContext(token);
  pb::UploadRecordingResponse response;
  auto writer = c.trainer->UploadRecording(context.get(), &response);
  pb::UploadRecordingChunk header;
  header.mutable_header()->set_name(name);
  if (writer->Write(header)) {
    pb::UploadRecordingChunk data;
    data.set_data(csv);
    writer->Write(data);
  }
  writer->WritesDone();
  return writer->Finish();
}

class TrainerServicesAuth : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("cep_trainer_services_auth_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    client_.reset();
    server_.reset();
    if (!HasFailure()) fs::remove_all(dir_);
  }

  fs::path db() const { return dir_ / "cep.db"; }

  fs::path tokenFile() const {
    const fs::path path = dir_ / "cep.token";
    std::ofstream(path) << "# test tokens\noperator " << kOperatorToken << "\nalice " << kAliceToken << "\n";
    fs::permissions(path, fs::perms::owner_read | fs::perms::owner_write);
    return path;
  }

  Client& start(const std::function<void(trainer::TrainerServer::Options&)>& tweak = {},
                std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::InsecureChannelCredentials()) {
    trainer::TrainerServer::Options o{.listen = "127.0.0.1:0", .registry = db()};
    o.poll_ms = 20;
    o.auth.token_file = tokenFile();
    if (tweak) tweak(o);
    server_ = std::make_unique<trainer::TrainerServer>(o);
    server_->start();
    client_ = std::make_unique<Client>(server_->address());
    client_->channel = grpc::CreateChannel(server_->address(), credentials);
    client_->trainer = pb::Trainer::NewStub(client_->channel);
    client_->registry = pb::Registry::NewStub(client_->channel);
    return *client_;
  }

  /// Two published models, version 1 active, and a job queued by a trainer on another host.
  std::int64_t seed() const {
    registry::Registry reg(db());
    reg.publishModel(fakeModel("first"));
    reg.publishModel(fakeModel("second"));
    reg.activateModel(1, "cli", "seed");
    return reg.createJob("train", "{}", "elsewhere:1");
  }

  /// Everything the registry file holds, as text, through a connection of the test's own.
  std::string state() const {
    registry::Registry r(db());
    std::ostringstream o;
    for (const auto& rec : r.listRecordings()) o << "recording " << rec.id << ' ' << rec.name << '\n';
    for (const auto& j : r.listJobs()) {
      o << "job " << j.id << ' ' << toString(j.state) << " '" << j.error << "' log '" << r.jobLog(j.id) << "'\n";
    }
    for (const auto& m : r.listModels()) o << "model " << m.version << ' ' << toString(m.status) << '\n';
    for (const auto& a : r.auditLog()) o << "audit " << a.id << ' ' << a.action << ' ' << a.actor << '\n';
    return o.str();
  }

  fs::path dir_;
  std::unique_ptr<trainer::TrainerServer> server_;
  std::unique_ptr<Client> client_;
};

TEST_F(TrainerServicesAuth, AdminCallsWithoutOrWithAWrongTokenAreRefusedAndChangeNothing) {
  const std::int64_t job = seed();
  Client& c = start();
  const std::string before = state();
  const std::string csv = trainingSet().front().second;
  for (const std::string& token : {std::string(), std::string("not-a-token-of-this-server")}) {
    SCOPED_TRACE(token.empty() ? "no token" : "wrong token");
    const std::string expected = token.empty() ? "cep: no token" : "cep: wrong token";
    pb::CancelJobResponse cancelled;
    for (const grpc::Status& s :
         {activateAs(c, token, 2, "root"), rollbackAs(c, token, "root"), startTrainingAs(c, token),
          cancelAs(c, token, job, "root", &cancelled), uploadAs(c, token, "intruder", csv)}) {
      EXPECT_EQ(s.error_code(), StatusCode::UNAUTHENTICATED) << s.error_message();
      EXPECT_EQ(s.error_message().rfind(expected, 0), 0U) << s.error_message();
      EXPECT_EQ(s.error_message().find("not-a-token"), std::string::npos) << s.error_message();
    }
  }
  EXPECT_EQ(state(), before);
  registry::Registry reg(db());
  EXPECT_EQ(reg.activeModel()->version, 1);
  ASSERT_EQ(reg.auditLog().size(), 1U);
  EXPECT_EQ(reg.auditLog()[0].actor, "cli");
  EXPECT_EQ(reg.job(job)->state, registry::JobState::kQueued);
  EXPECT_TRUE(reg.listRecordings().empty());
  EXPECT_EQ(reg.listJobs().size(), 1U);
}

TEST_F(TrainerServicesAuth, ReadOnlyCallsStayOpen) {
  seed();
  Client& c = start();
  EXPECT_EQ(listModels(*c.registry).size(), 2U);
  EXPECT_EQ(listJobs(*c.trainer).size(), 1U);
  EXPECT_TRUE(listRecordings(*c.trainer).empty());
  {
    grpc::ClientContext context;
    setDeadline(context, 10s);
    pb::GetModelRequest request;
    request.set_version(2);
    request.set_include_artifact(true);
    pb::GetModelResponse response;
    ASSERT_TRUE(c.registry->GetModel(&context, request, &response).ok());
    EXPECT_EQ(response.artifact(), "second");
  }
  grpc::ClientContext context;
  setDeadline(context, 10s);
  auto stream = c.registry->WatchActiveModel(&context, {});
  pb::ActiveModelUpdate update;
  ASSERT_TRUE(stream->Read(&update));
  EXPECT_EQ(update.model().version(), 1);
  context.TryCancel();
  stream->Finish();
}

TEST_F(TrainerServicesAuth, TheAuditActorIsTheTokensNameNotTheRequestsActor) {
  const std::int64_t job = seed();
  Client& c = start();
  const grpc::Status activated = activateAs(c, kOperatorToken, 2, "root");
  ASSERT_TRUE(activated.ok()) << activated.error_message();
  const grpc::Status rolled_back = rollbackAs(c, kAliceToken, "root\nadmin");
  ASSERT_TRUE(rolled_back.ok()) << rolled_back.error_message();
  pb::CancelJobResponse cancelled;
  const grpc::Status cancel = cancelAs(c, kOperatorToken, job, "root", &cancelled);
  ASSERT_TRUE(cancel.ok()) << cancel.error_message();

  registry::Registry reg(db());
  const auto audit = reg.auditLog();
  ASSERT_EQ(audit.size(), 3U);
  EXPECT_EQ(audit[1].action, "activate");
  EXPECT_EQ(audit[1].to_version, 2);
  EXPECT_EQ(audit[1].actor, "token:operator");
  EXPECT_EQ(audit[1].reason, "promote (request actor: root)");
  EXPECT_EQ(audit[2].action, "rollback");
  EXPECT_EQ(audit[2].actor, "token:alice");
  EXPECT_EQ(audit[2].reason, "back (request actor: root\\nadmin)");  // escaped, never raw
  EXPECT_EQ(reg.job(job)->error, "cancelled by token:operator: wrong set (request actor: root)");
  EXPECT_EQ(cancelled.job().error(), reg.job(job)->error);
}

TEST_F(TrainerServicesAuth, UploadsAndTrainingWithATokenNameWhoQueuedTheJob) {
  Client& c = start();
  for (const auto& [name, csv] : trainingSet()) {
    const grpc::Status s = uploadAs(c, kAliceToken, name, csv);
    ASSERT_TRUE(s.ok()) << name << ": " << s.error_message();
  }
  EXPECT_EQ(listRecordings(*c.trainer).size(), trainingSet().size());
  std::int64_t job = 0;
  const grpc::Status started = startTrainingAs(c, kAliceToken, &job);
  ASSERT_TRUE(started.ok()) << started.error_message();
  {
    registry::Registry reg(db());
    const std::string log = reg.jobLog(job);
    EXPECT_EQ(log.rfind("queued by token:alice\n", 0), 0U) << log;
  }
  pb::CancelJobResponse cancelled;
  ASSERT_TRUE(cancelAs(c, kOperatorToken, job, "", &cancelled).ok());
  std::vector<pb::JobProgress> messages;
  ASSERT_TRUE(watchJob(*c.trainer, job, &messages).ok());
  ASSERT_FALSE(messages.empty());
  const pb::Job& last = messages.back().job();
  if (last.state() == pb::JOB_STATE_CANCELLED) {
    EXPECT_EQ(last.error(), "cancelled by token:operator: wrong set") << last.error();
  } else {
    // The fast job may have published before the cancel reached its checkpoint.
    EXPECT_EQ(last.state(), pb::JOB_STATE_SUCCEEDED) << last.error();
  }
}

// --- TLS and mTLS ------------------------------------------------------------------------------

TEST_F(TrainerServicesAuth, OverMutualTlsTheAuditActorIsTheClientCertificate) {
  seed();
  test::TlsFiles files(dir_ / "tls");
  files.makeClient("controller", "cell-controller-3");
  const rpc::ClientTlsOptions client{
      .ca = files.ca(), .cert = files.cert("controller"), .key = files.key("controller")};
  Client& c = start(
      [&](trainer::TrainerServer::Options& o) {
        o.auth.token_file.reset();  // certificates only
        o.tls = {.cert = files.serverCert(), .key = files.serverKey(), .client_ca = files.ca()};
      },
      rpc::channelCredentials(client));
  const grpc::Status activated = activateAs(c, "", 2, "root");
  ASSERT_TRUE(activated.ok()) << activated.error_message();
  registry::Registry reg(db());
  EXPECT_EQ(reg.auditLog().back().actor, "cert:cell-controller-3");
  EXPECT_EQ(reg.auditLog().back().reason, "promote (request actor: root)");

  // Without a client certificate, or in plaintext, there is no connection at all.
  Client plain(server_->address());
  EXPECT_EQ(activateAs(plain, "", 1, "root").error_code(), StatusCode::UNAVAILABLE);
  const auto anonymous = grpc::CreateChannel(server_->address(), rpc::channelCredentials({.ca = files.ca()}));
  pb::ListModelsResponse models;
  EXPECT_EQ(pb::Registry::NewStub(anonymous)->ListModels(callContext("").get(), {}, &models).error_code(),
            StatusCode::UNAVAILABLE);
  EXPECT_EQ(reg.activeModel()->version, 2);
}

TEST_F(TrainerServicesAuth, OverTlsATokenIsStillNeeded) {
  seed();
  test::TlsFiles files(dir_ / "tls");
  Client& c =
      start([&](trainer::TrainerServer::Options& o) { o.tls = {.cert = files.serverCert(), .key = files.serverKey()}; },
            rpc::channelCredentials({.ca = files.ca()}));
  EXPECT_EQ(activateAs(c, "", 2, "root").error_code(), StatusCode::UNAUTHENTICATED);
  const grpc::Status activated = activateAs(c, kOperatorToken, 2, "root");
  ASSERT_TRUE(activated.ok()) << activated.error_message();
  EXPECT_EQ(registry::Registry(db()).auditLog().back().actor, "token:operator");
  Client plain(server_->address());
  EXPECT_EQ(activateAs(plain, kOperatorToken, 1, "root").error_code(), StatusCode::UNAVAILABLE);
}

TEST_F(TrainerServicesAuth, AnUnusableTokenFileOrTlsFileStopsTheStart) {
  const fs::path open_file = dir_ / "open.token";
  std::ofstream(open_file) << "operator " << kOperatorToken << "\n";
  fs::permissions(open_file, fs::perms::owner_read | fs::perms::owner_write | fs::perms::others_read);
  trainer::TrainerServer open_tokens({.listen = "127.0.0.1:0", .registry = db(), .auth = {.token_file = open_file}});
  try {
    open_tokens.start();
    ADD_FAILURE() << "started with a token file others may read";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("has mode 0604"), std::string::npos) << e.what();
  }
  open_tokens.wait();  // returns: the server never ran
  trainer::TrainerServer no_cert(
      {.listen = "127.0.0.1:0", .registry = db(), .tls = {.cert = dir_ / "missing.pem", .key = dir_ / "missing.key"}});
  EXPECT_THROW(no_cert.start(), Error);
}

// --- Hosted by another server ----------------------------------------------------------------------

/// A host as cep-server is one: its own builder and server, the services registered on it.
struct Host {
  explicit Host(trainer::TrainerServices::Options options) : services(std::move(options)) {
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    services.registerWith(builder);
    server = builder.BuildAndStart();
    services.start();
  }
  ~Host() { stop(); }
  void stop() {
    if (!server) return;
    services.beginShutdown();
    server->Shutdown(std::chrono::system_clock::now() + 2s);
    services.finishShutdown();
    server->Wait();
    server.reset();
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(port); }

  trainer::TrainerServices services;
  std::unique_ptr<grpc::Server> server;
  int port = 0;
};

TEST_F(TrainerServicesAuth, ARegistryOnlyHostServesTheRegistryAndLeavesJobsAlone) {
  seed();
  std::int64_t orphan = 0;
  {
    registry::Registry reg(db());
    orphan = reg.createJob("train", "{}", "");  // no owner: a trainer host would take it for dead
  }
  const auto auth = std::make_shared<const rpc::Authenticator>(rpc::AuthOptions{.token_file = tokenFile()});
  Host host({.registry = db(), .enable_trainer = false, .poll_ms = 20, .authenticator = auth});
  ASSERT_NE(host.port, 0);
  Client c(host.address());
  EXPECT_EQ(listModels(*c.registry).size(), 2U);
  // The shared Authenticator guards the hosted admin calls.
  EXPECT_EQ(activateAs(c, "", 2, "root").error_code(), StatusCode::UNAUTHENTICATED);
  ASSERT_TRUE(activateAs(c, kAliceToken, 2, "root").ok());
  EXPECT_EQ(registry::Registry(db()).auditLog().back().actor, "token:alice");
  // No Trainer service here.
  grpc::ClientContext context;
  setDeadline(context, 10s);
  pb::ListJobsResponse jobs;
  EXPECT_EQ(c.trainer->ListJobs(&context, {}, &jobs).error_code(), StatusCode::UNIMPLEMENTED);
  EXPECT_EQ(registry::Registry(db()).job(orphan)->state, registry::JobState::kQueued);

  // With the Trainer service, the host judges the orphan dead.
  host.stop();
  Host trainer_host({.registry = db(), .enable_trainer = true, .poll_ms = 20});
  EXPECT_EQ(registry::Registry(db()).job(orphan)->state, registry::JobState::kInterrupted);
  EXPECT_EQ(listJobs(*Client(trainer_host.address()).trainer).size(), 2U);
}

TEST_F(TrainerServicesAuth, BeginShutdownEndsOpenStreamsBeforeTheServerStops) {
  seed();
  Host host({.registry = db(), .poll_ms = 20});
  Client c(host.address());
  grpc::ClientContext context;
  setDeadline(context, 20s);
  auto stream = c.registry->WatchActiveModel(&context, {});
  pb::ActiveModelUpdate update;
  ASSERT_TRUE(stream->Read(&update));
  host.services.beginShutdown();
  // The stream ends on its own (the server itself still runs: no Shutdown yet).
  EXPECT_FALSE(stream->Read(&update));
  const grpc::Status ended = stream->Finish();
  EXPECT_EQ(ended.error_code(), StatusCode::UNAVAILABLE) << ended.error_message();
  EXPECT_NE(ended.error_message().find("shutting down"), std::string::npos) << ended.error_message();
  // Unary calls are still served until the host shuts its server down.
  EXPECT_EQ(listModels(*c.registry).size(), 2U);
  host.stop();
}

}  // namespace
}  // namespace cep
