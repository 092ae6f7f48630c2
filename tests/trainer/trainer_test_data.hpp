#pragma once
/// @file
/// A small synthetic training collection for the trainer tests: free-air runs that are also
/// the references of contact recordings of the same seed (so DBM distances are exactly the
/// injected contacts), with the metadata the trainer reads (kind, task, reference, contacts).

#include <mutex>
#include <string>
#include <vector>

#include "cep/core/recording.hpp"
#include "cep/trainer/labelling.hpp"
#include "cep/trainer/training_job.hpp"
#include "support/test_data.hpp"

namespace cep::test {

struct NamedRecording {
  std::string name;
  Recording recording;
};

/// Contacts of class `c` every `period_s`, starting at 1 s.
inline std::vector<SyntheticContact> periodicContacts(ContactClass c, double duration_s, double rise_s, double length_s,
                                                      double amplitude, double period_s) {
  std::vector<SyntheticContact> v;
  for (double start = 1.0; start + length_s < duration_s - 0.5; start += period_s) {
    v.push_back({start, length_s, amplitude, rise_s, c});
  }
  return v;
}

/// `tasks` tasks (seeds 11, 12, ...), each with a free-air reference run `task_N_ref` and one
/// recording per contact class `task_N_<kind>`, 8 s at 250 Hz.
inline std::vector<NamedRecording> trainerCollection(int tasks = 2, double duration_s = 8.0, double rate_hz = 250.0) {
  std::vector<NamedRecording> out;
  for (int t = 0; t < tasks; ++t) {
    const auto seed = static_cast<std::uint32_t>(11 + t);
    const std::string task = "task_" + std::to_string(t);
    auto add = [&](const std::string& suffix, const std::string& kind, std::vector<SyntheticContact> contacts) {
      Recording r = syntheticRecording(duration_s, rate_hz, seed, contacts);
      r.setMeta("task", task);
      r.setMeta("kind", kind);
      r.setMeta("contacts", std::to_string(contacts.size()));
      if (kind != "free_air") r.setMeta("reference", task + "_ref");
      out.push_back({task + "_" + suffix, std::move(r)});
    };
    add("ref", "free_air", {});
    add("task", "task_contact", periodicContacts(ContactClass::kTaskContact, duration_s, 0.3, 1.2, 6.0, 2.5));
    add("control", "control_contact", periodicContacts(ContactClass::kControlContact, duration_s, 0.15, 0.8, 12.0, 2.3));
    add("collision", "collision", periodicContacts(ContactClass::kCollision, duration_s, 0.01, 0.3, 25.0, 1.8));
  }
  return out;
}

/// Labelling inputs for `recs`, each with the reference its metadata names (if among `recs`).
inline std::vector<trainer::LabellingInput> labellingInputs(std::vector<NamedRecording>& recs) {
  std::vector<trainer::LabellingInput> inputs;
  for (auto& r : recs) inputs.push_back({r.name, &r.recording, nullptr});
  for (auto& in : inputs) {
    const auto ref = in.recording->meta("reference");
    if (!ref) continue;
    for (auto& r : recs) {
      if (r.name == *ref) in.reference = &r.recording;
    }
  }
  return inputs;
}

/// A fast training spec for trainerCollection(): a training takes about a second.
inline trainer::TrainingSpec smallSpec(DetectionMethod m) {
  trainer::TrainingSpec s;
  s.method = m;
  s.features.window = 40;
  s.features.lag = 5;
  s.stride = 6;
  s.merge_gap = 10;
  s.folds = 3;
  s.log2_c = {1, 5};
  s.log2_gamma = {-7, -3};
  s.threads = 2;
  s.split = std::nullopt;  // every recording
  return s;
}

/// Records progress and log lines; cancels after `cancel_after` progress calls (0 = never).
class RecordingControl final : public trainer::JobControl {
 public:
  explicit RecordingControl(int cancel_after = 0) : cancel_after_(cancel_after) {}
  void progress(double fraction, const std::string& stage) override {
    std::lock_guard lock(mutex_);
    fractions.push_back(fraction);
    stages.push_back(stage);
  }
  void log(const std::string& line) override {
    std::lock_guard lock(mutex_);
    lines.push_back(line);
  }
  bool cancelled() const override {
    std::lock_guard lock(mutex_);
    return cancel_after_ > 0 && static_cast<int>(fractions.size()) >= cancel_after_;
  }
  std::vector<double> fractions;
  std::vector<std::string> stages;
  std::vector<std::string> lines;

 private:
  int cancel_after_;
  mutable std::mutex mutex_;
};

}  // namespace cep::test
