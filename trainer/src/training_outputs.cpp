// Phase 5 of train(): what a training leaves behind, the model artifact, the registry's
// params / metrics / analysis JSON, and the self-contained HTML report.

#include <chrono>
#include <ctime>
#include <iomanip>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cep/core/contact_class.hpp"
#include "cep/core/motion_features.hpp"
#include "training_phases.hpp"

namespace cep::trainer::detail {
namespace {

using nlohmann::json;

std::string utcNow() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  std::ostringstream s;
  s << std::put_time(&tm, "%Y-%m-%dT%H:%M:%SZ");
  return s.str();
}

// --- Registry JSON --------------------------------------------------------------------------

json cvJson(const CvSummary& s) {
  json classes = json::array();
  json recall = json::object();
  for (std::size_t i = 0; i < s.classes.size(); ++i) {
    classes.push_back(className(s.classes[i]));
    std::size_t row = 0;
    for (auto v : s.confusion[i]) row += v;
    recall[className(s.classes[i])] =
        row == 0 ? 0.0 : static_cast<double>(s.confusion[i][i]) / static_cast<double>(row);
  }
  return {{"kind", std::string(toString(s.kind))},
          {"folds", s.folds},
          {"log2_c", s.log2_c},
          {"log2_gamma", s.log2_gamma},
          {"classes", classes},
          {"confusion", s.confusion},
          {"accuracy", s.accuracy},
          {"mean_recall", s.mean_recall},
          {"recall", recall}};
}

json gridJson(const GridResult& g, CvKind kind, std::span<const int> scored) {
  json acc = json::array();
  json recall = json::array();
  for (std::size_t i = 0; i < g.log2_c.size(); ++i) {
    json ar = json::array(), rr = json::array();
    for (std::size_t j = 0; j < g.log2_gamma.size(); ++j) {
      const GridCell& c = g.cells[i * g.log2_gamma.size() + j];
      ar.push_back(c.confusion.accuracy());
      rr.push_back(c.confusion.meanRecall(scored));
    }
    acc.push_back(ar);
    recall.push_back(rr);
  }
  return {{"kind", std::string(toString(kind))},
          {"log2_c", g.log2_c},
          {"log2_gamma", g.log2_gamma},
          {"accuracy", acc},
          {"mean_recall", recall},
          {"best", {{"log2_c", g.bestCell().log2_c}, {"log2_gamma", g.bestCell().log2_gamma}}}};
}

/// The spec, the chosen cell and what the model was fitted with.
std::string paramsJson(const TrainingSpec& spec, const Prepared& prep, const LabelledData& labelled,
                       const ParameterSelection& sel) {
  json params = json::parse(toJson(spec));
  params.erase("reviewed_segments_csv");
  params["reviewed_segments"] = !spec.reviewed_segments_csv.empty();
  params["c"] = std::exp2(sel.best().log2_c);
  params["gamma"] = std::exp2(sel.best().log2_gamma);
  params["log2_c_chosen"] = sel.best().log2_c;
  params["log2_gamma_chosen"] = sel.best().log2_gamma;
  params["sample_rate_hz"] = prep.sample_rate_hz;
  if (labelled.labelling.dbm) params["dbm_threshold"] = labelled.labelling.dbm->threshold();
  return params.dump();
}

json windowsJson(const TrainingOutcome& out) {
  json windows = json::object();
  for (std::size_t c = 0; c < kContactClassCount; ++c) {
    if (out.windows_per_class[c] != 0) windows[std::string(toString(kAllContactClasses[c]))] = out.windows_per_class[c];
  }
  return windows;
}

/// Both CVs, the grids, the counts per class and recording, the timings.
std::string metricsJson(const TrainingSpec& spec, const LabelledData& labelled, const ParameterSelection& sel,
                        const TrainingOutcome& out) {
  json per_recording = json::array();
  for (const auto& lr : labelled.labelling.recordings) {
    per_recording.push_back({{"name", lr.name},
                             {"class", lr.recording_class ? std::string(toString(*lr.recording_class)) : "mixed"},
                             {"events", lr.events.size()},
                             {"windows", lr.windows},
                             {"note", lr.note}});
  }
  json selection_classes = json::array();
  for (int c : sel.scored) selection_classes.push_back(className(c));
  json metrics = {{"cv",
                   {{std::string(toString(out.selected.kind)), cvJson(out.selected)},
                    {std::string(toString(out.other.kind)), cvJson(out.other)}}},
                  {"selected_by", std::string(toString(spec.select_by))},
                  {"grid", json::array({gridJson(sel.grid, spec.select_by, sel.scored)})},
                  {"selection_classes", selection_classes},
                  {"windows", windowsJson(out)},
                  {"windows_total", labelled.labelling.set.size()},
                  {"support_vectors", out.support_vectors},
                  {"recordings", per_recording},
                  {"seconds",
                   {{"labelling", out.seconds_labelling},
                    {"cv", out.seconds_cv},
                    {"fit", out.seconds_fit},
                    {"analysis", out.seconds_analysis}}}};
  if (spec.full_grid_both) metrics["grid"].push_back(gridJson(sel.other, sel.other_kind, sel.scored));
  if (labelled.labelling.dbm) metrics["dbm_threshold"] = labelled.labelling.dbm->threshold();
  return metrics.dump();
}

// --- Artifact -------------------------------------------------------------------------------

ModelArtifact artifactOf(const TrainingSpec& spec, const Prepared& prep, const LabelledData& labelled,
                         const ParameterSelection& sel, const SvmModel& svm, const TrainingOutcome& out) {
  ModelArtifact a;
  a.method = spec.method;
  a.features = spec.features;
  a.features.sample_rate_hz = prep.sample_rate_hz;
  a.channels = prep.channels;
  a.feature_names = classifierFeatureNames(prep.channels, spec.motion_features);
  a.motion_features = spec.motion_features;
  a.normalizer = sel.normalizer;
  a.tbm = labelled.labelling.tbm;
  a.dbm = labelled.labelling.dbm;
  a.merge_gap = spec.merge_gap;
  a.classifier_input = spec.classifier_input;
  a.svm = svm.data();
  a.info = {{"created_by", "cep-trainer"},
            {"created_at", utcNow()},
            {"training_recordings", std::to_string(prep.inputs.size())},
            {"training_windows", std::to_string(labelled.labelling.set.size())},
            {"log2_c", fixed(sel.best().log2_c, 3)},
            {"log2_gamma", fixed(sel.best().log2_gamma, 3)},
            {"cv_" + std::string(toString(out.selected.kind)) + "_mean_recall", fixed(out.selected.mean_recall, 6)},
            {"cv_" + std::string(toString(out.other.kind)) + "_mean_recall", fixed(out.other.mean_recall, 6)}};
  a.validate();
  return a;
}

// --- Report ---------------------------------------------------------------------------------

/// Thesis 10-fold CV diagonal (SPEC §8) by class id, for the report.
std::map<int, double> thesisDiagonal(DetectionMethod m) {
  using C = ContactClass;
  if (m == DetectionMethod::kTbm) {
    return {{static_cast<int>(C::kNone), 99.92},
            {static_cast<int>(C::kTaskContact), 99.43},
            {static_cast<int>(C::kControlContact), 99.98},
            {static_cast<int>(C::kCollision), 100.0}};
  }
  return {{static_cast<int>(C::kNone), 99.91},
          {static_cast<int>(C::kControlContact), 99.65},
          {static_cast<int>(C::kCollision), 99.98}};
}

ConfusionReport confusionReport(const std::string& title, const CvSummary& s, DetectionMethod m, bool with_thesis) {
  ConfusionReport r;
  r.title = title;
  const auto thesis = thesisDiagonal(m);
  for (std::size_t i = 0; i < s.classes.size(); ++i) {
    r.classes.push_back(className(s.classes[i]));
    const auto it = thesis.find(s.classes[i]);
    r.reference_diagonal_percent.push_back(with_thesis && it != thesis.end() ? std::optional(it->second)
                                                                             : std::nullopt);
  }
  r.counts = s.confusion;
  if (with_thesis) r.reference_label = "thesis 10-fold CV (SPEC §8)";
  return r;
}

GridReport gridReport(const std::string& title, const GridResult& g, std::span<const int> scored) {
  GridReport r;
  r.title = title;
  r.log2_c = g.log2_c;
  r.log2_gamma = g.log2_gamma;
  for (std::size_t i = 0; i < g.log2_c.size(); ++i) {
    std::vector<double> row;
    for (std::size_t j = 0; j < g.log2_gamma.size(); ++j)
      row.push_back(g.cells[i * g.log2_gamma.size() + j].confusion.meanRecall(scored));
    r.accuracy.push_back(row);
  }
  r.metric = "mean class recall";
  r.best_c = g.best / g.log2_gamma.size();
  r.best_gamma = g.best % g.log2_gamma.size();
  return r;
}

/// The report's summary table: method, creation, features, the chosen cell, timings.
std::vector<std::pair<std::string, std::string>> reportSummary(const TrainingSpec& spec, const Prepared& prep,
                                                               const LabelledData& labelled,
                                                               const ParameterSelection& sel,
                                                               const TrainingOutcome& out) {
  const GridCell& best = sel.best();
  std::vector<std::pair<std::string, std::string>> summary = {
      {"method", std::string(toString(spec.method))},
      {"created", out.artifact.info[1].second},
      {"window N / kappa / omega_max", std::to_string(spec.features.window) + " / " +
                                           std::to_string(spec.features.lag) + " / " +
                                           fixed(spec.features.omega_max_hz, 0) + " Hz"},
      {"C (log2)", fixed(std::exp2(best.log2_c), 4) + " (" + fixed(best.log2_c, 1) + ")"},
      {"gamma (log2)", fixed(std::exp2(best.log2_gamma), 6) + " (" + fixed(best.log2_gamma, 1) + ")"},
      {"selected by", std::string(toString(spec.select_by)) + " " + std::to_string(spec.folds) +
                          "-fold CV, mean recall over " + sel.scored_names},
      {"support vectors", std::to_string(out.support_vectors)},
      {"channels", std::to_string(prep.channels.columnNames().size()) + " columns, " +
                       std::to_string(out.artifact.feature_names.size()) + " features"},
      {"training time", fixed(out.seconds_labelling + out.seconds_cv + out.seconds_fit, 1) + " s (labelling " +
                            fixed(out.seconds_labelling, 1) + ", CV " + fixed(out.seconds_cv, 1) + ", fit " +
                            fixed(out.seconds_fit, 1) + ")"}};
  if (spec.method == DetectionMethod::kTbm) summary.emplace_back("TBM k", fixed(spec.tbm_k, 2) + " sigma");
  if (labelled.labelling.dbm) summary.emplace_back("DBM threshold", fixed(labelled.labelling.dbm->threshold(), 3));
  return summary;
}

std::string reportHtml(const TrainingSpec& spec, const Prepared& prep, const LabelledData& labelled,
                       const ParameterSelection& sel, const Analyses& analyses, const TrainingOutcome& out) {
  ReportInput ri;
  ri.title = "CEP contact type classifier (" + std::string(toString(spec.method)) + ")";
  ri.summary = reportSummary(spec, prep, labelled, sel, out);
  ri.dataset = {{"recordings", std::to_string(prep.inputs.size()) + " (" + std::to_string(labelled.used_recordings) +
                                   " gave windows)"},
                {"windows", std::to_string(out.windows) + " (stride " + std::to_string(spec.stride) + ")"}};
  for (std::size_t c = 0; c < kContactClassCount; ++c) {
    if (out.windows_per_class[c] != 0) {
      ri.dataset.emplace_back("windows " + std::string(toString(kAllContactClasses[c])),
                              std::to_string(out.windows_per_class[c]));
    }
  }
  const CvSummary& random_cv = out.selected.kind == CvKind::kRandomWindows ? out.selected : out.other;
  const CvSummary& grouped_cv = out.selected.kind == CvKind::kGroupedByRecording ? out.selected : out.other;
  const std::string k = std::to_string(spec.folds);
  ri.confusions.push_back(confusionReport(k + "-fold CV, random windows (thesis-style)", random_cv, spec.method, true));
  ri.confusions.push_back(
      confusionReport(k + "-fold CV grouped by recording (honest)", grouped_cv, spec.method, false));
  ri.grids.push_back(
      gridReport(std::string(toString(spec.select_by)) + " CV: mean class recall", sel.grid, sel.scored));
  if (spec.full_grid_both) {
    ri.grids.push_back(
        gridReport(std::string(toString(sel.other_kind)) + " CV: mean class recall", sel.other, sel.scored));
  }
  ri.sweeps = analyses.sweeps;
  ri.rankings = analyses.rankings;
  ri.notes.push_back(
      "Random-window CV puts overlapping neighbouring windows of one event into different folds, so it is "
      "optimistic (as the thesis' figures); the grouped CV holds out whole recordings and is the honest estimate.");
  ri.notes.push_back("Windows are normalised with the min-max map of the whole training set before cross-validation.");
  if (spec.method != DetectionMethod::kTbm) {
    ri.notes.push_back(
        "DBM/HYBRID: events come from changepoints of the distance with K = 2 x contacts. Against a reference run that "
        "contains the task's own contacts (thesis §2.2) K = 2 x interactions (the human contact events) and "
        "task-contact "
        "windows are trained as none; task-contact recordings whose reference is a free-air run are not used.");
  }
  return renderReportHtml(ri);
}

}  // namespace

void writeOutputs(const TrainingSpec& spec, const Prepared& prep, const LabelledData& labelled,
                  const ParameterSelection& sel, const SvmModel& svm, const Analyses& analyses, Phases& phases,
                  TrainingOutcome& out) {
  out.analysis_json = analyses.json.dump();
  out.artifact = artifactOf(spec, prep, labelled, sel, svm, out);
  out.params_json = paramsJson(spec, prep, labelled, sel);
  out.metrics_json = metricsJson(spec, labelled, sel, out);
  phases.report("report", 0.0, "report");
  out.report_html = reportHtml(spec, prep, labelled, sel, analyses, out);
  phases.report("report", 1.0, "done");
}

}  // namespace cep::trainer::detail
