#include "cep/trainer/registry_job_control.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace cep::trainer {
namespace {

/// Records what the hooks see.
class Recorder final : public RegistryJobControl {
 public:
  using RegistryJobControl::RegistryJobControl;
  std::vector<double> fractions;
  std::vector<std::pair<std::string, bool>> lines;
  int ended = 0;

 private:
  void onProgress(double fraction, const std::string&) override { fractions.push_back(fraction); }
  void onLog(const std::string& line, bool recorded) override { lines.emplace_back(line, recorded); }
  void onEndedElsewhere(const std::string&) override { ++ended; }
};

class RegistryJobControlTest : public ::testing::Test {
 protected:
  registry::Registry reg{":memory:"};
  std::atomic<bool> cancel{false};
  std::int64_t job = reg.createJob("train", "{}");
  void SetUp() override { reg.startJob(job); }
};

TEST_F(RegistryJobControlTest, ProgressIsClampedMonotonicAndThrottled) {
  Recorder c(reg, job, cancel);
  c.progress(0.2, "a");
  EXPECT_DOUBLE_EQ(reg.job(job)->progress, 0.2);  // the first report is written
  c.progress(0.1, "b");                           // a late worker: reported as 0.2
  c.progress(0.5, "c");                           // within 200 ms: not written
  EXPECT_DOUBLE_EQ(reg.job(job)->progress, 0.2);
  EXPECT_EQ(reg.job(job)->stage, "a");
  c.progress(7.0, "done");  // clamped to 1, always written
  EXPECT_DOUBLE_EQ(reg.job(job)->progress, 1.0);
  EXPECT_EQ(reg.job(job)->stage, "done");
  EXPECT_EQ(c.fractions, (std::vector<double>{0.2, 0.2, 0.5, 1.0}));
  EXPECT_FALSE(c.cancelled());
}

TEST_F(RegistryJobControlTest, LogLinesGoToTheJobLog) {
  Recorder c(reg, job, cancel);
  c.log("one");
  c.log("two");
  EXPECT_EQ(reg.jobLog(job), "one\ntwo\n");
  ASSERT_EQ(c.lines.size(), 2u);
  EXPECT_TRUE(c.lines[0].second);
}

TEST_F(RegistryJobControlTest, CancelledByTheFlagOrByTheRowEndingElsewhere) {
  Recorder c(reg, job, cancel);
  EXPECT_FALSE(c.cancelled());
  cancel = true;
  EXPECT_TRUE(c.cancelled());
  cancel = false;
  // Another trainer on the same registry cancels the job: the next progress write notices.
  reg.finishJob(job, registry::JobState::kCancelled, "cancelled elsewhere");
  c.progress(1.0, "x");
  EXPECT_TRUE(c.cancelled());
  c.progress(1.0, "y");
  EXPECT_EQ(c.ended, 1) << "reported once";
}

/// A control that was asked to stop before the job ran, the way a trainer's shutdown asks.
class StoppedControl final : public RegistryJobControl {
 public:
  StoppedControl(registry::Registry& reg, std::int64_t job, const std::atomic<bool>& cancel, StopRequest stop)
      : RegistryJobControl(reg, job, cancel), stop_(std::move(stop)) {}
  StopRequest stopRequest() const override { return stop_; }

 private:
  StopRequest stop_;
};

TEST(RunTrainingJob, AStoppedJobEndsAsItsControlSays) {
  registry::Registry reg(":memory:");
  reg.importRecording("# kind: free_air\nt,tau1\n0,1\n0.5,2\n", "fa", Split::kTrain);
  const std::atomic<bool> stopped{true};
  const std::int64_t interrupted = reg.createJob("train", "{}");
  StoppedControl shutdown(reg, interrupted, stopped,
                          {registry::JobState::kInterrupted, "interrupted: the trainer shut down"});
  EXPECT_FALSE(runTrainingJob(reg, interrupted, shutdown));
  EXPECT_EQ(reg.job(interrupted)->state, registry::JobState::kInterrupted);
  EXPECT_EQ(reg.job(interrupted)->error, "interrupted: the trainer shut down");
  // Without a reason of its own, a stopped job is cancelled with the checkpoint's message.
  const std::int64_t cancelled = reg.createJob("train", "{}");
  RegistryJobControl plain(reg, cancelled, stopped);
  EXPECT_FALSE(runTrainingJob(reg, cancelled, plain));
  EXPECT_EQ(reg.job(cancelled)->state, registry::JobState::kCancelled);
  EXPECT_EQ(reg.job(cancelled)->error, "cep: training job cancelled");
  EXPECT_TRUE(reg.listModels().empty());
}

TEST(RunTrainingJob, RefusesAQualityFloorOutsideZeroToOne) {
  registry::Registry reg(":memory:");
  const std::int64_t job = reg.createJob("train", "{}");
  const std::atomic<bool> cancel{false};
  RegistryJobControl control(reg, job, cancel);
  EXPECT_THROW(runTrainingJob(reg, job, control, {.min_grouped_recall = 1.5}), InvalidArgument);
  EXPECT_THROW(runTrainingJob(reg, job, control, {.min_grouped_recall = -0.1}), InvalidArgument);
  EXPECT_EQ(reg.job(job)->state, registry::JobState::kQueued) << "refused before the job started";
  EXPECT_THROW(runTrainingJob(reg, 99, control), registry::NotFoundError);
}

}  // namespace
}  // namespace cep::trainer
