#include "cep/trainer/training_job.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "cep/core/contact_class.hpp"
#include "cep/core/motion_features.hpp"
#include "cep/core/normalizer.hpp"
#include "cep/core/svm_model.hpp"
#include "cep/trainer/cross_validation.hpp"
#include "cep/trainer/labelling.hpp"
#include "training_phases.hpp"

namespace cep::trainer {
namespace detail {

std::string fixed(double v, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

std::string className(int id) {
  const auto c = contactClassFromId(id);
  return c ? std::string(toString(*c)) : "class " + std::to_string(id);
}

Phases::Phases(JobControl& control, const std::vector<std::pair<std::string, double>>& weights) : control_(control) {
  double total = 0.0;
  for (const auto& [name, w] : weights) total += w;
  double at = 0.0;
  for (const auto& [name, w] : weights) {
    spans_[name] = {at / total, w / total};
    at += w;
  }
}

void Phases::report(const std::string& phase, double fraction, const std::string& stage) {
  const auto it = spans_.find(phase);
  const auto [begin, width] = it == spans_.end() ? std::pair(0.0, 0.0) : it->second;
  std::lock_guard lock(mutex_);
  const double overall = std::clamp(begin + width * std::clamp(fraction, 0.0, 1.0), 0.0, 1.0);
  last_ = std::max(last_, overall);  // never report progress going backwards
  control_.progress(last_, stage);
}

void Phases::checkCancelled() const {
  if (control_.cancelled()) throw JobCancelled("training job cancelled");
}

namespace {

ChannelSet commonChannels(std::span<const TrainingRecording> recs) {
  ChannelSet c = ChannelSet::all();
  for (const auto& r : recs) c = c.common(r.recording->channels);
  return c;
}

std::vector<int> classIdsOf(const TrainingSet& set) {
  std::set<int> ids(set.y.begin(), set.y.end());
  return {ids.begin(), ids.end()};
}

CvSummary summaryOf(CvKind kind, int folds, const GridCell& cell, std::span<const int> scored) {
  CvSummary s;
  s.kind = kind;
  s.folds = folds;
  s.log2_c = cell.log2_c;
  s.log2_gamma = cell.log2_gamma;
  s.classes = cell.confusion.classes;
  s.confusion = cell.confusion.counts;
  s.accuracy = cell.confusion.accuracy();
  s.mean_recall = cell.confusion.meanRecall(scored);
  return s;
}

/// The reference run `in` names, when labelling needs it: among the recordings, else an error
/// for DBM and HYBRID, whose contact recordings are compared with it (a task-contact recording
/// without it is skipped there, and TBM needs no reference).
void findReference(const TrainingSpec& spec, const TrainingRecording& r,
                   const std::map<std::string, const Recording*>& by_name, LabellingInput& in) {
  const auto ref = r.recording->meta("reference");
  if (!ref || ref->empty()) return;
  const auto it = by_name.find(*ref);
  if (it != by_name.end()) {
    in.reference = it->second;
  } else if (spec.method != DetectionMethod::kTbm && r.recording->kind() != RecordingKind::kTaskContact) {
    throw InvalidArgument("train: recording '" + r.name + "' names reference '" + *ref +
                          "', which is not among the training recordings");
  }
}

/// HYBRID runs the DBM classifier; its TBM detector is fitted on the free-air runs alongside.
ThresholdDetector hybridThresholds(const TrainingSpec& spec, const Prepared& prep) {
  std::vector<Recording> free_air;
  for (const auto& in : prep.inputs) {
    if (in.recording->isFreeAir()) free_air.push_back(*in.recording);
  }
  return ThresholdDetector::fit(free_air, spec.tbm_k);
}

}  // namespace

Prepared prepare(const TrainingSpec& spec, std::span<const TrainingRecording> recordings) {
  if (recordings.empty()) throw InvalidArgument("train: no recordings");
  Prepared p;
  std::map<std::string, const Recording*> by_name;
  for (const auto& r : recordings) {
    if (r.recording == nullptr) throw InvalidArgument("train: recording '" + r.name + "' has no content");
    if (!by_name.emplace(r.name, r.recording).second)
      throw InvalidArgument("train: two recordings named '" + r.name + "'");
  }
  p.sample_rate_hz = recordings.front().recording->sampleRateHz();
  for (const auto& r : recordings) {
    const double rate = r.recording->sampleRateHz();
    if (std::abs(rate - p.sample_rate_hz) > 0.01 * p.sample_rate_hz) {
      throw InvalidArgument("train: recording '" + r.name + "' has sample rate " + fixed(rate, 3) + " Hz, '" +
                            recordings.front().name + "' has " + fixed(p.sample_rate_hz, 3) +
                            " Hz; one model needs one rate");
    }
  }
  p.channels = commonChannels(recordings);
  if (p.channels.sensorCount() == 0)
    throw InvalidArgument("train: the recordings share no sensor channel (tau_ext, w)");
  for (const auto& r : recordings) {
    LabellingInput in{r.name, r.recording, nullptr};
    findReference(spec, r, by_name, in);
    p.inputs.push_back(in);
  }
  return p;
}

// The classifier's normaliser: min-max over the training windows (SPEC §4), with the
// planned-motion features, the last few of hundreds, weighed up so the kernel does not drown them.
Normalizer classifierNormalizer(const TrainingSpec& spec, const FeatureMatrix& x) {
  const Normalizer n = Normalizer::fit(x);
  return spec.motion_features ? n.weighted(n.size() - kMotionFeatureCount, spec.motion_weight) : n;
}

LabellingConfig labellingConfig(const TrainingSpec& spec, const Prepared& p, const FeatureConfig& features) {
  LabellingConfig lc;
  // HYBRID runs the DBM classifier; its TBM detector is fitted alongside (hybridThresholds).
  lc.method = spec.method == DetectionMethod::kHybrid ? DetectionMethod::kDbm : spec.method;
  lc.features = features;
  lc.features.sample_rate_hz = p.sample_rate_hz;
  lc.channels = p.channels;
  lc.tbm_k = spec.tbm_k;
  lc.merge_gap = spec.merge_gap;
  lc.stride = spec.stride;
  lc.min_segment = spec.min_segment;
  lc.dbm_none_factor = spec.dbm_none_factor;
  lc.dbm_threshold_factor = spec.dbm_threshold_factor;
  lc.dbm_repeatability_scales = spec.dbm_repeatability_scales;
  lc.dbm_relative_tolerance = spec.dbm_relative_tolerance;
  lc.train_unlabelled_contact = spec.train_unlabelled_contact;
  lc.contact_horizon_s = spec.contact_horizon_s;
  lc.label_contact_tails = spec.label_contact_tails;
  lc.motion_features = spec.motion_features;
  lc.classifier_input = spec.classifier_input;
  lc.threads = spec.threads;
  if (!spec.reviewed_segments_csv.empty())
    lc.reviewed = parseSegmentsCsv(spec.reviewed_segments_csv, "reviewed segments");
  return lc;
}

SvmParams baseParams(const TrainingSpec& spec, const TrainingSet& set) {
  SvmParams p;
  p.seed = static_cast<unsigned>(spec.seed);
  if (spec.balance_classes) p.class_weights = balancedClassWeights(set.y);
  return p;
}

std::vector<int> foldsFor(CvKind kind, const TrainingSet& set, int folds, std::uint64_t seed) {
  return kind == CvKind::kRandomWindows ? randomFolds(set.y, folds, seed) : groupedFolds(set.y, set.group, folds, seed);
}

LabelledData labelWindows(const TrainingSpec& spec, const Prepared& prep, Phases& phases, TrainingOutcome& out) {
  const auto t0 = Clock::now();
  phases.report("labelling", 0.0, "labelling " + std::to_string(prep.inputs.size()) + " recordings");
  LabelledData d;
  d.labelling = labelRecordings(prep.inputs, labellingConfig(spec, prep, spec.features),
                                [&](std::size_t done, std::size_t total) {
                                  phases.checkCancelled();  // a throw here stops the remaining recordings
                                  phases.report("labelling", static_cast<double>(done) / static_cast<double>(total),
                                                "labelling " + std::to_string(done) + "/" + std::to_string(total));
                                });
  if (spec.method == DetectionMethod::kHybrid) d.labelling.tbm = hybridThresholds(spec, prep);
  for (const auto& w : d.labelling.warnings) phases.control().log("warning: " + w);
  out.seconds_labelling = secondsSince(t0);
  phases.checkCancelled();
  const TrainingSet& set = d.labelling.set;
  d.class_ids = classIdsOf(set);
  if (d.class_ids.size() < 2) {
    throw InvalidArgument("train: the labelled windows hold fewer than two classes (" + std::to_string(set.size()) +
                          " windows); add contact recordings of other kinds or free-air runs");
  }
  out.windows = set.size();
  out.windows_per_class.assign(kContactClassCount, 0);
  for (int y : set.y) ++out.windows_per_class.at(static_cast<std::size_t>(y));
  for (const auto& lr : d.labelling.recordings) {
    d.used_recordings += lr.used ? 1 : 0;
    if (!lr.used && !lr.note.empty()) phases.control().log(lr.name + ": " + lr.note);  // said, never silent
  }
  phases.control().log("labelled " + std::to_string(set.size()) + " windows from " + std::to_string(d.used_recordings) +
                       " of " + std::to_string(prep.inputs.size()) + " recordings in " +
                       fixed(out.seconds_labelling, 1) + " s");
  return d;
}

namespace {

/// Cross-validates cells (lc2 x lg2) of `sel.scaled` with CV kind `kind`, reporting as `phase`.
GridResult runGrid(const TrainingSpec& spec, const TrainingSet& set, const ParameterSelection& sel, CvKind kind,
                   std::span<const double> lc2, std::span<const double> lg2, const std::string& phase, Phases& phases) {
  const std::vector<int> fold = foldsFor(kind, set, spec.folds, spec.seed);
  GridOptions go;
  go.threads = spec.threads;
  go.cancelled = [&] { return phases.control().cancelled(); };
  go.selection_classes = sel.scored;
  go.progress = [&, kind](std::size_t done, std::size_t total) {
    phases.report(phase, static_cast<double>(done) / static_cast<double>(total),
                  std::string(toString(kind)) + " " + std::to_string(spec.folds) + "-fold CV " + std::to_string(done) +
                      "/" + std::to_string(total));
  };
  return gridSearch(sel.scaled, set.y, fold, lc2, lg2, sel.base, go);
}

/// The cell of `grid` at (log2_c, log2_gamma), else its best.
const GridCell& cellAt(const GridResult& grid, const GridCell& at) {
  const GridCell* cell = &grid.bestCell();
  for (const auto& c : grid.cells) {
    if (c.log2_c == at.log2_c && c.log2_gamma == at.log2_gamma) cell = &c;
  }
  return *cell;
}

}  // namespace

ParameterSelection selectParameters(const TrainingSpec& spec, const TrainingSet& set, const std::vector<int>& class_ids,
                                    Phases& phases, TrainingOutcome& out) {
  ParameterSelection sel;
  sel.normalizer = classifierNormalizer(spec, set.x);
  sel.scaled = set.x;
  sel.normalizer.apply(sel.scaled);
  sel.base = baseParams(spec, set);
  // Classes too small to estimate a recall (a handful of windows) do not steer the selection.
  sel.scored =
      classesWithAtLeast(set.y, std::max<std::size_t>(2 * static_cast<std::size_t>(spec.folds), set.size() / 50));
  if (sel.scored.size() < 2) sel.scored = class_ids;  // tiny data: every class counts
  for (int c : sel.scored) sel.scored_names += (sel.scored_names.empty() ? "" : ", ") + className(c);
  phases.control().log("selection metric: mean recall over " + sel.scored_names);
  sel.other_kind = spec.select_by == CvKind::kGroupedByRecording ? CvKind::kRandomWindows : CvKind::kGroupedByRecording;
  const auto t0 = Clock::now();
  sel.grid = runGrid(spec, set, sel, spec.select_by, spec.log2_c, spec.log2_gamma, "cv", phases);
  const double best_c[] = {sel.best().log2_c};
  const double best_g[] = {sel.best().log2_gamma};
  sel.other = spec.full_grid_both
                  ? runGrid(spec, set, sel, sel.other_kind, spec.log2_c, spec.log2_gamma, "cv_other", phases)
                  : runGrid(spec, set, sel, sel.other_kind, best_c, best_g, "cv_other", phases);
  out.seconds_cv = secondsSince(t0);
  out.selected = summaryOf(spec.select_by, spec.folds, sel.best(), sel.scored);
  out.other = summaryOf(sel.other_kind, spec.folds, cellAt(sel.other, sel.best()), sel.scored);
  phases.control().log(
      "CV (" + std::string(toString(spec.select_by)) + ", " + std::to_string(spec.folds) + "-fold, " +
      std::to_string(sel.grid.cells.size()) + " cells) picked log2 C = " + fixed(sel.best().log2_c, 1) +
      ", log2 gamma = " + fixed(sel.best().log2_gamma, 1) + ": mean recall " +
      fixed(100 * out.selected.mean_recall, 2) + " %; " + std::string(toString(sel.other_kind)) +
      " CV there: " + fixed(100 * out.other.mean_recall, 2) + " % (" + fixed(out.seconds_cv, 1) + " s)");
  phases.checkCancelled();
  return sel;
}

SvmModel fitFinal(const ParameterSelection& sel, const TrainingSet& set, Phases& phases, TrainingOutcome& out) {
  const auto t0 = Clock::now();
  phases.report("fit", 0.0, "final fit");
  SvmParams params = sel.base;
  params.c = std::exp2(sel.best().log2_c);
  params.gamma = std::exp2(sel.best().log2_gamma);
  params.probability = true;
  SvmModel svm = SvmModel::train(sel.scaled, set.y, params);
  out.seconds_fit = secondsSince(t0);
  out.support_vectors = svm.supportVectorCount();
  phases.report("fit", 1.0, "final fit done");
  phases.checkCancelled();
  return svm;
}

}  // namespace detail

namespace {

using detail::fixed;
using nlohmann::json;

}  // namespace

TrainingOutcome train(const TrainingSpec& spec, std::span<const TrainingRecording> recordings, JobControl& control) {
  spec.validate();
  detail::Phases phases(control, {{"labelling", 1.0},
                                  {"cv", 8.0},
                                  {"cv_other", spec.full_grid_both ? 8.0 : 1.0},
                                  {"fit", 0.5},
                                  {"analysis", spec.analysis ? 6.0 : 0.0},
                                  {"report", 0.1}});
  TrainingOutcome out;
  const detail::Prepared prep = detail::prepare(spec, recordings);
  for (const auto& r : recordings) {
    if (r.id != 0) out.recording_ids.push_back(r.id);
  }
  const detail::LabelledData labelled = detail::labelWindows(spec, prep, phases, out);
  const TrainingSet& set = labelled.labelling.set;
  const detail::ParameterSelection sel = detail::selectParameters(spec, set, labelled.class_ids, phases, out);
  const SvmModel svm = detail::fitFinal(sel, set, phases, out);
  const detail::Analyses analyses = detail::runAnalyses(spec, prep, sel, set, phases, out);
  detail::writeOutputs(spec, prep, labelled, sel, svm, analyses, phases, out);
  return out;
}

namespace {

/// Ends a job that may already have been ended elsewhere (another process cancelled it, a
/// restart marked it interrupted): never throws, so the caller's error path stays intact.
void endJob(registry::Registry& registry, std::int64_t job_id, registry::JobState state, const std::string& reason) {
  try {
    registry.finishJobIfActive(job_id, state, reason);
  } catch (const std::exception&) {
    // The job row could not be updated (it ended meanwhile, or the database is busy); the
    // next trainer start marks a job left running as interrupted.
  }
}

/// Grouped-CV mean recall stored with a model, if any.
std::optional<double> groupedRecall(const std::string& metrics_json) {
  const json m = json::parse(metrics_json, nullptr, false);
  if (m.is_discarded()) return std::nullopt;
  const auto* v = m.contains("cv") && m["cv"].contains("grouped") ? &m["cv"]["grouped"] : nullptr;
  if (v == nullptr || !v->contains("mean_recall") || !(*v)["mean_recall"].is_number()) return std::nullopt;
  return (*v)["mean_recall"].get<double>();
}

void throwIfCancelled(const JobControl& control) {
  if (control.cancelled()) throw JobCancelled("training job cancelled");
}

/// The registry row of a trained model (no activation decided yet).
registry::NewModel newModelOf(const TrainingSpec& spec, const TrainingOutcome& outcome, std::int64_t job_id) {
  registry::NewModel nm;
  nm.method = std::string(toString(spec.method));
  nm.params_json = outcome.params_json;
  for (const auto& c : outcome.artifact.channels.columnNames()) nm.channels += (nm.channels.empty() ? "" : ",") + c;
  nm.training_recordings = outcome.recording_ids;
  nm.metrics_json = outcome.metrics_json;
  nm.analysis_json = outcome.analysis_json;
  nm.artifact = serializeArtifact(outcome.artifact);
  nm.report_html = outcome.report_html;
  nm.job_id = job_id;
  return nm;
}

double groupedMeanRecall(const TrainingOutcome& outcome) {
  return outcome.selected.kind == CvKind::kGroupedByRecording ? outcome.selected.mean_recall
                                                              : outcome.other.mean_recall;
}

/// The quality gate: the hold reason of a model below the floor, "" above it.
std::string holdReason(const TrainingOutcome& outcome, double floor) {
  const double mine = groupedMeanRecall(outcome);
  if (mine >= floor) return "";
  return "grouped-CV mean recall " + fixed(100 * mine, 2) + " % is below the quality floor of " +
         fixed(100 * floor, 2) + " %";
}

/// Auto-activation, decided now and carried out inside the publish transaction (only if the
/// active model is still the one compared), so the job's final state comes last. Sets
/// nm.activate when the new model wins; returns the decision for the job log ("" = not asked).
std::string decideActivation(const registry::Registry& registry, const TrainingSpec& spec,
                             const TrainingOutcome& outcome, registry::NewModel& nm) {
  if (!spec.auto_activate_margin) return "";
  if (!nm.hold_reason.empty()) return "not activated: held (" + nm.hold_reason + ")";
  const auto active_before = registry.activeModel();
  const double mine = groupedMeanRecall(outcome);
  const std::optional<double> theirs = active_before ? groupedRecall(active_before->metrics_json) : std::nullopt;
  if (active_before && active_before->method != nm.method) {
    return "not activated: the active model v" + std::to_string(active_before->version) + " is " +
           active_before->method + ", this one " + nm.method + "; their CV figures are not comparable";
  }
  if (active_before && theirs && mine < *theirs + *spec.auto_activate_margin) {
    return "not activated: grouped CV mean recall " + fixed(100 * mine, 2) + " % does not beat v" +
           std::to_string(active_before->version) + "'s " + fixed(100 * *theirs, 2) + " % by the margin";
  }
  const std::string why = active_before ? "auto: grouped CV mean recall " + fixed(100 * mine, 2) + " % vs " +
                                              (theirs ? fixed(100 * *theirs, 2) + " %" : std::string("unknown")) +
                                              " of v" + std::to_string(active_before->version) + " (margin " +
                                              fixed(100 * *spec.auto_activate_margin, 2) + " points)"
                                        : "auto: first model";
  nm.activate = registry::NewModel::Activation{
      spec.actor, why, active_before ? std::optional<std::int64_t>(active_before->version) : std::nullopt};
  return "activated: " + why;
}

/// Loads, trains and publishes; the job's failure paths are the caller's.
std::int64_t trainAndPublish(registry::Registry& registry, const registry::JobInfo& job, JobControl& control,
                             const RunOptions& options) {
  const TrainingSpec spec = parseTrainingSpec(job.spec_json);
  control.log("spec: " + toJson(spec));
  const std::vector<registry::RecordingInfo> infos = selectRecordings(spec, registry);
  control.log("loading " + std::to_string(infos.size()) + " recordings");
  std::vector<Recording> recs;
  recs.reserve(infos.size());
  for (const auto& info : infos) {
    throwIfCancelled(control);
    recs.push_back(registry.loadRecording(info.id));
  }
  std::vector<TrainingRecording> inputs;
  for (std::size_t i = 0; i < infos.size(); ++i) inputs.push_back({infos[i].id, infos[i].name, &recs[i]});

  const TrainingOutcome outcome = train(spec, inputs, control);
  throwIfCancelled(control);
  registry::NewModel nm = newModelOf(spec, outcome, job.id);
  nm.hold_reason = holdReason(outcome, options.min_grouped_recall);
  if (!nm.hold_reason.empty()) control.log("held: " + nm.hold_reason + "; it stays staged until activated by force");
  const std::string decision = decideActivation(registry, spec, outcome, nm);
  throwIfCancelled(control);
  if (!decision.empty()) control.log(decision);
  control.log("publishing");
  const std::int64_t version = registry.publishModel(nm);
  const auto published = registry.model(version);
  if (nm.activate && published && published->status != registry::ModelStatus::kActive) {
    control.log("the active model changed while publishing; version " + std::to_string(version) + " stays staged");
  }
  return version;
}

}  // namespace

std::optional<std::int64_t> runTrainingJob(registry::Registry& registry, std::int64_t job_id, JobControl& control,
                                           const RunOptions& options) {
  if (!(options.min_grouped_recall >= 0.0 && options.min_grouped_recall <= 1.0)) {
    throw InvalidArgument("training job: min_grouped_recall must be in [0, 1], got " +
                          fixed(options.min_grouped_recall, 3));
  }
  const auto job = registry.job(job_id);
  if (!job) throw registry::NotFoundError("training job " + std::to_string(job_id) + " does not exist");
  if (registry::isFinal(job->state)) return std::nullopt;  // e.g. cancelled while queued
  if (job->state == registry::JobState::kQueued) {
    try {
      registry.startJob(job_id, registry::currentProcessOwner());
    } catch (const registry::ConflictError&) {
      return std::nullopt;  // ended (cancelled) or taken by another trainer since it was read
    }
  }
  try {
    return trainAndPublish(registry, *job, control, options);
  } catch (const JobCancelled& e) {
    const StopRequest stop = control.stopRequest();
    endJob(registry, job_id, stop.state, stop.reason.empty() ? e.what() : stop.reason);
    return std::nullopt;
  } catch (const std::exception& e) {
    endJob(registry, job_id, registry::JobState::kFailed, e.what());
    return std::nullopt;
  }
}

}  // namespace cep::trainer
