#include "cep/trainer/registry_job_control.hpp"

#include <algorithm>
#include <exception>

namespace cep::trainer {

RegistryJobControl::RegistryJobControl(registry::Registry& registry, std::int64_t job_id,
                                       const std::atomic<bool>& cancel)
    : registry_(registry), job_id_(job_id), cancel_(cancel) {}

void RegistryJobControl::progress(double fraction, const std::string& stage) {
  const std::lock_guard lock(mutex_);
  fraction = std::max(std::clamp(fraction, 0.0, 1.0), fraction_);
  fraction_ = fraction;
  const auto now = std::chrono::steady_clock::now();
  if (!wrote_once_ || now - last_write_ >= kMinInterval || fraction >= 1.0) {
    wrote_once_ = true;
    last_write_ = now;
    try {
      registry_.updateJob(job_id_, fraction, stage);
    } catch (const std::exception& e) {
      // Not running any more: ended from elsewhere. Stop working on it at the next checkpoint.
      if (!ended_elsewhere_.exchange(true)) onEndedElsewhere(e.what());
    }
  }
  onProgress(fraction, stage);
}

void RegistryJobControl::log(const std::string& line) {
  const std::lock_guard lock(mutex_);
  bool recorded = true;
  try {
    registry_.appendJobLog(job_id_, line);
  } catch (const std::exception&) {
    recorded = false;
  }
  onLog(line, recorded);
}

}  // namespace cep::trainer
