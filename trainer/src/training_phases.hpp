#pragma once
// Private to cep::trainer: the phases of train() (training_job.hpp) and what they hand on.
// train() runs label -> select parameters -> final fit -> analyses -> outputs; each phase
// reads the spec and the earlier phases' results and fills its part of the TrainingOutcome.

#include <chrono>
#include <cstddef>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "cep/core/normalizer.hpp"
#include "cep/core/svm_model.hpp"
#include "cep/trainer/cross_validation.hpp"
#include "cep/trainer/labelling.hpp"
#include "cep/trainer/report.hpp"
#include "cep/trainer/training_job.hpp"

namespace cep::trainer::detail {

using Clock = std::chrono::steady_clock;

/// [s] wall clock since t0.
inline double secondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// `v` with `digits` decimals ("3.14").
std::string fixed(double v, int digits);
/// The SPEC §1 name of class `id`, or "class <id>".
std::string className(int id);

/// Maps each phase's own [0, 1] progress onto the job's overall fraction. Thread-safe.
class Phases {
 public:
  Phases(JobControl& control, const std::vector<std::pair<std::string, double>>& weights);
  /// Reports `fraction` of `phase` done; the overall progress never goes backwards.
  void report(const std::string& phase, double fraction, const std::string& stage);
  /// Throws JobCancelled once the job should stop.
  void checkCancelled() const;
  JobControl& control() { return control_; }

 private:
  JobControl& control_;
  std::map<std::string, std::pair<double, double>> spans_;  // phase -> (begin, width)
  std::mutex mutex_;
  double last_ = 0.0;
};

/// The recordings as labelling inputs, with the channels and the sample rate they share.
struct Prepared {
  std::vector<LabellingInput> inputs;
  ChannelSet channels;
  double sample_rate_hz = 0.0;
};

/// Throws InvalidArgument naming the recording: none given, one without content, two of one
/// name, sample rates that differ by over 1 %, no common sensor channel, a DBM reference missing.
Prepared prepare(const TrainingSpec& spec, std::span<const TrainingRecording> recordings);
/// The labelling configuration of `spec` at feature parameters `features`.
LabellingConfig labellingConfig(const TrainingSpec& spec, const Prepared& p, const FeatureConfig& features);
/// The classifier's normaliser fitted to the training windows `x`.
Normalizer classifierNormalizer(const TrainingSpec& spec, const FeatureMatrix& x);
/// SVM parameters of the spec for `set` (seed, class weights), without C and gamma.
SvmParams baseParams(const TrainingSpec& spec, const TrainingSet& set);
/// The fold of every row of `set` for CV kind `kind`.
std::vector<int> foldsFor(CvKind kind, const TrainingSet& set, int folds, std::uint64_t seed);

/// Phase 1: the labelled windows and the detector.
struct LabelledData {
  Labelling labelling;
  std::vector<int> class_ids;       ///< classes present in the windows, ascending
  std::size_t used_recordings = 0;  ///< recordings that gave windows
};

/// Phase 2: the normalised windows and the cross-validations that picked (C, gamma).
struct ParameterSelection {
  Normalizer normalizer;
  FeatureMatrix scaled;      ///< training windows, normalised
  SvmParams base;            ///< everything but C and gamma
  std::vector<int> scored;   ///< classes the selection metric averages over
  std::string scored_names;  ///< their names, comma-separated
  CvKind other_kind = CvKind::kRandomWindows;
  GridResult grid;   ///< the selecting CV (spec.select_by) over the grid
  GridResult other;  ///< the other CV kind: its whole grid or the chosen cell
  const GridCell& best() const { return grid.bestCell(); }
};

/// Phase 4: the sweep and the rankings, as JSON (analysis_json) and for the report.
struct Analyses {
  nlohmann::json json = nlohmann::json::object();
  std::vector<SweepReport> sweeps;
  std::vector<RankingReport> rankings;
};

/// Phase 1: labels the recordings (thesis Alg. 1); fills out.windows, windows_per_class,
/// seconds_labelling. Throws InvalidArgument when the windows hold fewer than two classes.
LabelledData labelWindows(const TrainingSpec& spec, const Prepared& prep, Phases& phases, TrainingOutcome& out);
/// Phase 2: normalises and cross-validates the grid with both CV kinds; fills out.selected,
/// out.other, seconds_cv.
ParameterSelection selectParameters(const TrainingSpec& spec, const TrainingSet& set, const std::vector<int>& class_ids,
                                    Phases& phases, TrainingOutcome& out);
/// Phase 3: the final fit with Platt probabilities at the chosen cell; fills support_vectors, seconds_fit.
SvmModel fitFinal(const ParameterSelection& sel, const TrainingSet& set, Phases& phases, TrainingOutcome& out);
/// Phase 4 (spec.analysis): the sweep of N, kappa, omega_max and the MRMR/ReliefF rankings
/// (training_analysis.cpp); fills seconds_analysis. Without spec.analysis: nothing.
Analyses runAnalyses(const TrainingSpec& spec, const Prepared& prep, const ParameterSelection& sel,
                     const TrainingSet& set, Phases& phases, TrainingOutcome& out);
/// Phase 5: the artifact, params, metrics and analysis JSON and the HTML report (training_outputs.cpp).
void writeOutputs(const TrainingSpec& spec, const Prepared& prep, const LabelledData& labelled,
                  const ParameterSelection& sel, const SvmModel& svm, const Analyses& analyses, Phases& phases,
                  TrainingOutcome& out);

}  // namespace cep::trainer::detail
