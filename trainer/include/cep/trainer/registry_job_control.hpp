#pragma once
/// @file
/// The JobControl of a training job that runs against the registry (the trainer service's
/// worker, `cep-trainer train`): progress and log lines go to the job's registry row, and the
/// job learns that it should stop from a cancel flag or from its row having been ended
/// elsewhere (CancelJob by another trainer on the same registry).

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

#include "cep/registry/registry.hpp"
#include "cep/trainer/training_job.hpp"

namespace cep::trainer {

/// Progress is clamped to [0, 1], never reported backwards (CV workers report in any order),
/// and written at most every 200 ms (the final 1 always). Subclasses add their own output
/// (a terminal bar, a log) through the on…() hooks, which run under the control's lock.
class RegistryJobControl : public JobControl {
 public:
  /// `cancel` must outlive the control; setting it makes cancelled() true.
  RegistryJobControl(registry::Registry& registry, std::int64_t job_id, const std::atomic<bool>& cancel);

  void progress(double fraction, const std::string& stage) final;
  void log(const std::string& line) final;
  /// The cancel flag is set, or the job's row is no longer running.
  bool cancelled() const final { return cancel_.load() || ended_elsewhere_.load(); }

  std::int64_t jobId() const noexcept { return job_id_; }

 protected:
  /// Each progress report, with the clamped, non-decreasing fraction.
  virtual void onProgress(double /*fraction*/, const std::string& /*stage*/) {}
  /// Each log line, after it was appended to the job's log (or failed to be: `recorded`).
  virtual void onLog(const std::string& /*line*/, bool /*recorded*/) {}
  /// Once, when a progress write finds the job no longer running (the job will stop).
  virtual void onEndedElsewhere(const std::string& /*why*/) {}

 private:
  static constexpr auto kMinInterval = std::chrono::milliseconds(200);
  registry::Registry& registry_;
  std::int64_t job_id_;
  const std::atomic<bool>& cancel_;
  std::atomic<bool> ended_elsewhere_{false};
  std::mutex mutex_;
  double fraction_ = 0.0;
  bool wrote_once_ = false;
  std::chrono::steady_clock::time_point last_write_{};
};

}  // namespace cep::trainer
