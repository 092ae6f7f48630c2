// Error paths of the Trainer and Registry services, against an in-process TrainerServer on 127.0.0.1 with a real SQLite file, through the
// generated stubs: every status code each RPC can answer with, names and request ids, late
// callers (a fault hook holds the server inside the transaction until the client's deadline
// has passed), the quality gate, and what a listing reads from the file.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <ostream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/registry/registry.hpp"
#include "cep/trainer/trainer_service.hpp"
#include "registry/counting_vfs.hpp"
#include "support/test_data.hpp"
#include "trainer/trainer_service_support.hpp"

namespace cep {
namespace {

using namespace service_test;
namespace fs = std::filesystem;
using grpc::StatusCode;

/// The registry fault hook of the server under test. Armed at a point, it either throws what
/// `inject` throws, or holds the calling server thread there (inside the write transaction,
/// the registry's mutex held) until release(), then waits 100 ms more so that the server's
/// clock, too, is past the client's deadline.
class HeldPoint {
 public:
  void arm(const std::string& point, std::function<void()> inject = {}) {
    const std::lock_guard lock(mu_);
    armed_ = point;
    inject_ = std::move(inject);
    entered_ = released_ = left_ = false;
  }
  void operator()(std::string_view point) {
    std::unique_lock lock(mu_);
    if (armed_.empty() || point != armed_) return;
    armed_.clear();
    if (inject_) {
      const auto inject = std::move(inject_);
      lock.unlock();
      inject();
      return;
    }
    entered_ = true;
    cv_.notify_all();
    cv_.wait_for(lock, 10s, [&] { return released_; });
    lock.unlock();
    std::this_thread::sleep_for(100ms);
    lock.lock();
    left_ = true;
    cv_.notify_all();
  }
  bool entered() {
    std::unique_lock lock(mu_);
    return cv_.wait_for(lock, 5s, [&] { return entered_; });
  }
  /// Lets the held thread go on; true once it left the hook.
  bool release() {
    std::unique_lock lock(mu_);
    released_ = true;
    cv_.notify_all();
    return cv_.wait_for(lock, 10s, [&] { return left_; });
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  std::string armed_;
  std::function<void()> inject_;
  bool entered_ = false, released_ = false, left_ = false;
};

registry::NewModel fakeModel(const std::string& artifact = "artifact-bytes") {
  registry::NewModel m;
  m.method = "tbm";
  m.params_json = "{}";
  m.channels = "tau1";
  m.metrics_json = "{}";
  m.artifact = artifact;
  return m;
}

/// Runs `sql` on `path` through its own sqlite3 connection; returns the result code.
int rawSql(const fs::path& path, const std::string& sql) {
  sqlite3* db = nullptr;
  if (sqlite3_open(path.c_str(), &db) != SQLITE_OK) return SQLITE_CANTOPEN;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr);
  sqlite3_close(db);
  return rc;
}

/// One upload made of the given chunks, as a client might send them.
grpc::Status uploadChunks(pb::Trainer::Stub& stub, const std::vector<pb::UploadRecordingChunk>& chunks) {
  grpc::ClientContext context;
  setDeadline(context, 10s);
  pb::UploadRecordingResponse response;
  auto writer = stub.UploadRecording(&context, &response);
  for (const auto& c : chunks) {
    if (!writer->Write(c)) break;
  }
  writer->WritesDone();
  return writer->Finish();
}

pb::UploadRecordingChunk headerChunk(const std::string& name, const std::string& split = "") {
  pb::UploadRecordingChunk c;
  c.mutable_header()->set_name(name);
  c.mutable_header()->set_split(split);
  return c;
}

pb::UploadRecordingChunk dataChunk(const std::string& bytes) {
  pb::UploadRecordingChunk c;
  c.set_data(bytes);
  return c;
}

grpc::Status startTrainingWith(pb::Trainer::Stub& stub, const std::string& spec, const std::string& request_id,
                               pb::StartTrainingResponse* response, std::chrono::milliseconds deadline = 10s) {
  grpc::ClientContext context;
  setDeadline(context, deadline);
  pb::StartTrainingRequest request;
  request.set_spec_json(spec);
  request.set_request_id(request_id);
  return stub.StartTraining(&context, request, response);
}

grpc::Status activateWith(pb::Registry::Stub& stub, std::int64_t version, bool force,
                          pb::ActivateModelResponse* response, std::chrono::milliseconds deadline = 10s) {
  grpc::ClientContext context;
  setDeadline(context, deadline);
  pb::ActivateModelRequest request;
  request.set_version(version);
  request.set_actor("ops:test");
  request.set_reason("test");
  request.set_force(force);
  return stub.ActivateModel(&context, request, response);
}

grpc::Status rollbackWith(pb::Registry::Stub& stub, std::chrono::milliseconds deadline = 10s) {
  grpc::ClientContext context;
  setDeadline(context, deadline);
  pb::RollbackRequest request;
  request.set_reason("test");
  pb::RollbackResponse response;
  return stub.Rollback(&context, request, &response);
}

grpc::Status cancelWith(pb::Trainer::Stub& stub, std::int64_t job, const std::string& actor, const std::string& reason,
                        pb::CancelJobResponse* response, std::chrono::milliseconds deadline = 10s) {
  grpc::ClientContext context;
  setDeadline(context, deadline);
  pb::CancelJobRequest request;
  request.set_job_id(job);
  request.set_actor(actor);
  request.set_reason(reason);
  return stub.CancelJob(&context, request, response);
}

grpc::Status getModel(pb::Registry::Stub& stub, std::int64_t version, bool artifact) {
  grpc::ClientContext context;
  setDeadline(context, 10s);
  pb::GetModelRequest request;
  request.set_version(version);
  request.set_include_artifact(artifact);
  pb::GetModelResponse response;
  return stub.GetModel(&context, request, &response);
}

/// The first status of WatchActiveModel (with artifacts): OK if an update came.
grpc::Status watchActiveOnce(pb::Registry::Stub& stub) {
  grpc::ClientContext context;
  setDeadline(context, 10s);
  pb::WatchActiveModelRequest request;
  request.set_include_artifact(true);
  auto stream = stub.WatchActiveModel(&context, request);
  pb::ActiveModelUpdate update;
  if (stream->Read(&update)) {
    context.TryCancel();
    stream->Finish();
    return grpc::Status::OK;
  }
  return stream->Finish();
}

/// The message is short and holds printable ASCII only (untrusted bytes are escaped).
void expectCleanMessage(const grpc::Status& s, std::size_t max_size = 600) {
  const std::string& m = s.error_message();
  EXPECT_LE(m.size(), max_size) << m;
  for (const char c : m) {
    ASSERT_TRUE(c >= 0x20 && c < 0x7f) << "raw byte " << static_cast<int>(static_cast<unsigned char>(c))
                                       << " in the message: " << m;
  }
}

class TrainerServiceErrors : public ::testing::Test {
 protected:
  void SetUp() override {
    // A parameterised test's name is "Name/Param": one directory level, not two, so that
    // TearDown's remove_all leaves nothing behind.
    std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::replace(test.begin(), test.end(), '/', '_');
    dir_ = fs::temp_directory_path() / ("cep_trainer_service_errors_" + std::to_string(::getpid()) + "_" + test);
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    stop();
    if (!HasFailure()) fs::remove_all(dir_);
  }

  Client& start(const std::function<void(trainer::TrainerServer::Options&)>& tweak = {}) {
    trainer::TrainerServer::Options o{.listen = "127.0.0.1:0", .registry = db()};
    o.poll_ms = 20;
    o.registry_options.fault_hook = [held = held_](std::string_view point) { (*held)(point); };
    if (tweak) tweak(o);
    server_ = std::make_unique<trainer::TrainerServer>(o);
    server_->start();
    client_ = std::make_unique<Client>(server_->address());
    EXPECT_TRUE(client_->channel->WaitForConnected(std::chrono::system_clock::now() + 10s));
    return *client_;
  }
  void stop() {
    client_.reset();
    server_.reset();
  }

  fs::path db() const { return dir_ / "cep.db"; }

  /// Everything the registry file holds, as text, through a connection of the test's own.
  std::string state() const {
    registry::Registry r(db());
    std::ostringstream o;
    for (const auto& rec : r.listRecordings())
      o << "recording " << rec.id << ' ' << rec.name << ' ' << rec.sha256 << '\n';
    for (const auto& j : r.listJobs()) {
      o << "job " << j.id << ' ' << toString(j.state) << " '" << j.error << "' log '" << r.jobLog(j.id) << "'\n";
    }
    for (const auto& m : r.listModels()) o << "model " << m.version << ' ' << toString(m.status) << '\n';
    for (const auto& a : r.auditLog()) o << "audit " << a.id << ' ' << a.action << ' ' << a.to_version << '\n';
    return o.str();
  }

  fs::path dir_;
  std::shared_ptr<HeldPoint> held_ = std::make_shared<HeldPoint>();
  std::unique_ptr<trainer::TrainerServer> server_;
  std::unique_ptr<Client> client_;
};

// --- Names, excerpts ------------------------------------------------------------------------------

TEST_F(TrainerServiceErrors, UploadRefusesNamesThatBreakTheNameRule) {
  Client& c = start();
  const std::string csv = trainingSet().front().second;
  for (const std::string& name : {std::string("../../etc/evil"), std::string("line\nbreak"),
                                  std::string("nul\0byte", 8), std::string(10000, 'n'), std::string(".hidden")}) {
    pb::UploadRecordingResponse response;
    const grpc::Status s = upload(*c.trainer, name, csv, &response);
    EXPECT_EQ(s.error_code(), StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_NE(s.error_message().find("recording name"), std::string::npos) << s.error_message();
    expectCleanMessage(s);
  }
  EXPECT_TRUE(listRecordings(*c.trainer).empty());
}

TEST_F(TrainerServiceErrors, ANameReusedForOtherContentIsAlreadyExists) {
  Client& c = start();
  const auto set = trainingSet();
  pb::UploadRecordingResponse response;
  ASSERT_TRUE(upload(*c.trainer, "run_1", set[0].second, &response).ok());
  const grpc::Status s = upload(*c.trainer, "run_1", set[1].second, &response);
  EXPECT_EQ(s.error_code(), StatusCode::ALREADY_EXISTS) << s.error_message();
  EXPECT_NE(s.error_message().find("run_1"), std::string::npos) << s.error_message();
  EXPECT_EQ(listRecordings(*c.trainer).size(), 1U);
}

TEST_F(TrainerServiceErrors, ABinaryUploadIsRefusedWithAShortEscapedExcerpt) {
  Client& c = start();
  std::mt19937 random(7);
  for (const bool with_hash : {false, true}) {  // a first line read as the header, or as metadata
    std::string bytes = with_hash ? "#" : "";
    for (int i = 0; i < 4000; ++i) bytes += static_cast<char>(random() % 256);
    pb::UploadRecordingResponse response;
    const grpc::Status s = upload(*c.trainer, "binary", bytes, &response);
    EXPECT_EQ(s.error_code(), StatusCode::INVALID_ARGUMENT) << s.error_message();
    expectCleanMessage(s);
    EXPECT_NE(s.error_message().find("\\x"), std::string::npos) << "bytes are quoted escaped: " << s.error_message();
  }
  EXPECT_TRUE(listRecordings(*c.trainer).empty());
}

// --- Listings -------------------------------------------------------------------------------------

TEST_F(TrainerServiceErrors, ListingsReadNoRecordingContentOrArtifacts) {
  test::CountingVfs vfs;  // every connection the server opens reads through it
  Client& c = start();
  std::size_t stored = 0;
  for (int i = 0; i < 3; ++i) {
    Recording r = test::syntheticRecording(40.0, 500.0, 400 + static_cast<std::uint32_t>(i));  // about 5 MB of CSV
    r.setMeta("kind", "free_air");
    const std::string csv = csvOf(r);
    stored += csv.size();
    pb::UploadRecordingResponse response;
    ASSERT_TRUE(upload(*c.trainer, "long_" + std::to_string(i), csv, &response, {.chunk = 1 << 16}).ok());
  }
  {
    registry::Registry reg(db());
    for (int i = 0; i < 2; ++i) {
      reg.publishModel(fakeModel(std::string(2000000, static_cast<char>('a' + i))));
      stored += 2000000;
    }
  }
  const std::uint64_t before = vfs.bytesRead();
  ASSERT_EQ(listRecordings(*c.trainer).size(), 3U);
  ASSERT_EQ(listModels(*c.registry).size(), 2U);
  listJobs(*c.trainer);
  const std::uint64_t listed = vfs.bytesRead() - before;
  EXPECT_LT(listed, 128U * 1024U) << "the listings read " << listed << " bytes; " << stored
                                  << " bytes of blobs are stored";
  stop();  // the server's connections close before the VFS goes
}

// --- Request ids ------------------------------------------------------------------------------------

TEST_F(TrainerServiceErrors, AnUploadRetriedWithItsRequestIdReturnsTheFirstRecording) {
  Client& c = start();
  const auto set = trainingSet();
  pb::UploadRecordingResponse first, again, other;
  ASSERT_TRUE(upload(*c.trainer, "run_1", set[0].second, &first, {.request_id = "up-1"}).ok());
  EXPECT_FALSE(first.replayed());
  ASSERT_TRUE(upload(*c.trainer, "run_1", set[0].second, &again, {.request_id = "up-1"}).ok());
  EXPECT_TRUE(again.replayed());
  EXPECT_EQ(again.recording().id(), first.recording().id());
  EXPECT_EQ(again.recording().sha256(), first.recording().sha256());
  // The same id with another upload.
  const grpc::Status s = upload(*c.trainer, "run_2", set[1].second, &other, {.request_id = "up-1"});
  EXPECT_EQ(s.error_code(), StatusCode::ALREADY_EXISTS) << s.error_message();
  EXPECT_NE(s.error_message().find("up-1"), std::string::npos) << s.error_message();
  const grpc::Status bad_id = upload(*c.trainer, "run_2", set[1].second, &other, {.request_id = "up 1\n"});
  EXPECT_EQ(bad_id.error_code(), StatusCode::INVALID_ARGUMENT) << bad_id.error_message();
  expectCleanMessage(bad_id);
  EXPECT_EQ(listRecordings(*c.trainer).size(), 1U);
}

TEST_F(TrainerServiceErrors, StartTrainingRetriedWithItsRequestIdCreatesOneJob) {
  Client& c = start();
  uploadTrainingSet(*c.trainer);  // a spec is checked against the registry's recordings
  pb::StartTrainingResponse first, again, other;
  ASSERT_TRUE(startTrainingWith(*c.trainer, kFastSpec, "train-1", &first).ok());
  EXPECT_FALSE(first.replayed());
  // The same request, written differently (the comparison is of the full specification).
  std::string respaced = kFastSpec;
  respaced.insert(1, "  ");
  ASSERT_TRUE(startTrainingWith(*c.trainer, respaced, "train-1", &again).ok());
  EXPECT_TRUE(again.replayed());
  EXPECT_EQ(again.job_id(), first.job_id());
  EXPECT_EQ(again.spec_json(), first.spec_json());
  const grpc::Status s = startTrainingWith(*c.trainer, kMediumSpec, "train-1", &other);
  EXPECT_EQ(s.error_code(), StatusCode::ALREADY_EXISTS) << s.error_message();
  EXPECT_EQ(startTrainingWith(*c.trainer, kFastSpec, "train 1", &other).error_code(), StatusCode::INVALID_ARGUMENT);
  const auto jobs = listJobs(*c.trainer);
  ASSERT_EQ(jobs.size(), 1U);
  EXPECT_EQ(jobs[0].id(), first.job_id());
}

// --- Who cancelled ----------------------------------------------------------------------------------

TEST_F(TrainerServiceErrors, ACancelledJobSaysWhoCancelledIt) {
  Client& c = start();
  std::int64_t a = 0, b = 0;
  {
    registry::Registry reg(db());  // queued by another trainer on the same file
    a = reg.createJob("train", "{}", "elsewhere:1");
    b = reg.createJob("train", "{}", "elsewhere:1");
  }
  pb::CancelJobResponse response;
  // Without a token file the caller is its (unauthenticated) address; the actor a request
  // claims is only a comment (the audit actor is tested with tokens in trainer_services_auth_test.cpp).
  ASSERT_TRUE(cancelWith(*c.trainer, a, "ops:alice", "wrong recordings", &response).ok());
  EXPECT_EQ(response.job().state(), pb::JOB_STATE_CANCELLED);
  const std::string& by_alice = response.job().error();
  EXPECT_EQ(by_alice.rfind("cancelled by peer:ipv4:127.0.0.1:", 0), 0U) << by_alice;
  const std::string comment = ": wrong recordings (request actor: ops:alice)";
  ASSERT_GT(by_alice.size(), comment.size());
  EXPECT_EQ(by_alice.substr(by_alice.size() - comment.size()), comment) << by_alice;
  ASSERT_TRUE(cancelWith(*c.trainer, b, "", "", &response).ok());
  EXPECT_EQ(response.job().error().rfind("cancelled by peer:", 0), 0U) << response.job().error();
  EXPECT_EQ(response.job().error().find("request actor"), std::string::npos) << response.job().error();
  // A client's text is stored escaped and cut short, never raw.
  std::int64_t d = 0;
  {
    registry::Registry reg(db());
    d = reg.createJob("train", "{}", "elsewhere:1");
  }
  ASSERT_TRUE(cancelWith(*c.trainer, d, "ops\nbob", std::string(5000, 'x') + "\x01", &response).ok());
  const std::string error = response.job().error();
  EXPECT_EQ(error.rfind("cancelled by peer:", 0), 0U) << error.substr(0, 80);
  EXPECT_NE(error.find(": xxx"), std::string::npos) << error.substr(0, 80);
  EXPECT_NE(error.find("(request actor: ops\\nbob)"), std::string::npos) << error;
  EXPECT_LT(error.size(), 300U);
  EXPECT_EQ(error.find('\n'), std::string::npos);
  EXPECT_NE(error.find("(5001 bytes)"), std::string::npos) << error;
}

// --- Late callers -----------------------------------------------------------------------------------

struct LateCall {
  std::string rpc;
  std::string point;  ///< the registry fault hook point just before that call's COMMIT
};

void PrintTo(const LateCall& call, std::ostream* out) {
  *out << call.rpc << " at " << call.point;
}

class TrainerServiceLateCall : public TrainerServiceErrors, public ::testing::WithParamInterface<LateCall> {
 protected:
  /// Prepares what the call needs; returns the job a CancelJob cancels.
  std::int64_t prepare() {
    registry::Registry reg(db());
    const std::string& rpc = GetParam().rpc;
    if (rpc == "StartTraining") {  // a spec is checked against the registry's recordings
      for (const auto& [name, csv] : trainingSet()) reg.importRecording(csv, name);
    }
    if (rpc == "ActivateModel" || rpc == "Rollback") {
      reg.publishModel(fakeModel());
      reg.publishModel(fakeModel());
      reg.activateModel(1, "test", "v1");
      if (rpc == "Rollback") reg.activateModel(2, "test", "v2");
    }
    return rpc == "CancelJob" ? reg.createJob("train", "{}", "elsewhere:1") : 0;
  }
  grpc::Status call(Client& c, std::int64_t job, std::chrono::milliseconds deadline) {
    const std::string& rpc = GetParam().rpc;
    if (rpc == "StartTraining") {
      pb::StartTrainingResponse response;
      return startTrainingWith(*c.trainer, kFastSpec, "", &response, deadline);
    }
    if (rpc == "UploadRecording") {
      pb::UploadRecordingResponse response;
      return upload(*c.trainer, "late", trainingSet().front().second, &response, {.deadline = deadline});
    }
    if (rpc == "ActivateModel") {
      pb::ActivateModelResponse response;
      return activateWith(*c.registry, 2, false, &response, deadline);
    }
    if (rpc == "Rollback") return rollbackWith(*c.registry, deadline);
    pb::CancelJobResponse response;
    return cancelWith(*c.trainer, job, "", "late", &response, deadline);
  }
};

TEST_P(TrainerServiceLateCall, ACallWhoseDeadlinePassedBeforeItsCommitChangesNothing) {
  Client& c = start();
  const std::int64_t job = prepare();
  const std::string before = state();
  held_->arm(GetParam().point);
  // The deadline leaves a loaded machine time to reach the held point; the point is held until
  // after the client has given up, so the call is late however long the deadline is.
  const grpc::Status late = call(c, job, 2000ms);
  EXPECT_EQ(late.error_code(), StatusCode::DEADLINE_EXCEEDED) << late.error_message();
  ASSERT_TRUE(held_->entered()) << "the server never reached " << GetParam().point;
  ASSERT_TRUE(held_->release());
  listJobs(*c.trainer);  // waits for the handlers' registry connection: the late call has ended
  EXPECT_EQ(state(), before) << "a change the client gave up on was committed";
  EXPECT_TRUE(listJobs(*c.trainer).size() == (GetParam().rpc == "CancelJob" ? 1U : 0U)) << "nothing was queued";
  // In time, the same call goes through.
  const grpc::Status in_time = call(c, job, 10s);
  EXPECT_TRUE(in_time.ok()) << in_time.error_message();
  EXPECT_NE(state(), before);
}

INSTANTIATE_TEST_SUITE_P(EveryChange, TrainerServiceLateCall,
                         ::testing::Values(LateCall{"StartTraining", "create_job:before_commit"},
                                           LateCall{"UploadRecording", "import:before_commit"},
                                           LateCall{"ActivateModel", "activate:before_commit"},
                                           LateCall{"Rollback", "rollback:before_commit"},
                                           LateCall{"CancelJob", "finish_job:before_commit"}),
                         [](const auto& param_info) { return param_info.param.rpc; });

// --- The quality gate -------------------------------------------------------------------------------

/// Recordings whose control contacts and collisions are the same pushes under two labels: no
/// classifier can tell them apart, so the grouped CV's mean recall stays far below 1.
std::vector<std::pair<std::string, std::string>> indistinguishableSet() {
  std::vector<std::pair<std::string, std::string>> set;
  for (std::uint32_t i = 0; i < 3; ++i) {
    Recording r = test::syntheticRecording(3.0, 500.0, 100 + i);
    r.setMeta("kind", "free_air");
    set.emplace_back("free_air_" + std::to_string(i), csvOf(r));
  }
  for (const auto& [kind, label] : {std::pair{"control_contact", ContactClass::kControlContact},
                                    std::pair{"collision", ContactClass::kCollision}}) {
    for (std::uint32_t i = 0; i < 3; ++i) {
      const std::vector<test::SyntheticContact> pushes = {
          {.start_s = 0.5, .duration_s = 0.8, .amplitude = 6.0, .rise_s = 0.25, .label = label},
          {.start_s = 1.8, .duration_s = 0.8, .amplitude = 8.0, .rise_s = 0.3, .label = label}};
      Recording r = test::syntheticRecording(3.0, 500.0, 200 + i, pushes);
      r.setMeta("kind", kind);
      set.emplace_back(std::string(kind) + "_" + std::to_string(i), csvOf(r));
    }
  }
  return set;
}

TEST_F(TrainerServiceErrors, AModelBelowTheQualityFloorStaysStagedUntilForced) {
  Client& c = start();  // the default floor, 50 % grouped-CV mean recall
  for (const auto& [name, csv] : indistinguishableSet()) {
    pb::UploadRecordingResponse response;
    ASSERT_TRUE(upload(*c.trainer, name, csv, &response).ok()) << name;
  }
  // Auto-activation asked for: a held model must not be activated by it.
  std::string spec = kFastSpec;
  spec.insert(spec.size() - 1, R"(, "auto_activate_margin": 0)");
  ASSERT_EQ(trainAndWatch(*c.trainer, spec), 1);
  const auto models = listModels(*c.registry);
  ASSERT_EQ(models.size(), 1U);
  EXPECT_EQ(models[0].status(), pb::MODEL_STATUS_STAGED);
  EXPECT_NE(models[0].hold_reason().find("below the quality floor of 50.00 %"), std::string::npos)
      << models[0].hold_reason();
  EXPECT_NE(models[0].metrics_json().find("grouped"), std::string::npos);

  pb::ActivateModelResponse response;
  const grpc::Status refused = activateWith(*c.registry, 1, false, &response);
  EXPECT_EQ(refused.error_code(), StatusCode::FAILED_PRECONDITION) << refused.error_message();
  EXPECT_NE(refused.error_message().find(models[0].hold_reason()), std::string::npos) << refused.error_message();
  EXPECT_EQ(listModels(*c.registry)[0].status(), pb::MODEL_STATUS_STAGED);

  const grpc::Status forced = activateWith(*c.registry, 1, true, &response);
  ASSERT_TRUE(forced.ok()) << forced.error_message();
  EXPECT_EQ(response.model().status(), pb::MODEL_STATUS_ACTIVE);
  registry::Registry reg(db());
  EXPECT_EQ(reg.auditLog().back().reason, "test (request actor: ops:test); forced past hold: " + models[0].hold_reason());
}

// --- Every error path and its status code (acceptance 4) ----------------------------------------

TEST_F(TrainerServiceErrors, TrainerRpcsAnswerEachErrorWithItsCode) {
  Client& c = start([](trainer::TrainerServer::Options& o) { o.max_upload_bytes = 1 << 20; });
  const std::string csv = trainingSet().front().second;
  // UploadRecording.
  EXPECT_EQ(uploadChunks(*c.trainer, {}).error_code(), StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(uploadChunks(*c.trainer, {dataChunk(csv)}).error_code(), StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(uploadChunks(*c.trainer, {headerChunk("a"), dataChunk(csv), headerChunk("a")}).error_code(),
            StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(uploadChunks(*c.trainer, {headerChunk("a")}).error_code(), StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(uploadChunks(*c.trainer, {headerChunk("a", "dev"), dataChunk(csv)}).error_code(),
            StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(uploadChunks(*c.trainer, {headerChunk("a"), dataChunk("t,tau1\n0,1\n0,2\n")}).error_code(),
            StatusCode::INVALID_ARGUMENT);
  pb::UploadRecordingResponse uploaded;
  EXPECT_EQ(upload(*c.trainer, "a", csv.substr(0, 100), &uploaded, {.total_bytes = csv.size()}).error_code(),
            StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(upload(*c.trainer, "big", std::string(2 << 20, 'x'), &uploaded).error_code(),
            StatusCode::RESOURCE_EXHAUSTED);
  ASSERT_TRUE(upload(*c.trainer, "a", csv, &uploaded).ok());
  EXPECT_EQ(upload(*c.trainer, "a", trainingSet()[1].second, &uploaded).error_code(), StatusCode::ALREADY_EXISTS);
  // StartTraining.
  pb::StartTrainingResponse started;
  EXPECT_EQ(startTrainingWith(*c.trainer, "{not json", "", &started).error_code(), StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(startTrainingWith(*c.trainer, R"({"folds": 1})", "", &started).error_code(), StatusCode::INVALID_ARGUMENT);
  // WatchJob, CancelJob.
  std::vector<pb::JobProgress> messages;
  EXPECT_EQ(watchJob(*c.trainer, 99, &messages, 5s).error_code(), StatusCode::NOT_FOUND);
  pb::CancelJobResponse cancelled;
  EXPECT_EQ(cancelWith(*c.trainer, 99, "", "", &cancelled).error_code(), StatusCode::NOT_FOUND);
  std::int64_t queued = 0;
  {
    registry::Registry reg(db());
    queued = reg.createJob("train", "{}", "elsewhere:1");
  }
  ASSERT_TRUE(cancelWith(*c.trainer, queued, "", "", &cancelled).ok());
  EXPECT_EQ(cancelWith(*c.trainer, queued, "", "", &cancelled).error_code(), StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(listJobs(*c.trainer).size(), 1U) << "no refused request created a job";
  EXPECT_EQ(listRecordings(*c.trainer).size(), 1U) << "no refused upload stored anything";
}

TEST_F(TrainerServiceErrors, RegistryRpcsAnswerEachErrorWithItsCode) {
  Client& c = start();
  {
    registry::Registry reg(db());
    reg.publishModel(fakeModel("first"));
    reg.publishModel(fakeModel("second"));
    registry::NewModel held = fakeModel("third");
    held.hold_reason = "grouped-CV mean recall 10.00 % is below the quality floor of 50.00 %";
    reg.publishModel(held);
  }
  pb::ActivateModelResponse activated;
  EXPECT_EQ(getModel(*c.registry, 99, false).error_code(), StatusCode::NOT_FOUND);
  EXPECT_EQ(activateWith(*c.registry, 99, false, &activated).error_code(), StatusCode::NOT_FOUND);
  EXPECT_EQ(rollbackWith(*c.registry).error_code(), StatusCode::FAILED_PRECONDITION) << "nothing is active";
  ASSERT_TRUE(activateWith(*c.registry, 1, false, &activated).ok());
  EXPECT_EQ(activateWith(*c.registry, 1, false, &activated).error_code(), StatusCode::FAILED_PRECONDITION)
      << "already active";
  EXPECT_EQ(rollbackWith(*c.registry).error_code(), StatusCode::FAILED_PRECONDITION) << "nothing to return to";
  const grpc::Status held = activateWith(*c.registry, 3, false, &activated);
  EXPECT_EQ(held.error_code(), StatusCode::FAILED_PRECONDITION) << held.error_message();
  EXPECT_NE(held.error_message().find("below the quality floor"), std::string::npos) << held.error_message();
  // A corrupt artifact, written behind the registry's back.
  ASSERT_EQ(rawSql(db(), "UPDATE model_blobs SET artifact = X'00' || artifact WHERE version = 1"), SQLITE_OK);
  EXPECT_TRUE(getModel(*c.registry, 1, false).ok()) << "the row itself is fine";
  const grpc::Status corrupt = getModel(*c.registry, 1, true);
  EXPECT_EQ(corrupt.error_code(), StatusCode::DATA_LOSS) << corrupt.error_message();
  EXPECT_NE(corrupt.error_message().find("sha256"), std::string::npos) << corrupt.error_message();
  EXPECT_EQ(watchActiveOnce(*c.registry).error_code(), StatusCode::DATA_LOSS) << "the active model is version 1";
  EXPECT_TRUE(getModel(*c.registry, 2, true).ok());
}

TEST_F(TrainerServiceErrors, ABusyRegistryIsUnavailableAndChangesNothing) {
  Client& c = start([](trainer::TrainerServer::Options& o) { o.registry_options.busy_timeout_ms = 100; });
  {
    registry::Registry reg(db());
    reg.publishModel(fakeModel());
  }
  sqlite3* other = nullptr;
  ASSERT_EQ(sqlite3_open(db().c_str(), &other), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(other, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr), SQLITE_OK);  // another writer
  pb::ActivateModelResponse activated;
  const grpc::Status busy = activateWith(*c.registry, 1, false, &activated);
  EXPECT_EQ(busy.error_code(), StatusCode::UNAVAILABLE) << busy.error_message();
  pb::UploadRecordingResponse uploaded;
  EXPECT_EQ(upload(*c.trainer, "a", trainingSet().front().second, &uploaded).error_code(), StatusCode::UNAVAILABLE);
  EXPECT_EQ(listModels(*c.registry).size(), 1U) << "reads go on (WAL)";
  sqlite3_exec(other, "ROLLBACK", nullptr, nullptr, nullptr);
  sqlite3_close(other);
  EXPECT_EQ(listModels(*c.registry)[0].status(), pb::MODEL_STATUS_STAGED);
  EXPECT_TRUE(listRecordings(*c.trainer).empty());
  EXPECT_TRUE(activateWith(*c.registry, 1, false, &activated).ok()) << "a retry after the lock is released works";
}

/// Each storage failure class, injected at a commit point, reaches the client as its code.
TEST_F(TrainerServiceErrors, StorageFailuresMapToTheirCodes) {
  Client& c = start();
  {
    registry::Registry reg(db());
    reg.publishModel(fakeModel());
  }
  const std::vector<std::pair<std::function<void()>, StatusCode>> cases = {
      {[] { throw registry::StorageError("disk full", registry::StorageError::Cause::kFull); },
       StatusCode::RESOURCE_EXHAUSTED},
      {[] { throw registry::StorageError("database is locked", registry::StorageError::Cause::kBusy); },
       StatusCode::UNAVAILABLE},
      {[] { throw registry::StorageError("disk I/O error", registry::StorageError::Cause::kFailure); },
       StatusCode::INTERNAL},
      {[] { throw registry::DataCorruptionError("database disk image is malformed"); }, StatusCode::DATA_LOSS},
      {[] { throw std::runtime_error("not a cep error"); }, StatusCode::INTERNAL},
  };
  for (const auto& [inject, code] : cases) {
    held_->arm("activate:before_commit", inject);
    pb::ActivateModelResponse activated;
    const grpc::Status s = activateWith(*c.registry, 1, false, &activated);
    EXPECT_EQ(s.error_code(), code) << s.error_message();
    EXPECT_EQ(s.error_message().rfind("cep: ", 0), 0U) << s.error_message();
  }
  EXPECT_EQ(listModels(*c.registry)[0].status(), pb::MODEL_STATUS_STAGED) << "every failed activation rolled back";
}

TEST_F(TrainerServiceErrors, AWatchedJobStreamEndsUnavailableOnShutdown) {
  Client& c = start();
  std::int64_t queued = 0;
  {
    registry::Registry reg(db());
    queued = reg.createJob("train", "{}", "elsewhere:1");  // never runs here
  }
  grpc::ClientContext context;
  setDeadline(context, 20s);
  pb::WatchJobRequest request;
  request.set_job_id(queued);
  auto stream = c.trainer->WatchJob(&context, request);
  pb::JobProgress message;
  ASSERT_TRUE(stream->Read(&message));
  std::thread stopper([&] { server_->shutdown(); });
  while (stream->Read(&message)) {
  }
  EXPECT_EQ(stream->Finish().error_code(), StatusCode::UNAVAILABLE);
  stopper.join();
}

}  // namespace
}  // namespace cep
