// Hot swap under load: `cep-trainer activate` in another process switches the version while
// streams run (an operator resumes each stop, as a cell would); every frame gets a verdict, each stream switches once at a frame boundary and
// then equals the new model's offline replay from the frame its shadow started; a pinned
// stream keeps its version; a corrupt new artifact leaves the old version serving.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "cep/registry/registry.hpp"
#include "server/server_fixture.hpp"
#include "support/cli_run.hpp"
#include "support/test_model.hpp"

namespace cep::test {
namespace {

using HotSwap = ServerFixture;

TEST_F(HotSwap, ActivationInAnotherProcessSwitchesEveryFollowingStreamOnceAtAFrameBoundary) {
  const ModelArtifact first = trainedTestArtifact(DetectionMethod::kTbm, 7);
  const ModelArtifact second = trainedTestArtifact(DetectionMethod::kTbm, 11);
  ASSERT_FALSE(first == second);
  ASSERT_EQ(publish(first, true), 1);
  ASSERT_EQ(publish(second, false), 2);
  start();

  const std::vector<const Recording*> runs = {&task().collision, &task().control, &task().task, &task().collision};
  constexpr std::size_t kPinned = 4;  // stream 4 pins version 1
  std::vector<StreamResult> results(runs.size() + 1);
  std::vector<std::atomic<std::size_t>> sent(runs.size() + 1);
  std::vector<std::thread> streams;
  for (std::size_t i = 0; i <= runs.size(); ++i) {
    streams.emplace_back([&, i] {
      const Recording& r = i == kPinned ? task().control : *runs[i];
      pb::OpenStream open = openFor(r, "arm-" + std::to_string(i));
      if (i == kPinned) open.set_model_version(1);
      auto s = stub();
      results[i] = streamRecording(*s, r, open, 10, [&](std::size_t n) {
        sent[i] = n;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));  // about 2 kHz: the swap happens mid-stream
      }, /*resume_after_stop=*/true);
    });
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  const auto allPast = [&](std::size_t n) {
    for (const auto& s : sent) if (s < n) return false;
    return true;
  };
  while (!allPast(400) && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const CliRun activate = runCli(std::filesystem::path(CEP_BIN_DIR) / "cep-trainer",
                                 "--registry " + db_.string() + " activate 2 --reason hot-swap-test", dir_);
  ASSERT_EQ(activate.exit_code, 0) << activate.err;
  for (auto& t : streams) t.join();

  const auto model1 = std::make_shared<const PipelineModel>(first);
  const auto model2 = std::make_shared<const PipelineModel>(second);
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const StreamResult& res = results[i];
    const Recording& r = *runs[i];
    SCOPED_TRACE("stream " + std::to_string(i));
    ASSERT_TRUE(res.status.ok()) << res.status.error_message();
    ASSERT_EQ(res.verdicts.size(), r.frames.size()) << "every frame gets a verdict";
    ASSERT_EQ(res.switches.size(), 1U) << "each stream switches exactly once";
    const pb::ModelSwitched& sw = res.switches[0];
    EXPECT_EQ(sw.from_version(), 1);
    EXPECT_EQ(sw.to_version(), 2);
    const std::size_t at = sw.at_seq() - 1, shadow = sw.shadow_started_seq() - 1;  // frame indexes
    EXPECT_GT(at, 400U) << "the switch happened mid-stream";
    EXPECT_LT(at, r.frames.size() - 1);
    EXPECT_GE(at, shadow + first.features.window - 1) << "the new window filled before it took over";
    EXPECT_LE(res.switch_before[0], at) << "model_switched comes before the first verdict of the new version";
    const std::vector<PipelineStep> old_replay = offlineReplay(model1, r, nullptr, 0, res.resumed_before);
    const std::vector<PipelineStep> new_replay = offlineReplay(model2, r, nullptr, shadow, res.resumed_before);
    for (std::size_t k = 0; k < r.frames.size(); ++k) {
      const pb::Verdict& v = res.verdicts[k];
      ASSERT_EQ(v.model_version(), k < at ? 1 : 2) << "frame " << k;
      expectVerdictEquals(v, k < at ? old_replay[k] : new_replay[k - shadow], "frame " + std::to_string(k));
    }
  }
  EXPECT_FALSE(results[0].resumed_before.empty()) << "the collision stream was stopped and resumed";
  const StreamResult& pinned = results[kPinned];
  ASSERT_TRUE(pinned.status.ok()) << pinned.status.error_message();
  EXPECT_TRUE(pinned.switches.empty());
  EXPECT_EQ(pinned.verdicts.size(), task().control.frames.size());
  for (const auto& v : pinned.verdicts) ASSERT_EQ(v.model_version(), 1);
}

TEST_F(HotSwap, ACorruptNewVersionLeavesTheOldOneServing) {
  publish(trainedTestArtifact(DetectionMethod::kTbm, 7), true);
  start();
  const std::int64_t corrupt = publishCorrupt();
  {
    registry::Registry reg(db_);
    reg.activateModel(corrupt, "test", "a bad artifact", false);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (server_->metricsText().find("cep_errors_total{kind=\"model_load\"} 1") == std::string::npos &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const std::string metrics = server_->metricsText();
  ASSERT_NE(metrics.find("cep_errors_total{kind=\"model_load\"} 1"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("cep_active_model_version 1"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("cep_monitor_serving 1"), std::string::npos) << metrics;
  auto s = stub();
  const Recording& r = task().collision;
  const StreamResult result = streamRecording(*s, r, openFor(r, "arm-1"), 50);
  ASSERT_TRUE(result.status.ok()) << result.status.error_message();
  EXPECT_EQ(result.opened.model_version(), 1);
  EXPECT_EQ(result.verdicts.size(), r.frames.size());
  EXPECT_TRUE(result.switches.empty());
}

}  // namespace
}  // namespace cep::test
