// End-to-end tests of the trainer service (issue #4 §7, acceptance 3): a real
// `cep-trainer serve` process on 127.0.0.1 with a real SQLite file, driven through the
// generated gRPC stubs; plus in-process TrainerServer tests for limits and shutdown.
// Every call and stream has a gRPC deadline, so a broken server fails a test instead of hanging it.
#include <fcntl.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/registry/registry.hpp"
#include "cep/rpc/auth.hpp"
#include "cep/trainer/trainer_service.hpp"
#include "cep/v1/registry.grpc.pb.h"
#include "cep/v1/trainer.grpc.pb.h"
#include "support/cli_run.hpp"
#include "support/test_data.hpp"
#include "trainer/trainer_service_support.hpp"

namespace cep {
namespace {

using namespace service_test;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// --- The server as a child process ------------------------------------------------------------

/// `cep-trainer --registry DB serve --listen 127.0.0.1:0 [extra...]` in a child process; learns
/// the port from its stdout line "cep-trainer: listening on 127.0.0.1:PORT" and keeps draining stdout.
class ServerProcess {
 public:
  ServerProcess(const fs::path& db, const fs::path& log, const std::vector<std::string>& extra = {}) : log_(log) {
    const std::string bin = std::string(CEP_BIN_DIR) + "/cep-trainer";
    // --registry is an option of cep-trainer itself, so it comes before the subcommand.
    std::vector<std::string> args = {bin, "--registry", db.string(), "serve", "--listen", "127.0.0.1:0"};
    args.insert(args.end(), extra.begin(), extra.end());
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    int fds[2];
    if (::pipe(fds) != 0) throw std::runtime_error("pipe failed");
    const int err_fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    pid_ = ::fork();
    if (pid_ == 0) {  // child: only async-signal-safe calls until exec
      ::dup2(fds[1], STDOUT_FILENO);
      if (err_fd >= 0) ::dup2(err_fd, STDERR_FILENO);
      ::close(fds[0]);
      ::close(fds[1]);
      ::execv(bin.c_str(), argv.data());
      ::_exit(127);
    }
    ::close(fds[1]);
    if (err_fd >= 0) ::close(err_fd);
    out_fd_ = fds[0];
    readPort();
    drain_ = std::thread([this] {
      char buf[4096];
      for (;;) {
        const ssize_t n = ::read(out_fd_, buf, sizeof buf);
        if (n <= 0) break;
        const std::lock_guard lock(mu_);
        out_.append(buf, static_cast<std::size_t>(n));
      }
    });
  }
  ~ServerProcess() {
    if (pid_ > 0) stop(SIGKILL);
    if (drain_.joinable()) drain_.join();
    if (out_fd_ >= 0) ::close(out_fd_);
  }
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  int port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }

  /// Sends `signal`, waits up to 15 s (then SIGKILL); returns the wait status.
  int stop(int signal = SIGTERM) {
    if (pid_ <= 0) return status_;
    ::kill(pid_, signal);
    const auto deadline = Clock::now() + 15s;
    for (;;) {
      const pid_t r = ::waitpid(pid_, &status_, WNOHANG);
      if (r == pid_) break;
      if (Clock::now() > deadline) {
        ADD_FAILURE() << "cep-trainer did not exit within 15 s of signal " << signal << "; killing it";
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, &status_, 0);
        break;
      }
      std::this_thread::sleep_for(10ms);
    }
    pid_ = -1;
    if (drain_.joinable()) drain_.join();
    return status_;
  }

  std::string logs() const {
    std::ifstream in(log_);
    std::ostringstream s;
    s << in.rdbuf();
    const std::lock_guard lock(mu_);
    return "stdout:\n" + out_ + "\nstderr:\n" + s.str();
  }

 private:
  void readPort() {
    const std::string marker = "cep-trainer: listening on ";
    const auto deadline = Clock::now() + 20s;
    while (Clock::now() < deadline) {
      pollfd p{out_fd_, POLLIN, 0};
      if (::poll(&p, 1, 100) > 0) {
        char buf[1024];
        const ssize_t n = ::read(out_fd_, buf, sizeof buf);
        if (n <= 0) break;  // the child closed stdout: it exited
        out_.append(buf, static_cast<std::size_t>(n));
        const auto at = out_.find(marker);
        const auto eol = at == std::string::npos ? std::string::npos : out_.find('\n', at);
        if (eol != std::string::npos) {
          const std::string address = out_.substr(at + marker.size(), eol - at - marker.size());
          port_ = std::stoi(address.substr(address.rfind(':') + 1));
          return;
        }
      }
    }
    stop(SIGKILL);
    ::close(out_fd_);
    out_fd_ = -1;
    throw std::runtime_error("cep-trainer serve did not report its port within 20 s\n" + logs());
  }

  fs::path log_;
  pid_t pid_ = -1;
  int status_ = -1;
  int out_fd_ = -1;
  int port_ = 0;
  mutable std::mutex mu_;
  std::string out_;
  std::thread drain_;
};

class TrainerServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("cep_trainer_service_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    server_.reset();
    if (!HasFailure() && std::getenv("CEP_KEEP_TEST_DIR") == nullptr) fs::remove_all(dir_);
  }

  Client& startServer() {
    server_.reset();
    server_ = std::make_unique<ServerProcess>(dir_ / "cep.db", dir_ / "server.log");
    client_ = std::make_unique<Client>(server_->address());
    EXPECT_TRUE(client_->channel->WaitForConnected(std::chrono::system_clock::now() + 10s)) << server_->logs();
    return *client_;
  }

  fs::path dir_;
  std::unique_ptr<ServerProcess> server_;
  std::unique_ptr<Client> client_;
};

// --- Tests against the real binary ------------------------------------------------------------------

TEST_F(TrainerServiceTest, UploadStoresValidRecordingsAndRecognisesDuplicates) {
  Client& c = startServer();
  const auto set = trainingSet();
  const auto& [name, csv] = set.front();
  pb::UploadRecordingResponse first;
  ASSERT_TRUE(upload(*c.trainer, name, csv, &first, {.chunk = 1000, .split = "train"}).ok());
  EXPECT_FALSE(first.duplicate());
  EXPECT_GT(first.recording().id(), 0);
  EXPECT_EQ(first.recording().name(), name);
  EXPECT_EQ(first.recording().kind(), "free_air");
  EXPECT_EQ(first.recording().task(), "pick");
  EXPECT_EQ(first.recording().split(), "train");
  EXPECT_EQ(first.recording().samples(), 1500U);
  EXPECT_DOUBLE_EQ(first.recording().sample_rate_hz(), 500.0);
  EXPECT_EQ(first.recording().bytes(), csv.size());
  EXPECT_EQ(first.recording().sha256().size(), 64U);
  EXPECT_GT(first.recording().channels().columns_size(), 0);
  EXPECT_GT(first.recording().imported_at_unix_ms(), 1'600'000'000'000);

  // The same bytes again (in other chunks): recognised, nothing new stored.
  pb::UploadRecordingResponse again;
  ASSERT_TRUE(upload(*c.trainer, name, csv, &again, {.chunk = 777, .split = "train"}).ok());
  EXPECT_TRUE(again.duplicate());
  EXPECT_EQ(again.recording().id(), first.recording().id());
  ASSERT_EQ(listRecordings(*c.trainer).size(), 1U);
}

TEST_F(TrainerServiceTest, UploadRejectsBadInputWithItsReasonAndStoresNothing) {
  Client& c = startServer();
  pb::UploadRecordingResponse response;

  // Time goes backwards on line 4: the reader's reason comes back, nothing is stored.
  const std::string malformed = "t,tau1\n0.0,1\n0.1,2\n0.05,3\n";
  const grpc::Status bad = upload(*c.trainer, "malformed", malformed, &response, {.chunk = 5});
  EXPECT_EQ(bad.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(bad.error_message().find("malformed:4"), std::string::npos) << bad.error_message();
  EXPECT_EQ(bad.error_message().rfind("cep: ", 0), 0U) << bad.error_message();

  const grpc::Status no_header = upload(*c.trainer, "x", "t\n0\n", &response, {.header = false});
  EXPECT_EQ(no_header.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << no_header.error_message();
  EXPECT_NE(no_header.error_message().find("header"), std::string::npos) << no_header.error_message();

  const grpc::Status nothing = upload(*c.trainer, "x", "", &response, {.header = false});
  EXPECT_EQ(nothing.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << nothing.error_message();

  const grpc::Status header_only = upload(*c.trainer, "x", "", &response);
  EXPECT_EQ(header_only.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << header_only.error_message();

  const grpc::Status no_name = upload(*c.trainer, "", "t\n0\n0.1\n", &response);
  EXPECT_EQ(no_name.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << no_name.error_message();

  const auto csv = trainingSet().front().second;
  const grpc::Status truncated =
      upload(*c.trainer, "short", csv.substr(0, csv.size() / 2), &response, {.total_bytes = csv.size()});
  EXPECT_EQ(truncated.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << truncated.error_message();

  const grpc::Status bad_split = upload(*c.trainer, "split", csv, &response, {.split = "validation"});
  EXPECT_EQ(bad_split.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad_split.error_message();

  EXPECT_TRUE(listRecordings(*c.trainer).empty());
}

TEST_F(TrainerServiceTest, TrainsWatchesActivatesAndRollsBackEndToEnd) {
  Client& c = startServer();
  ASSERT_NO_FATAL_FAILURE(uploadTrainingSet(*c.trainer));
  ASSERT_EQ(listRecordings(*c.trainer).size(), 9U);

  // Job 1: watched to completion (many progress messages), publishes version 1 as staged.
  const std::int64_t v1 = trainAndWatch(*c.trainer, kMediumSpec, 5);
  ASSERT_EQ(v1, 1) << server_->logs();
  auto models = listModels(*c.registry);
  ASSERT_EQ(models.size(), 1U);
  EXPECT_EQ(models[0].version(), 1);
  EXPECT_EQ(models[0].status(), pb::MODEL_STATUS_STAGED);
  EXPECT_EQ(models[0].method(), pb::DETECTION_METHOD_TBM);
  EXPECT_EQ(models[0].training_recordings_size(), 9);
  EXPECT_GT(models[0].job_id(), 0);
  EXPECT_EQ(models[0].parent_version(), 0);

  {  // GetModel with artifact and report.
    grpc::ClientContext context;
    setDeadline(context, 10s);
    pb::GetModelRequest request;
    request.set_version(1);
    request.set_include_artifact(true);
    request.set_include_report(true);
    pb::GetModelResponse response;
    ASSERT_TRUE(c.registry->GetModel(&context, request, &response).ok());
    EXPECT_EQ(response.artifact().size(), response.model().artifact_bytes());
    EXPECT_NE(response.report_html().find("<html"), std::string::npos);
  }

  // A subscriber like a classifier server: kept open for the rest of the test.
  grpc::ClientContext watch_context;
  setDeadline(watch_context, 45s);
  pb::WatchActiveModelRequest watch_request;
  watch_request.set_include_artifact(true);
  auto active_stream = c.registry->WatchActiveModel(&watch_context, watch_request);
  pb::ActiveModelUpdate update;
  ASSERT_TRUE(active_stream->Read(&update));
  EXPECT_FALSE(update.has_active()) << "nothing is active before the first activation";

  pb::ActivateModelResponse activated;
  ASSERT_TRUE(activate(*c.registry, 1, &activated).ok());
  EXPECT_EQ(activated.model().status(), pb::MODEL_STATUS_ACTIVE);
  EXPECT_EQ(activated.previous_version(), 0);
  ASSERT_TRUE(active_stream->Read(&update));
  ASSERT_TRUE(update.has_active());
  EXPECT_EQ(update.model().version(), 1);
  EXPECT_EQ(update.artifact().size(), update.model().artifact_bytes());

  {  // A new subscriber gets the active model at once.
    grpc::ClientContext context;
    setDeadline(context, 10s);
    auto stream = c.registry->WatchActiveModel(&context, {});
    pb::ActiveModelUpdate now;
    ASSERT_TRUE(stream->Read(&now));
    EXPECT_EQ(now.model().version(), 1);
    EXPECT_TRUE(now.artifact().empty());
    context.TryCancel();
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
  }

  // Version 2: published staged with parent 1; the stream reports it only once activated.
  const std::int64_t v2 = trainAndWatch(*c.trainer, kFastSpec);
  ASSERT_EQ(v2, 2);
  models = listModels(*c.registry);
  ASSERT_EQ(models.size(), 2U);
  EXPECT_EQ(models[1].status(), pb::MODEL_STATUS_STAGED);
  EXPECT_EQ(models[1].parent_version(), 1);
  ASSERT_TRUE(activate(*c.registry, 2, &activated).ok());
  EXPECT_EQ(activated.previous_version(), 1);
  ASSERT_TRUE(active_stream->Read(&update));
  EXPECT_EQ(update.model().version(), 2);

  {  // Rollback: 1 again, and the open stream says so.
    grpc::ClientContext context;
    setDeadline(context, 10s);
    pb::RollbackRequest request;
    request.set_reason("test rollback");
    pb::RollbackResponse response;
    const grpc::Status s = c.registry->Rollback(&context, request, &response);
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(response.model().version(), 1);
    EXPECT_EQ(response.previous_version(), 2);
  }
  ASSERT_TRUE(active_stream->Read(&update));
  EXPECT_EQ(update.model().version(), 1);
  models = listModels(*c.registry);
  EXPECT_EQ(models[0].status(), pb::MODEL_STATUS_ACTIVE);
  EXPECT_EQ(models[1].status(), pb::MODEL_STATUS_RETIRED);

  watch_context.TryCancel();
  EXPECT_EQ(active_stream->Finish().error_code(), grpc::StatusCode::CANCELLED);

  // Error codes at the edge.
  {
    grpc::ClientContext context;
    setDeadline(context, 10s);
    pb::GetModelRequest request;
    request.set_version(99);
    pb::GetModelResponse response;
    EXPECT_EQ(c.registry->GetModel(&context, request, &response).error_code(), grpc::StatusCode::NOT_FOUND);
  }
  EXPECT_EQ(activate(*c.registry, 1, &activated).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(activate(*c.registry, 42, &activated).error_code(), grpc::StatusCode::NOT_FOUND);
  pb::CancelJobResponse cancelled;
  EXPECT_EQ(cancelJob(*c.trainer, 1, &cancelled).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(cancelJob(*c.trainer, 999, &cancelled).error_code(), grpc::StatusCode::NOT_FOUND);
  std::vector<pb::JobProgress> none;
  EXPECT_EQ(watchJob(*c.trainer, 999, &none, 5s).error_code(), grpc::StatusCode::NOT_FOUND);
  std::int64_t job = 0;
  const grpc::Status bad_spec = startTraining(*c.trainer, R"({"folds": 1})", &job);
  EXPECT_EQ(bad_spec.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(bad_spec.error_message().find("folds"), std::string::npos) << bad_spec.error_message();
  EXPECT_EQ(startTraining(*c.trainer, "{not json", &job).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(listJobs(*c.trainer).size(), 2U) << "rejected specs create no job";

  // Graceful shutdown on SIGTERM, exit code 0.
  const int wait_status = server_->stop(SIGTERM);
  EXPECT_TRUE(WIFEXITED(wait_status) && WEXITSTATUS(wait_status) == 0) << server_->logs();
}

TEST_F(TrainerServiceTest, CancelsQueuedAndRunningJobsAndPublishesNothing) {
  Client& c = startServer();
  ASSERT_NO_FATAL_FAILURE(uploadTrainingSet(*c.trainer));
  std::int64_t slow = 0, queued = 0;
  ASSERT_TRUE(startTraining(*c.trainer, kSlowSpec, &slow).ok());
  ASSERT_TRUE(startTraining(*c.trainer, kFastSpec, &queued).ok());
  // In the cross-validation (labelling is the first ~4 % of the progress).
  ASSERT_EQ(waitUntilRunning(*c.trainer, slow, 0.05), pb::JOB_STATE_RUNNING) << server_->logs();

  // The queued job ends at once.
  pb::CancelJobResponse response;
  ASSERT_TRUE(cancelJob(*c.trainer, queued, &response).ok());
  EXPECT_EQ(response.job().state(), pb::JOB_STATE_CANCELLED);
  EXPECT_NE(response.job().error().find("test"), std::string::npos) << response.job().error();

  // The running one stops at its next checkpoint.
  ASSERT_TRUE(cancelJob(*c.trainer, slow, &response).ok());
  std::vector<pb::JobProgress> messages;
  ASSERT_TRUE(watchJob(*c.trainer, slow, &messages, 30s).ok());
  ASSERT_FALSE(messages.empty());
  EXPECT_EQ(messages.back().job().state(), pb::JOB_STATE_CANCELLED) << messages.back().job().error();
  // Who cancelled the running job, and why (no token file: the caller is named by its address).
  const std::string& error = messages.back().job().error();
  EXPECT_EQ(error.rfind("cancelled by peer:", 0), 0U) << error;
  EXPECT_EQ(error.substr(error.size() - 6), ": test") << error;
  EXPECT_EQ(messages.back().job().model_version(), 0);
  EXPECT_TRUE(listModels(*c.registry).empty());

  // The worker is free again: a new job runs and publishes version 1.
  EXPECT_EQ(trainAndWatch(*c.trainer, kFastSpec), 1);
}

TEST_F(TrainerServiceTest, RestartKeepsTheRegistryAndInterruptsTheKilledJob) {
  std::int64_t slow = 0;
  std::size_t recordings = 0;
  {
    Client& c = startServer();
    ASSERT_NO_FATAL_FAILURE(uploadTrainingSet(*c.trainer));
    recordings = listRecordings(*c.trainer).size();
    ASSERT_EQ(trainAndWatch(*c.trainer, kFastSpec), 1);
    pb::ActivateModelResponse activated;
    ASSERT_TRUE(activate(*c.registry, 1, &activated).ok());
    ASSERT_TRUE(startTraining(*c.trainer, kSlowSpec, &slow).ok());
    ASSERT_EQ(waitUntilRunning(*c.trainer, slow, 0.05), pb::JOB_STATE_RUNNING);
    server_->stop(SIGKILL);  // no chance to clean up
  }
  Client& c = startServer();
  EXPECT_EQ(listRecordings(*c.trainer).size(), recordings);
  const auto jobs = listJobs(*c.trainer);
  ASSERT_EQ(jobs.size(), 2U);
  EXPECT_EQ(jobs[0].state(), pb::JOB_STATE_SUCCEEDED);
  EXPECT_EQ(jobs[1].id(), slow);
  EXPECT_EQ(jobs[1].state(), pb::JOB_STATE_INTERRUPTED);
  EXPECT_NE(jobs[1].error().find("trainer restarted"), std::string::npos) << jobs[1].error();
  const auto models = listModels(*c.registry);
  ASSERT_EQ(models.size(), 1U) << "the killed job published nothing";
  EXPECT_EQ(models[0].status(), pb::MODEL_STATUS_ACTIVE);

  grpc::ClientContext context;
  setDeadline(context, 10s);
  auto stream = c.registry->WatchActiveModel(&context, {});
  pb::ActiveModelUpdate update;
  ASSERT_TRUE(stream->Read(&update));
  EXPECT_EQ(update.model().version(), 1);
  context.TryCancel();
  stream->Finish();
}

TEST_F(TrainerServiceTest, SigtermInterruptsTheRunningJobAndExitsPromptly) {
  Client& c = startServer();
  ASSERT_NO_FATAL_FAILURE(uploadTrainingSet(*c.trainer));
  std::int64_t slow = 0, queued = 0;
  ASSERT_TRUE(startTraining(*c.trainer, kSlowSpec, &slow).ok());
  ASSERT_TRUE(startTraining(*c.trainer, kFastSpec, &queued).ok());
  ASSERT_EQ(waitUntilRunning(*c.trainer, slow, 0.05), pb::JOB_STATE_RUNNING);

  // A subscriber's stream is open while the server stops: it must not hold the shutdown up.
  grpc::ClientContext context;
  setDeadline(context, 20s);
  auto stream = c.registry->WatchActiveModel(&context, {});
  pb::ActiveModelUpdate update;
  ASSERT_TRUE(stream->Read(&update));

  const auto t0 = Clock::now();
  const int wait_status = server_->stop(SIGTERM);
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_TRUE(WIFEXITED(wait_status) && WEXITSTATUS(wait_status) == 0) << server_->logs();
  EXPECT_LT(seconds, 5.0);
  EXPECT_FALSE(stream->Read(&update));
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::UNAVAILABLE);

  registry::Registry reg(dir_ / "cep.db");
  // trainer.proto: a job the trainer's shutdown ends is interrupted, and its error says so.
  EXPECT_EQ(reg.job(slow)->state, registry::JobState::kInterrupted);
  EXPECT_EQ(reg.job(slow)->error, "interrupted: the trainer shut down");
  EXPECT_EQ(reg.job(queued)->state, registry::JobState::kInterrupted);
  EXPECT_EQ(reg.job(queued)->error, "interrupted: the trainer shut down before the job started");
  EXPECT_TRUE(reg.listModels().empty());
  EXPECT_EQ(reg.checkIntegrity(), "");
}

// --- In-process server: limits and shutdown ----------------------------------------------------

TEST_F(TrainerServiceTest, InProcessServerRejectsOversizedUploads) {
  trainer::TrainerServer server({.listen = "127.0.0.1:0", .registry = dir_ / "cep.db", .max_upload_bytes = 1000});
  server.start();
  ASSERT_GT(server.port(), 0);
  EXPECT_EQ(server.address(), "127.0.0.1:" + std::to_string(server.port()));
  Client c(server.address());
  const std::string csv = trainingSet().front().second;
  pb::UploadRecordingResponse response;
  const grpc::Status announced = upload(*c.trainer, "big", csv, &response, {.total_bytes = csv.size()});
  EXPECT_EQ(announced.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << announced.error_message();
  const grpc::Status streamed = upload(*c.trainer, "big", csv, &response, {.chunk = 300});
  EXPECT_EQ(streamed.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << streamed.error_message();
  EXPECT_TRUE(listRecordings(*c.trainer).empty());
  server.shutdown();
  registry::Registry reg(dir_ / "cep.db");
  EXPECT_TRUE(reg.listRecordings().empty());
}

TEST_F(TrainerServiceTest, StartFailsClearlyWhenThePortIsTaken) {
  trainer::TrainerServer first({.listen = "127.0.0.1:0", .registry = dir_ / "a.db"});
  first.start();
  trainer::TrainerServer second({.listen = first.address(), .registry = dir_ / "b.db"});
  EXPECT_THROW(second.start(), Error);
  second.wait();  // returns: it never served
  EXPECT_THROW(trainer::TrainerServer({.listen = "", .registry = dir_ / "c.db"}), InvalidArgument);
}

TEST_F(TrainerServiceTest, ShutdownEndsOpenStreamsPromptly) {
  auto server = std::make_unique<trainer::TrainerServer>(
      trainer::TrainerServer::Options{.listen = "127.0.0.1:0", .registry = dir_ / "cep.db"});
  server->start();
  Client c(server->address());
  grpc::ClientContext context;
  setDeadline(context, 20s);
  auto stream = c.registry->WatchActiveModel(&context, {});
  pb::ActiveModelUpdate update;
  ASSERT_TRUE(stream->Read(&update));
  EXPECT_FALSE(update.has_active());

  const auto t0 = Clock::now();
  std::thread stopper([&] { server->shutdown(); });
  EXPECT_FALSE(stream->Read(&update));
  const grpc::Status s = stream->Finish();
  stopper.join();
  server->wait();
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
  EXPECT_LT(seconds, 3.0);
  server->shutdown();  // idempotent
}

// --- Tokens (issue #16 §6) ----------------------------------------------------------------------

/// ActivateModel with the bearer token `token` ("" = none), claiming to be "root".
grpc::Status activateWithToken(Client& c, std::int64_t version, const std::string& token) {
  grpc::ClientContext context;
  setDeadline(context, 10s);
  if (!token.empty()) rpc::addBearerToken(context, token);
  pb::ActivateModelRequest request;
  request.set_version(version);
  request.set_actor("root");
  pb::ActivateModelResponse response;
  return c.registry->ActivateModel(&context, request, &response);
}

TEST_F(TrainerServiceTest, ServeWithTheDefaultTokenFileCreatesItOnceAndRequiresIt) {
  {
    registry::Registry reg(dir_ / "cep.db");
    registry::NewModel m;
    m.method = "tbm";
    m.params_json = m.metrics_json = "{}";
    m.channels = "tau1";
    m.artifact = "a";
    reg.publishModel(m);
    reg.publishModel(m);
  }
  const fs::path token_file = dir_ / "cep.token";  // next to the registry
  auto server = std::make_unique<ServerProcess>(dir_ / "cep.db", dir_ / "server.log",
                                                std::vector<std::string>{"--token-file", "default"});
  EXPECT_NE(server->logs().find("cep-trainer: created the token file " + token_file.string()), std::string::npos)
      << server->logs();
  struct stat st {};
  ASSERT_EQ(::stat(token_file.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600U);
  const std::string token = rpc::readClientToken(token_file, "operator");

  Client c(server->address());
  EXPECT_EQ(activateWithToken(c, 1, "").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(activateWithToken(c, 1, "operator-but-wrong-0000").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  ASSERT_TRUE(activateWithToken(c, 1, token).ok()) << server->logs();
  EXPECT_EQ(registry::Registry(dir_ / "cep.db").auditLog().back().actor, "token:operator");

  // A second start uses the file as it is.
  server.reset();
  server = std::make_unique<ServerProcess>(dir_ / "cep.db", dir_ / "server2.log",
                                           std::vector<std::string>{"--token-file", "default"});
  EXPECT_EQ(server->logs().find("created the token file"), std::string::npos) << server->logs();
  EXPECT_EQ(rpc::readClientToken(token_file), token);
  Client again(server->address());
  ASSERT_TRUE(activateWithToken(again, 2, token).ok()) << server->logs();
  server->stop();
}

TEST_F(TrainerServiceTest, ServeRefusesATokenFileOthersMayRead) {
  const fs::path token_file = dir_ / "open.token";
  std::ofstream(token_file) << "operator 0123456789abcdef0123\n";
  ::chmod(token_file.c_str(), 0644);
  // `timeout` ends a server that wrongly starts, so the test cannot hang.
  const test::CliRun run =
      test::runCli("timeout", "30 " + std::string(CEP_BIN_DIR) + "/cep-trainer --registry " + (dir_ / "cep.db").string() +
                                  " serve --listen 127.0.0.1:0 --token-file " + token_file.string(),
                   dir_);
  EXPECT_EQ(run.exit_code, 1) << run.out << run.err;
  EXPECT_NE(run.err.find(token_file.string()), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("has mode 0644"), std::string::npos) << run.err;
  EXPECT_EQ(run.out.find("listening on"), std::string::npos) << run.out;
}

}  // namespace
}  // namespace cep
