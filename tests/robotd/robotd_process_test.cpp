// cep-robotd, cep-server and the twin as separate processes on 127.0.0.1: a model trained on
// the twin's paper set (cep-sim, cep-trainer), a collision that stops the simulated arm, and
// the server killed (SIGKILL) or frozen (SIGSTOP) mid-run: the daemon stops the robot, counts
// the frames it could not send, reconnects to the restarted server, and holds the robot until
// an operator's resume (Monitor.Resume).
#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "cep/core/recording_csv.hpp"
#include "cep/v1/monitor.grpc.pb.h"
#include "support/cli_run.hpp"

namespace cep::test {
namespace {

namespace fs = std::filesystem;
namespace pb = ::cep::v1;

const std::string kBin = CEP_BIN_DIR;
const std::string kScenarios = std::string(CEP_SOURCE_DIR) + "/sim/scenarios";

std::int64_t unixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// A cep-server process on 127.0.0.1 (any free port the first time, the same port after).
class ServerProcess {
 public:
  ServerProcess(const fs::path& dir, const fs::path& registry, const std::string& listen = "127.0.0.1:0")
      : out_(dir / ("server_" + std::to_string(unixMs()) + ".txt")) {
    pid_ = ::fork();
    if (pid_ == 0) {
      std::freopen(out_.c_str(), "a", stdout);
      std::freopen(out_.c_str(), "a", stderr);
      const std::string bin = kBin + "/cep-server";
      ::execl(bin.c_str(), bin.c_str(), "--registry", registry.c_str(), "--listen", listen.c_str(), "--http", "",
              "--token-file", "none", static_cast<char*>(nullptr));
      ::_exit(127);
    }
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    const std::string mark = "cep-server: listening on ";
    while (std::chrono::steady_clock::now() < deadline) {
      const std::string s = slurp(out_);
      const auto at = s.find(mark);
      if (at != std::string::npos && s.find('\n', at) != std::string::npos) {
        address_ = s.substr(at + mark.size(), s.find('\n', at) - at - mark.size());
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ADD_FAILURE() << "cep-server did not start: " << slurp(out_);
  }
  ~ServerProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGCONT);
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  void signal(int sig) { ::kill(pid_, sig); }
  void kill9() {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }
  const std::string& address() const { return address_; }

 private:
  fs::path out_;
  pid_t pid_ = -1;
  std::string address_;
};

/// A cep-robotd process running `args`; wait() returns its exit code.
class DaemonProcess {
 public:
  DaemonProcess(const fs::path& dir, const std::string& args) : out_(dir / "robotd.txt") {
    const std::string cmd = kBin + "/cep-robotd " + args + " --view log >" + out_.string() + " 2>&1 </dev/null";
    pid_ = ::fork();
    if (pid_ == 0) {
      ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
  }
  int wait() {
    int status = 0;
    ::waitpid(pid_, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string output() const { return slurp(out_); }
  bool saw(const std::string& text) const { return output().find(text) != std::string::npos; }

 private:
  fs::path out_;
  pid_t pid_ = -1;
};

bool waitUntil(const std::function<bool()>& done, std::chrono::seconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (!done()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

class RobotdProcess : public ::testing::Test {
 protected:
  // One registry per test binary: the paper set recorded by the twin, a TBM model trained on it.
  static void SetUpTestSuite() {
    shared_ = fs::temp_directory_path() / ("cep_robotd_process_" + std::to_string(::getpid()));
    fs::remove_all(shared_);
    fs::create_directories(shared_);
    const CliRun sim = runCli(kBin + "/cep-sim", "dataset paper --out " + (shared_ / "paper").string(), shared_);
    ASSERT_EQ(sim.exit_code, 0) << sim.err;
    const CliRun train = runCli(kBin + "/cep-trainer",
                                "--registry " + (shared_ / "cep.db").string() + " train --recordings " +
                                    (shared_ / "paper").string() +
                                    " --method tbm --folds 3 --log2-c 5 --log2-gamma -5 --activate --min-grouped-recall 0",
                                shared_);
    ASSERT_EQ(train.exit_code, 0) << train.err;
  }
  static void TearDownTestSuite() { fs::remove_all(shared_); }
  void SetUp() override {
    ASSERT_TRUE(fs::exists(shared_ / "cep.db"));
    dir_ = freshTestDir("cep_robotd_process");
  }
  void TearDown() override { fs::remove_all(dir_); }

  nlohmann::json summary() const { return nlohmann::json::parse(slurp(dir_ / "run.json")); }

  grpc::Status resume(const std::string& address, pb::ResumeResponse* out) const {
    auto stub = pb::Monitor::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    pb::ResumeRequest req;
    req.set_robot_id("arm-1");
    req.set_reason("test operator");
    return stub->Resume(&ctx, req, out);
  }

  static inline fs::path shared_;
  fs::path dir_;
};

TEST_F(RobotdProcess, ACollisionStopsTheTwinsArm) {
  ServerProcess server(dir_, shared_ / "cep.db");
  DaemonProcess robotd(dir_, "run --twin " + kScenarios + "/collision_head.json --task '' --lockstep --robot-id arm-1"
                             " --deadline-ms 2000 --server " + server.address() + " --json " +
                                 (dir_ / "run.json").string() + " --record " + (dir_ / "run.csv").string());
  ASSERT_EQ(robotd.wait(), 0) << robotd.output();
  const nlohmann::json j = summary();
  EXPECT_EQ(j["mode"], "lock-step");
  EXPECT_TRUE(j["completed"].get<bool>());
  EXPECT_EQ(j["frames"], j["verdicts"]) << "lock-step: every frame answered";
  EXPECT_TRUE(j["fail_safe_stops"].empty());
  ASSERT_EQ(j["contacts"].size(), 1U) << j.dump(2);
  const nlohmann::json& contact = j["contacts"][0];
  EXPECT_EQ(contact["classes"][0], "collision");
  ASSERT_FALSE(contact["reactions"].empty());
  EXPECT_EQ(contact["reactions"][0]["reaction"], "stop");
  const double stop_t = contact["reactions"][0]["t"].get<double>();
  EXPECT_LT(contact["reactions"][0]["after_onset_s"].get<double>(), 0.3);

  // The arm really stops: from 0.5 s after the stop on, every joint moves less than 0.01 rad/s
  // (speeds over 0.1 s, so the encoders' noise does not count), while before the contact it moved.
  const Recording rec = parseRecordingCsv(slurp(dir_ / "run.csv"), "run.csv");
  const std::size_t step = 50;  // 0.1 s at 500 Hz
  double before = 0.0, after = 0.0;
  for (std::size_t i = step; i < rec.frames.size(); ++i) {
    double fastest = 0.0;
    for (std::size_t q = 0; q < 7; ++q) {
      fastest = std::max(fastest, std::abs(rec.frames[i].q[q] - rec.frames[i - step].q[q]) / 0.1);
    }
    if (rec.frames[i].t < contact["start_s"].get<double>()) before = std::max(before, fastest);
    if (rec.frames[i - step].t > stop_t + 0.5) after = std::max(after, fastest);
  }
  EXPECT_GT(before, 0.05) << "the arm must be moving before the collision";
  EXPECT_LT(after, 0.01) << "joint speed after the stop [rad/s]";
}

// SIGKILL (the stream breaks) or SIGSTOP (the server goes quiet): the daemon stops the robot,
// reconnects, and waits for the operator's resume.
void faultRun(RobotdProcess& t, int sig, const fs::path& dir, const fs::path& registry,
              const std::function<grpc::Status(const std::string&, pb::ResumeResponse*)>& resume) {
  auto server = std::make_unique<ServerProcess>(dir, registry);
  const std::string address = server->address();
  DaemonProcess robotd(dir, "run --twin " + kScenarios + "/free_air.json --task '' --robot-id arm-1 --deadline-ms 200"
                            " --server " + address + " --json " + (dir / "run.json").string());
  ASSERT_TRUE(waitUntil([&] { return robotd.saw("robotd: session arm-1-"); }, std::chrono::seconds(20)))
      << robotd.output();
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const std::int64_t fault_ms = unixMs();
  if (sig == SIGKILL) {
    server->kill9();
  } else {
    server->signal(SIGSTOP);
  }
  ASSERT_TRUE(waitUntil([&] { return robotd.saw("fail-safe stop"); }, std::chrono::seconds(10))) << robotd.output();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  if (sig == SIGKILL) {
    server = std::make_unique<ServerProcess>(dir, registry, address);
  } else {
    server->signal(SIGCONT);
  }
  ASSERT_TRUE(waitUntil([&] { return robotd.saw("reconnected"); }, std::chrono::seconds(15))) << robotd.output();
  pb::ResumeResponse response;
  const grpc::Status status = resume(address, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(response.before(), pb::POLICY_STATE_STOPPED) << "the new session held the robot";
  ASSERT_EQ(robotd.wait(), 0) << robotd.output();
  (void)t;

  const nlohmann::json j = nlohmann::json::parse(slurp(dir / "run.json"));
  ASSERT_EQ(j["fail_safe_stops"].size(), 1U) << j.dump(2);
  const nlohmann::json& stop = j["fail_safe_stops"][0];
  EXPECT_NE(stop["reason"].get<std::string>().find(sig == SIGKILL ? "the stream ended" : "no verdict within 200.0 ms"),
            std::string::npos)
      << stop["reason"];
  // Fault → stop in wall time: the deadline (SIGSTOP) or at once (SIGKILL), plus a cycle; the
  // bound leaves room for a loaded machine. docs/performance.md has the measured figures.
  const std::int64_t fault_to_stop_ms = stop["unix_ms"].get<std::int64_t>() - fault_ms;
  EXPECT_GE(fault_to_stop_ms, sig == SIGKILL ? 0 : 190);
  EXPECT_LT(fault_to_stop_ms, 1000);
  std::printf("[ fault %s ] fault -> fail-safe stop %lld ms\n", sig == SIGKILL ? "SIGKILL" : "SIGSTOP",
              static_cast<long long>(fault_to_stop_ms));
  EXPECT_EQ(j["links_opened"], 2);
  EXPECT_EQ(j["resumes"], 1);
  EXPECT_GT(j["not_sent"].get<int>(), 0);
  EXPECT_TRUE(j["completed"].get<bool>());
  // The reactions: continue, the fail-safe stop, then continue after the resume.
  std::vector<std::string> kinds;
  for (const auto& r : j["reactions"]) kinds.push_back(r["reaction"]);
  EXPECT_EQ(kinds, (std::vector<std::string>{"continue", "stop", "continue"})) << j["reactions"].dump();
}

TEST_F(RobotdProcess, TheServerKilledStopsTheRobotAndTheDaemonWaitsForAResumeAfterReconnecting) {
  faultRun(*this, SIGKILL, dir_, shared_ / "cep.db",
           [this](const std::string& a, pb::ResumeResponse* r) { return resume(a, r); });
}

TEST_F(RobotdProcess, TheServerFrozenStopsTheRobotAtTheDeadline) {
  faultRun(*this, SIGSTOP, dir_, shared_ / "cep.db",
           [this](const std::string& a, pb::ResumeResponse* r) { return resume(a, r); });
}

}  // namespace
}  // namespace cep::test
