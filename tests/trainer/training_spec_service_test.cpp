// StartTraining over a real gRPC connection (an in-process TrainerServer on 127.0.0.1): a spec
// that cannot run is refused with INVALID_ARGUMENT naming the field and the value given, before
// any job is queued.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>

#include "cep/core/recording_csv.hpp"
#include "cep/registry/registry.hpp"
#include "cep/trainer/trainer_service.hpp"
#include "cep/v1/trainer.grpc.pb.h"
#include "trainer/trainer_test_data.hpp"

namespace cep {
namespace {

namespace fs = std::filesystem;
namespace pb = ::cep::v1;
using namespace std::chrono_literals;

/// A JSON array of `n` numbers -10, -9.99, ...
std::string axis(std::size_t n) {
  std::string a = "[";
  for (std::size_t i = 0; i < n; ++i) a += (i ? ", " : "") + std::to_string(-10.0 + 0.01 * static_cast<double>(i));
  return a + "]";
}

class StartTrainingSpec : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("cep_training_spec_service_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    {
      // Two tasks of four recordings each (a free-air reference, task, control, collision), split train.
      registry::Registry reg(dir_ / "cep.db");
      for (const auto& r : test::trainerCollection(2)) {
        std::ostringstream csv;
        writeRecordingCsv(r.recording, csv);
        reg.importRecording(csv.str(), r.name, Split::kTrain);
      }
    }
    server_ = std::make_unique<trainer::TrainerServer>(
        trainer::TrainerServer::Options{.listen = "127.0.0.1:0", .registry = dir_ / "cep.db"});
    server_->start();
    channel_ = grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials());
    stub_ = pb::Trainer::NewStub(channel_);
  }
  void TearDown() override {
    server_.reset();
    if (!HasFailure()) fs::remove_all(dir_);
  }

  grpc::Status start(const std::string& spec_json, pb::StartTrainingResponse* response = nullptr) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + 10s);
    pb::StartTrainingRequest request;
    request.set_spec_json(spec_json);
    pb::StartTrainingResponse ignored;
    return stub_->StartTraining(&context, request, response != nullptr ? response : &ignored);
  }
  int jobCount() {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + 10s);
    pb::ListJobsResponse response;
    EXPECT_TRUE(stub_->ListJobs(&context, pb::ListJobsRequest{}, &response).ok());
    return response.jobs_size();
  }
  /// StartTraining(spec_json) is refused with INVALID_ARGUMENT whose message holds `expected`.
  void expectRefused(const std::string& spec_json, const std::string& expected) {
    const grpc::Status status = start(spec_json);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << spec_json << ": " << status.error_message();
    EXPECT_NE(status.error_message().find(expected), std::string::npos) << spec_json << ": " << status.error_message();
  }

  fs::path dir_;
  std::unique_ptr<trainer::TrainerServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<pb::Trainer::Stub> stub_;
};

TEST_F(StartTrainingSpec, QuotesTheFoldsGivenNotAClampedValue) {
  expectRefused(R"({"folds": 100000})", "folds must be in [2, 100], got 100000");
  EXPECT_EQ(start(R"({"folds": 100000})").error_message().find("got 1000,"), std::string::npos);
  expectRefused(R"({"threads": 1000000})", "threads must be at most 256, got 1000000");
  EXPECT_EQ(jobCount(), 0);
}

TEST_F(StartTrainingSpec, RefusesUnknownRecordingIdsBeforeQueueingAJob) {
  expectRefused(R"({"recording_ids": [1, 999]})", "recording_ids[1]: no recording 999 in the registry");
  expectRefused(R"({"recording_ids": [1, 2, 2]})", "recording_ids[2]: recording 2 is given twice");
  EXPECT_EQ(jobCount(), 0);
}

TEST_F(StartTrainingSpec, RefusesMoreFoldsThanRecordingsAndAnEmptySplit) {
  expectRefused(R"({"method": "tbm", "folds": 9, "split": ""})", "folds must be at most the 8 recordings");
  expectRefused(R"({"method": "dbm", "folds": 5, "split": ""})", "folds must be at most the 4 recordings");
  expectRefused(R"({"split": "test"})", "split \"test\" selects no recording");
  EXPECT_EQ(jobCount(), 0);
}

TEST_F(StartTrainingSpec, CapsTheGrid) {
  expectRefused(R"({"folds": 3, "log2_c": )" + axis(2000) + R"(, "log2_gamma": )" + axis(2000) + "}",
                "log2_c must be a grid of at most 64 values, got 2000 values");
  expectRefused(R"({"folds": 3, "log2_c": )" + axis(21) + R"(, "log2_gamma": )" + axis(20) + "}",
                "at most 400 cells, got 21 x 20 = 420");
  EXPECT_EQ(jobCount(), 0);
}

TEST_F(StartTrainingSpec, RefusesRepeatedKeys) {
  expectRefused(R"({"folds": 3, "folds": 50})", "$.folds: duplicate key");
  EXPECT_EQ(jobCount(), 0);
}

TEST_F(StartTrainingSpec, QueuesASpecThatPassesEveryCheck) {
  pb::StartTrainingResponse response;
  const grpc::Status status =
      start(R"({"method": "tbm", "folds": 8, "split": "", "log2_c": [1], "log2_gamma": [-5]})", &response);
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_GT(response.job_id(), 0);
  EXPECT_EQ(jobCount(), 1);
}

}  // namespace
}  // namespace cep
