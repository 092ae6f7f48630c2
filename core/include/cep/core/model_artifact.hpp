#pragma once
/// @file
/// The self-describing model artifact: everything a server needs to run a trained
/// contact type classifier, in one versioned, checksummed blob.
///
/// Layout (text, UTF-8):
///   line 1: `CEP-MODEL-ARTIFACT <format> <payload bytes> <sha256 of payload, hex>`
///   then the payload: one JSON object (method, feature config, channel set, feature
///   names, normaliser, detectors, SVM, provenance). Doubles are written with the
///   shortest representation that round-trips, so a load reproduces the model bit for bit.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "cep/core/distance_detector.hpp"
#include "cep/core/feature_extractor.hpp"
#include "cep/core/frame.hpp"
#include "cep/core/normalizer.hpp"
#include "cep/core/svm_model.hpp"
#include "cep/core/threshold_detector.hpp"

namespace cep {

/// Contact event detection method of a model (SPEC §5).
enum class DetectionMethod : std::uint8_t {
  kTbm = 0,     ///< threshold-based; classifier over {none, task, control, collision}
  kDbm = 1,     ///< distance to the task's reference run; classifier over {none, control, collision}
  kHybrid = 2,  ///< TBM flag alone -> task_contact; DBM flag -> the DBM classifier decides
};

/// "tbm", "dbm", "hybrid".
std::string_view toString(DetectionMethod m) noexcept;
/// Parses "tbm", "dbm", "hybrid" (case-sensitive); nullopt otherwise.
std::optional<DetectionMethod> parseDetectionMethod(std::string_view name) noexcept;

/// What the classifier's window features (SPEC §4) are computed from.
enum class ClassifierInput : std::uint8_t {
  kSensors = 0,  ///< the stream's frames as measured (SPEC §4, the thesis)
  /// DBM and HYBRID only (beyond the thesis): the deviation from the task's reference run at
  /// the same trajectory time, tau_ext and w minus the reference's (p, o, q as measured), the
  /// same alignment as the distance d_t (deviationFrame). The task's own dynamics and contacts,
  /// which the reference run contains, cancel; what is left is the interaction.
  kDeviation = 1,
  /// As kDeviation for tau_ext only; the wrist wrench as measured (DBM and HYBRID only).
  kTauDeviation = 2,
};

/// "sensors", "deviation", "tau_deviation".
std::string_view toString(ClassifierInput input) noexcept;
/// Parses "sensors", "deviation", "tau_deviation" (case-sensitive); nullopt otherwise.
std::optional<ClassifierInput> parseClassifierInput(std::string_view name) noexcept;
/// The deviation frame of a classifier input other than kSensors (kTauDeviation: kTorque).
constexpr DeviationOf deviationOf(ClassifierInput input) noexcept {
  return input == ClassifierInput::kTauDeviation ? DeviationOf::kTorque : DeviationOf::kTorqueAndWrench;
}

/// A trained model as a value. The SVM's integer labels are contact class ids (SPEC §1).
struct ModelArtifact {
  /// Version of the artifact format written by this build; loading accepts 1..kFormatVersion.
  static constexpr int kFormatVersion = 1;

  DetectionMethod method = DetectionMethod::kTbm;
  FeatureConfig features;                      ///< N, kappa, omega_max, sample rate
  /// What the window features are computed from; kDeviation and kTauDeviation need a DBM or
  /// HYBRID method.
  /// JSON `classifier_input`, absent in artifacts written before it existed (= kSensors).
  ClassifierInput classifier_input = ClassifierInput::kSensors;
  /// The planned-motion features (motion_features.hpp) follow the window features (beyond
  /// SPEC §4; needs a DBM or HYBRID model, whose reference run gives the plan). Stored only
  /// when true, so artifacts without it read as before.
  bool motion_features = false;
  ChannelSet channels;                         ///< channels the model needs from a stream
  std::vector<std::string> feature_names;      ///< = classifierFeatureNames(channels, motion_features)
  Normalizer normalizer;                       ///< min-max map of the training set
  std::optional<ThresholdDetector> tbm;        ///< present for kTbm and kHybrid
  std::optional<DistanceDetector> dbm;         ///< present for kDbm and kHybrid
  std::size_t merge_gap = 0;                   ///< [samples] gap bridged between flagged runs (offline events)
  SvmModelData svm;                            ///< the RBF C-SVC with Platt probabilities
  /// Free-form provenance (trainer, created_at, C, gamma, CV accuracy, ...), kept in order.
  std::vector<std::pair<std::string, std::string>> info;

  /// Checks internal consistency (names vs channels, sizes of normaliser and SVM, detectors
  /// required by the method, SVM labels are class ids valid for the method). Throws ModelError.
  void validate() const;
  /// Field-by-field equality (detectors compared by their parameters).
  bool operator==(const ModelArtifact& other) const;
};

/// Serialises (after validate()) to the artifact bytes described above.
std::string serializeArtifact(const ModelArtifact& artifact);
/// Parses and validates artifact bytes. Throws ModelError naming `source` and the problem:
/// bad magic, unsupported format version, truncated or extra payload, checksum mismatch,
/// malformed JSON, a missing or ill-typed field (with its JSON path), inconsistent sizes.
ModelArtifact parseArtifact(std::string_view bytes, const std::string& source = "artifact");
/// SHA-256 (hex) of the artifact bytes as stored, for registries and logs.
std::string artifactChecksum(std::string_view bytes);

}  // namespace cep
