#include "cep/trainer/training_job.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <iomanip>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "cep/core/contact_class.hpp"
#include "cep/core/motion_features.hpp"
#include "cep/core/normalizer.hpp"
#include "cep/core/svm_model.hpp"
#include "cep/trainer/cross_validation.hpp"
#include "cep/trainer/feature_ranking.hpp"
#include "cep/trainer/labelling.hpp"
#include "cep/trainer/report.hpp"

namespace cep::trainer {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string utcNow() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  std::ostringstream s;
  s << std::put_time(&tm, "%Y-%m-%dT%H:%M:%SZ");
  return s.str();
}

// --- Spec JSON ------------------------------------------------------------------------------

[[noreturn]] void specError(const std::string& path, const std::string& why) {
  throw InvalidArgument("training spec: " + path + ": " + why);
}

double getNumber(const json& v, const std::string& path) {
  if (!v.is_number()) specError(path, "expected a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) specError(path, "must be finite");
  return d;
}

bool getBool(const json& v, const std::string& path) {
  if (!v.is_boolean()) specError(path, "expected true or false");
  return v.get<bool>();
}

std::size_t getCount(const json& v, const std::string& path) {
  if (!v.is_number_integer() && !v.is_number_unsigned()) specError(path, "expected a non-negative integer");
  const auto i = v.get<long long>();
  if (i < 0) specError(path, "expected a non-negative integer");
  return static_cast<std::size_t>(i);
}

std::vector<double> getNumbers(const json& v, const std::string& path) {
  if (!v.is_array()) specError(path, "expected an array of numbers");
  std::vector<double> out;
  for (std::size_t i = 0; i < v.size(); ++i) out.push_back(getNumber(v[i], path + "[" + std::to_string(i) + "]"));
  return out;
}

// --- Progress plan --------------------------------------------------------------------------

/// Maps each phase's own [0, 1] progress onto the job's overall fraction.
class Phases {
 public:
  Phases(JobControl& control, std::vector<std::pair<std::string, double>> weights) : control_(control) {
    double total = 0.0;
    for (const auto& [name, w] : weights) total += w;
    double at = 0.0;
    for (const auto& [name, w] : weights) {
      spans_[name] = {at / total, w / total};
      at += w;
    }
  }
  void report(const std::string& phase, double fraction, const std::string& stage) {
    const auto it = spans_.find(phase);
    const auto [begin, width] = it == spans_.end() ? std::pair(0.0, 0.0) : it->second;
    std::lock_guard lock(mutex_);
    const double overall = std::clamp(begin + width * std::clamp(fraction, 0.0, 1.0), 0.0, 1.0);
    last_ = std::max(last_, overall);  // never report progress going backwards
    control_.progress(last_, stage);
  }
  void checkCancelled() const {
    if (control_.cancelled()) throw JobCancelled("training job cancelled");
  }
  JobControl& control() { return control_; }

 private:
  JobControl& control_;
  std::map<std::string, std::pair<double, double>> spans_;
  std::mutex mutex_;
  double last_ = 0.0;
};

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

std::string className(int id) {
  const auto c = contactClassFromId(id);
  return c ? std::string(toString(*c)) : "class " + std::to_string(id);
}

json cvJson(const CvSummary& s) {
  json classes = json::array();
  json recall = json::object();
  for (std::size_t i = 0; i < s.classes.size(); ++i) {
    classes.push_back(className(s.classes[i]));
    std::size_t row = 0;
    for (auto v : s.confusion[i]) row += v;
    recall[className(s.classes[i])] = row == 0 ? 0.0 : static_cast<double>(s.confusion[i][i]) / static_cast<double>(row);
  }
  return {{"kind", std::string(toString(s.kind))}, {"folds", s.folds},         {"log2_c", s.log2_c},
          {"log2_gamma", s.log2_gamma},           {"classes", classes},       {"confusion", s.confusion},
          {"accuracy", s.accuracy},               {"mean_recall", s.mean_recall}, {"recall", recall}};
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
  return {{"kind", std::string(toString(kind))}, {"log2_c", g.log2_c}, {"log2_gamma", g.log2_gamma},
          {"accuracy", acc}, {"mean_recall", recall}, {"best", {{"log2_c", g.bestCell().log2_c}, {"log2_gamma", g.bestCell().log2_gamma}}}};
}

/// Thesis 10-fold CV diagonal (SPEC §8) by class id, for the report.
std::map<int, double> thesisDiagonal(DetectionMethod m) {
  using C = ContactClass;
  if (m == DetectionMethod::kTbm) {
    return {{static_cast<int>(C::kNone), 99.92}, {static_cast<int>(C::kTaskContact), 99.43},
            {static_cast<int>(C::kControlContact), 99.98}, {static_cast<int>(C::kCollision), 100.0}};
  }
  return {{static_cast<int>(C::kNone), 99.91}, {static_cast<int>(C::kControlContact), 99.65},
          {static_cast<int>(C::kCollision), 99.98}};
}

ConfusionReport confusionReport(const std::string& title, const CvSummary& s, DetectionMethod m, bool with_thesis) {
  ConfusionReport r;
  r.title = title;
  const auto thesis = thesisDiagonal(m);
  for (std::size_t i = 0; i < s.classes.size(); ++i) {
    r.classes.push_back(className(s.classes[i]));
    const auto it = thesis.find(s.classes[i]);
    r.reference_diagonal_percent.push_back(with_thesis && it != thesis.end() ? std::optional(it->second) : std::nullopt);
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
    for (std::size_t j = 0; j < g.log2_gamma.size(); ++j) row.push_back(g.cells[i * g.log2_gamma.size() + j].confusion.meanRecall(scored));
    r.accuracy.push_back(row);
  }
  r.metric = "mean class recall";
  r.best_c = g.best / g.log2_gamma.size();
  r.best_gamma = g.best % g.log2_gamma.size();
  return r;
}

std::string fixed(double v, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

struct Prepared {
  std::vector<LabellingInput> inputs;
  ChannelSet channels;
  double sample_rate_hz = 0.0;
};

Prepared prepare(const TrainingSpec& spec, std::span<const TrainingRecording> recordings) {
  if (recordings.empty()) throw InvalidArgument("train: no recordings");
  Prepared p;
  std::map<std::string, const Recording*> by_name;
  for (const auto& r : recordings) {
    if (r.recording == nullptr) throw InvalidArgument("train: recording '" + r.name + "' has no content");
    if (!by_name.emplace(r.name, r.recording).second) throw InvalidArgument("train: two recordings named '" + r.name + "'");
  }
  p.sample_rate_hz = recordings.front().recording->sampleRateHz();
  for (const auto& r : recordings) {
    const double rate = r.recording->sampleRateHz();
    if (std::abs(rate - p.sample_rate_hz) > 0.01 * p.sample_rate_hz) {
      throw InvalidArgument("train: recording '" + r.name + "' has sample rate " + fixed(rate, 3) + " Hz, '" +
                            recordings.front().name + "' has " + fixed(p.sample_rate_hz, 3) + " Hz; one model needs one rate");
    }
  }
  p.channels = commonChannels(recordings);
  if (p.channels.sensorCount() == 0) throw InvalidArgument("train: the recordings share no sensor channel (tau_ext, w)");
  for (const auto& r : recordings) {
    LabellingInput in{r.name, r.recording, nullptr};
    if (const auto ref = r.recording->meta("reference"); ref && !ref->empty()) {
      const auto it = by_name.find(*ref);
      if (it != by_name.end()) in.reference = it->second;
      else if (spec.method != DetectionMethod::kTbm && r.recording->meta("kind").value_or("") != "task_contact") {
        throw InvalidArgument("train: recording '" + r.name + "' names reference '" + *ref +
                              "', which is not among the training recordings");
      }
    }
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
  // HYBRID runs the DBM classifier; its TBM detector is fitted alongside (see train()).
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
  if (!spec.reviewed_segments_csv.empty()) lc.reviewed = parseSegmentsCsv(spec.reviewed_segments_csv, "reviewed segments");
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

}  // namespace

std::string_view toString(CvKind k) noexcept { return k == CvKind::kRandomWindows ? "random" : "grouped"; }

std::optional<CvKind> parseCvKind(std::string_view s) noexcept {
  if (s == "random") return CvKind::kRandomWindows;
  if (s == "grouped") return CvKind::kGroupedByRecording;
  return std::nullopt;
}

void TrainingSpec::validate() const {
  FeatureConfig f = features;
  f.validate();
  if (!(tbm_k > 0.0) || !std::isfinite(tbm_k)) throw InvalidArgument("training spec: tbm_k must be a positive number");
  if (stride == 0) throw InvalidArgument("training spec: stride must be at least 1 sample");
  if (min_segment == 0) throw InvalidArgument("training spec: min_segment must be at least 1 sample");
  if (!(dbm_none_factor > 0.0 && dbm_none_factor <= 1.0)) {
    throw InvalidArgument("training spec: dbm_none_factor must be in (0, 1]");
  }
  if (!(dbm_threshold_factor > 0.0 && dbm_threshold_factor <= 10.0)) {
    throw InvalidArgument("training spec: dbm_threshold_factor must be in (0, 10] (1: SPEC §5)");
  }
  if (!(dbm_relative_tolerance >= 0.0 && dbm_relative_tolerance <= 1.0)) {
    throw InvalidArgument("training spec: dbm_relative_tolerance must be in [0, 1] (0: SPEC §5)");
  }
  // Options of the distance-based detector and its classifier, which TBM does not have.
  const auto needsReference = [&](bool used, const std::string& what) {
    if (used && method == DetectionMethod::kTbm) {
      throw InvalidArgument("training spec: " + what + " needs a reference run (method dbm or hybrid, not tbm)");
    }
  };
  needsReference(dbm_relative_tolerance > 0.0, "dbm_relative_tolerance");
  needsReference(dbm_repeatability_scales, "dbm_repeatability_scales");
  needsReference(motion_features, "motion_features");
  if (!(motion_weight >= 1.0 && motion_weight <= 100.0)) {
    throw InvalidArgument("training spec: motion_weight must be in [1, 100]");
  }
  needsReference(classifier_input != ClassifierInput::kSensors,
                 "classifier_input \"" + std::string(toString(classifier_input)) + "\"");
  if (!(contact_horizon_s >= 0.0) || !(contact_horizon_s <= 600.0)) {
    throw InvalidArgument("training spec: contact_horizon_s must be in [0, 600] s (0: the whole event)");
  }
  if (folds < 2 || folds > 100) throw InvalidArgument("training spec: folds must be in [2, 100], got " + std::to_string(folds));
  if (log2_c.empty()) throw InvalidArgument("training spec: log2_c grid is empty");
  if (log2_gamma.empty()) throw InvalidArgument("training spec: log2_gamma grid is empty");
  for (double v : log2_c) {
    if (!std::isfinite(v) || std::abs(v) > 30) throw InvalidArgument("training spec: log2_c values must be in [-30, 30]");
  }
  for (double v : log2_gamma) {
    if (!std::isfinite(v) || std::abs(v) > 30) throw InvalidArgument("training spec: log2_gamma values must be in [-30, 30]");
  }
  if (split != "" && split != "train" && split != "test") {
    throw InvalidArgument("training spec: split must be \"train\", \"test\" or \"\" (all), got \"" + split + "\"");
  }
  if (auto_activate_margin && !std::isfinite(*auto_activate_margin)) {
    throw InvalidArgument("training spec: auto_activate_margin must be finite");
  }
  if (threads > 256) throw InvalidArgument("training spec: threads must be at most 256");
}

TrainingSpec parseTrainingSpec(std::string_view text) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    throw InvalidArgument(std::string("training spec: not valid JSON: ") + e.what());
  }
  if (!j.is_object()) specError("$", "expected a JSON object");
  TrainingSpec s;
  for (const auto& [key, v] : j.items()) {
    const std::string path = "$." + key;
    if (key == "method") {
      if (!v.is_string()) specError(path, "expected \"tbm\", \"dbm\" or \"hybrid\"");
      const auto m = parseDetectionMethod(v.get<std::string>());
      if (!m) specError(path, "unknown method \"" + v.get<std::string>() + "\" (tbm, dbm, hybrid)");
      s.method = *m;
    } else if (key == "window") {
      s.features.window = getCount(v, path);
    } else if (key == "kappa") {
      s.features.lag = getCount(v, path);
    } else if (key == "omega_max_hz") {
      s.features.omega_max_hz = getNumber(v, path);
    } else if (key == "tbm_k") {
      s.tbm_k = getNumber(v, path);
    } else if (key == "merge_gap") {
      s.merge_gap = getCount(v, path);
    } else if (key == "min_segment") {
      s.min_segment = getCount(v, path);
    } else if (key == "dbm_none_factor") {
      s.dbm_none_factor = getNumber(v, path);
    } else if (key == "dbm_threshold_factor") {
      s.dbm_threshold_factor = getNumber(v, path);
    } else if (key == "dbm_relative_tolerance") {
      s.dbm_relative_tolerance = getNumber(v, path);
    } else if (key == "dbm_repeatability_scales") {
      s.dbm_repeatability_scales = getBool(v, path);
    } else if (key == "train_unlabelled_contact") {
      s.train_unlabelled_contact = getBool(v, path);
    } else if (key == "classifier_input") {
      const auto c = v.is_string() ? parseClassifierInput(v.get<std::string>()) : std::nullopt;
      if (!c) specError(path, "expected \"sensors\", \"deviation\" or \"tau_deviation\"");
      s.classifier_input = *c;
    } else if (key == "contact_horizon_s") {
      s.contact_horizon_s = getNumber(v, path);
    } else if (key == "label_contact_tails") {
      s.label_contact_tails = getBool(v, path);
    } else if (key == "motion_features") {
      s.motion_features = getBool(v, path);
    } else if (key == "motion_weight") {
      s.motion_weight = getNumber(v, path);
    } else if (key == "stride") {
      s.stride = getCount(v, path);
    } else if (key == "balance_classes") {
      s.balance_classes = getBool(v, path);
    } else if (key == "folds") {
      s.folds = static_cast<int>(std::min<std::size_t>(getCount(v, path), 1000));
    } else if (key == "log2_c") {
      s.log2_c = getNumbers(v, path);
    } else if (key == "log2_gamma") {
      s.log2_gamma = getNumbers(v, path);
    } else if (key == "select_by") {
      const auto k = v.is_string() ? parseCvKind(v.get<std::string>()) : std::nullopt;
      if (!k) specError(path, "expected \"grouped\" or \"random\"");
      s.select_by = *k;
    } else if (key == "full_grid_both") {
      s.full_grid_both = getBool(v, path);
    } else if (key == "split") {
      if (!v.is_string()) specError(path, "expected a string");
      s.split = v.get<std::string>() == "all" ? "" : v.get<std::string>();
    } else if (key == "recording_ids") {
      if (!v.is_array()) specError(path, "expected an array of recording ids");
      for (std::size_t i = 0; i < v.size(); ++i) {
        s.recording_ids.push_back(static_cast<std::int64_t>(getCount(v[i], path + "[" + std::to_string(i) + "]")));
      }
    } else if (key == "seed") {
      s.seed = static_cast<std::uint64_t>(getCount(v, path));
    } else if (key == "threads") {
      s.threads = static_cast<unsigned>(std::min<std::size_t>(getCount(v, path), 100000));
    } else if (key == "analysis") {
      s.analysis = getBool(v, path);
    } else if (key == "auto_activate_margin") {
      if (!v.is_null()) s.auto_activate_margin = getNumber(v, path);
    } else if (key == "actor") {
      if (!v.is_string()) specError(path, "expected a string");
      s.actor = v.get<std::string>();
    } else if (key == "reviewed_segments_csv") {
      if (!v.is_string()) specError(path, "expected a string");
      s.reviewed_segments_csv = v.get<std::string>();
    } else {
      specError(path, "unknown field");
    }
  }
  s.validate();
  return s;
}

std::string toJson(const TrainingSpec& s, bool pretty) {
  json j = {{"method", std::string(toString(s.method))},
            {"window", s.features.window},
            {"kappa", s.features.lag},
            {"omega_max_hz", s.features.omega_max_hz},
            {"tbm_k", s.tbm_k},
            {"merge_gap", s.merge_gap},
            {"min_segment", s.min_segment},
            {"dbm_none_factor", s.dbm_none_factor},
            {"dbm_threshold_factor", s.dbm_threshold_factor},
            {"dbm_repeatability_scales", s.dbm_repeatability_scales},
            {"dbm_relative_tolerance", s.dbm_relative_tolerance},
            {"train_unlabelled_contact", s.train_unlabelled_contact},
            {"contact_horizon_s", s.contact_horizon_s},
            {"label_contact_tails", s.label_contact_tails},
            {"motion_features", s.motion_features},
            {"motion_weight", s.motion_weight},
            {"classifier_input", std::string(toString(s.classifier_input))},
            {"stride", s.stride},
            {"balance_classes", s.balance_classes},
            {"folds", s.folds},
            {"log2_c", s.log2_c},
            {"log2_gamma", s.log2_gamma},
            {"select_by", std::string(toString(s.select_by))},
            {"full_grid_both", s.full_grid_both},
            {"split", s.split},
            {"recording_ids", s.recording_ids},
            {"seed", s.seed},
            {"threads", s.threads},
            {"analysis", s.analysis},
            {"auto_activate_margin", s.auto_activate_margin ? json(*s.auto_activate_margin) : json(nullptr)},
            {"actor", s.actor},
            {"reviewed_segments_csv", s.reviewed_segments_csv}};
  return pretty ? j.dump(2) : j.dump();
}

TrainingOutcome train(const TrainingSpec& spec, std::span<const TrainingRecording> recordings, JobControl& control) {
  spec.validate();
  Phases phases(control, {{"labelling", 1.0}, {"cv", 8.0}, {"cv_other", spec.full_grid_both ? 8.0 : 1.0},
                          {"fit", 0.5}, {"analysis", spec.analysis ? 6.0 : 0.0}, {"report", 0.1}});
  TrainingOutcome out;
  const Prepared prep = prepare(spec, recordings);
  for (const auto& r : recordings) {
    if (r.id != 0) out.recording_ids.push_back(r.id);
  }

  // 1. Labelling (Alg. 1): detector and windows.
  auto t0 = Clock::now();
  phases.report("labelling", 0.0, "labelling " + std::to_string(prep.inputs.size()) + " recordings");
  const LabellingConfig lc = labellingConfig(spec, prep, spec.features);
  Labelling labelling = labelRecordings(prep.inputs, lc, [&](std::size_t done, std::size_t total) {
    phases.checkCancelled();  // a throw here stops the remaining recordings
    phases.report("labelling", static_cast<double>(done) / static_cast<double>(total),
                  "labelling " + std::to_string(done) + "/" + std::to_string(total));
  });
  if (spec.method == DetectionMethod::kHybrid) {
    std::vector<Recording> free_air;
    for (const auto& in : prep.inputs) {
      if (in.recording->meta("kind").value_or("") == "free_air") free_air.push_back(*in.recording);
    }
    labelling.tbm = ThresholdDetector::fit(free_air, spec.tbm_k);
  }
  for (const auto& w : labelling.warnings) control.log("warning: " + w);
  out.seconds_labelling = secondsSince(t0);
  phases.checkCancelled();
  const TrainingSet& set = labelling.set;
  const std::vector<int> class_ids = classIdsOf(set);
  if (class_ids.size() < 2) {
    throw InvalidArgument("train: the labelled windows hold fewer than two classes (" + std::to_string(set.size()) +
                          " windows); add contact recordings of other kinds or free-air runs");
  }
  out.windows = set.size();
  out.windows_per_class.assign(kContactClassCount, 0);
  for (int y : set.y) ++out.windows_per_class.at(static_cast<std::size_t>(y));
  std::size_t used_recordings = 0;
  for (const auto& lr : labelling.recordings) used_recordings += lr.used ? 1 : 0;
  control.log("labelled " + std::to_string(set.size()) + " windows from " + std::to_string(used_recordings) + " of " +
              std::to_string(prep.inputs.size()) + " recordings in " + fixed(out.seconds_labelling, 1) + " s");

  // 2. Normalise; cross-validate the grid with the selecting CV kind.
  const Normalizer normalizer = classifierNormalizer(spec, set.x);
  FeatureMatrix scaled = set.x;
  normalizer.apply(scaled);
  const SvmParams base = baseParams(spec, set);
  // Classes too small to estimate a recall (a handful of windows) do not steer the selection.
  std::vector<int> scored = classesWithAtLeast(
      set.y, std::max<std::size_t>(2 * static_cast<std::size_t>(spec.folds), set.size() / 50));
  if (scored.size() < 2) scored = class_ids;  // tiny data: every class counts
  std::string scored_names;
  for (int c : scored) scored_names += (scored_names.empty() ? "" : ", ") + className(c);
  control.log("selection metric: mean recall over " + scored_names);
  const CvKind other_kind =
      spec.select_by == CvKind::kGroupedByRecording ? CvKind::kRandomWindows : CvKind::kGroupedByRecording;
  t0 = Clock::now();
  auto cancelled = [&] { return control.cancelled(); };
  auto runGrid = [&](CvKind kind, std::span<const double> lc2, std::span<const double> lg2, const std::string& phase) {
    const std::vector<int> fold = foldsFor(kind, set, spec.folds, spec.seed);
    GridOptions go;
    go.threads = spec.threads;
    go.cancelled = cancelled;
    go.selection_classes = scored;
    go.progress = [&, kind](std::size_t done, std::size_t total) {
      phases.report(phase, static_cast<double>(done) / static_cast<double>(total),
                    std::string(toString(kind)) + " " + std::to_string(spec.folds) + "-fold CV " + std::to_string(done) +
                        "/" + std::to_string(total));
    };
    return gridSearch(scaled, set.y, fold, lc2, lg2, base, go);
  };
  const GridResult grid = runGrid(spec.select_by, spec.log2_c, spec.log2_gamma, "cv");
  const GridCell& best = grid.bestCell();
  const double best_c[] = {best.log2_c};
  const double best_g[] = {best.log2_gamma};
  const GridResult other = spec.full_grid_both ? runGrid(other_kind, spec.log2_c, spec.log2_gamma, "cv_other")
                                               : runGrid(other_kind, best_c, best_g, "cv_other");
  const GridCell* other_cell = &other.bestCell();
  for (const auto& c : other.cells) {
    if (c.log2_c == best.log2_c && c.log2_gamma == best.log2_gamma) other_cell = &c;
  }
  out.seconds_cv = secondsSince(t0);
  out.selected = summaryOf(spec.select_by, spec.folds, best, scored);
  out.other = summaryOf(other_kind, spec.folds, *other_cell, scored);
  control.log("CV (" + std::string(toString(spec.select_by)) + ", " + std::to_string(spec.folds) + "-fold, " +
              std::to_string(grid.cells.size()) + " cells) picked log2 C = " + fixed(best.log2_c, 1) +
              ", log2 gamma = " + fixed(best.log2_gamma, 1) + ": mean recall " + fixed(100 * out.selected.mean_recall, 2) +
              " %; " + std::string(toString(other_kind)) + " CV there: " + fixed(100 * out.other.mean_recall, 2) + " % (" +
              fixed(out.seconds_cv, 1) + " s)");
  phases.checkCancelled();

  // 3. Final fit with Platt probabilities.
  t0 = Clock::now();
  phases.report("fit", 0.0, "final fit");
  SvmParams final_params = base;
  final_params.c = std::exp2(best.log2_c);
  final_params.gamma = std::exp2(best.log2_gamma);
  final_params.probability = true;
  const SvmModel svm = SvmModel::train(scaled, set.y, final_params);
  out.seconds_fit = secondsSince(t0);
  out.support_vectors = svm.supportVectorCount();
  phases.report("fit", 1.0, "final fit done");
  phases.checkCancelled();

  // 4. Analyses (thesis Fig. 3.3, 3.5, 3.6).
  json analysis = json::object();
  std::vector<SweepReport> sweeps;
  std::vector<RankingReport> rankings;
  if (spec.analysis) {
    t0 = Clock::now();
    struct Point {
      std::string parameter;
      double value;
      FeatureConfig config;
    };
    std::vector<Point> points;
    for (std::size_t n : {25, 45, 65, 85, 105, 125}) {
      FeatureConfig f = spec.features;
      f.window = n;
      f.lag = std::min(f.lag, n - 1);
      points.push_back({"N [samples]", static_cast<double>(n), f});
    }
    for (std::size_t k : {2, 5, 10, 15, 20, 30}) {
      FeatureConfig f = spec.features;
      if (k >= f.window) continue;
      f.lag = k;
      points.push_back({"kappa [samples]", static_cast<double>(k), f});
    }
    for (double w : {30.0, 60.0, 110.0, 160.0, 200.0, 240.0}) {
      FeatureConfig f = spec.features;
      if (w > prep.sample_rate_hz / 2) continue;
      f.omega_max_hz = w;
      points.push_back({"omega_max [Hz]", w, f});
    }
    std::map<std::string, SweepReport> by_parameter;
    json sweep_json = json::array();
    const std::size_t steps = points.size() + 2;
    for (std::size_t i = 0; i < points.size(); ++i) {
      phases.checkCancelled();
      const Point& pt = points[i];
      phases.report("analysis", static_cast<double>(i) / static_cast<double>(steps),
                    "sweep " + pt.parameter + " = " + fixed(pt.value, 0));
      double recall = std::nan("");
      double accuracy = std::nan("");
      std::size_t windows = 0;
      std::string error;
      try {
        LabellingConfig slc = labellingConfig(spec, prep, pt.config);
        const Labelling sl = labelRecordings(prep.inputs, slc);
        windows = sl.set.size();
        FeatureMatrix sx = sl.set.x;
        classifierNormalizer(spec, sx).apply(sx);
        const std::vector<int> fold = foldsFor(spec.select_by, sl.set, spec.folds, spec.seed);
        GridOptions go;
        go.threads = spec.threads;
        go.cancelled = cancelled;
        go.selection_classes = scored;
        const GridResult g = gridSearch(sx, sl.set.y, fold, best_c, best_g, baseParams(spec, sl.set), go);
        recall = g.bestCell().confusion.meanRecall(scored);
        accuracy = g.bestCell().confusion.accuracy();
      } catch (const JobCancelled&) {
        throw;
      } catch (const std::exception& e) {
        // One point that cannot be cross-validated (e.g. too few recordings with windows at
        // this N) is recorded as not evaluated; it does not throw the finished model away.
        error = e.what();
        control.log("sweep " + pt.parameter + " = " + fixed(pt.value, 0) + " not evaluated: " + error);
      }
      SweepReport& sr = by_parameter[pt.parameter];
      sr.parameter = pt.parameter;
      sr.metric = "mean class recall";
      sr.values.push_back(pt.value);
      sr.accuracy.push_back(recall);
      if (pt.parameter[0] == 'N') sr.chosen = static_cast<double>(spec.features.window);
      if (pt.parameter[0] == 'k') sr.chosen = static_cast<double>(spec.features.lag);
      if (pt.parameter[0] == 'o') sr.chosen = spec.features.omega_max_hz;
      json point = {{"parameter", pt.parameter}, {"value", pt.value}, {"windows", windows}};
      point["mean_recall"] = std::isnan(recall) ? json(nullptr) : json(recall);
      point["accuracy"] = std::isnan(accuracy) ? json(nullptr) : json(accuracy);
      if (!error.empty()) point["error"] = error;
      sweep_json.push_back(point);
    }
    for (auto& [name, sr] : by_parameter) sweeps.push_back(sr);
    analysis["sweep"] = {{"cv", std::string(toString(spec.select_by))}, {"folds", spec.folds},
                         {"log2_c", best.log2_c}, {"log2_gamma", best.log2_gamma}, {"points", sweep_json}};
    const std::vector<std::string> names = classifierFeatureNames(prep.channels, spec.motion_features);
    phases.report("analysis", static_cast<double>(points.size()) / static_cast<double>(steps), "MRMR ranking");
    const auto mrmr = rankMrmr(scaled, set.y, names);
    phases.checkCancelled();
    phases.report("analysis", static_cast<double>(points.size() + 1) / static_cast<double>(steps), "ReliefF ranking");
    ReliefFOptions ro;
    ro.seed = spec.seed;
    const auto relief = rankReliefF(scaled, set.y, names, ro);
    auto rankingJson = [](const std::vector<FeatureRank>& r) {
      json a = json::array();
      for (const auto& f : r) a.push_back({{"feature", f.name}, {"score", f.score}});
      return a;
    };
    analysis["mrmr"] = rankingJson(mrmr);
    analysis["relieff"] = rankingJson(relief);
    for (const auto& [method, ranks] : {std::pair<std::string, const std::vector<FeatureRank>*>{"MRMR", &mrmr},
                                        std::pair<std::string, const std::vector<FeatureRank>*>{"ReliefF", &relief}}) {
      RankingReport rr;
      rr.method = method;
      for (std::size_t i = 0; i < ranks->size() && i < 25; ++i) rr.features.emplace_back((*ranks)[i].name, (*ranks)[i].score);
      rankings.push_back(rr);
    }
    out.seconds_analysis = secondsSince(t0);
    phases.report("analysis", 1.0, "analysis done");
  }
  out.analysis_json = analysis.dump();

  // 5. Artifact, parameters, metrics.
  ModelArtifact& a = out.artifact;
  a.method = spec.method;
  a.features = spec.features;
  a.features.sample_rate_hz = prep.sample_rate_hz;
  a.channels = prep.channels;
  a.feature_names = classifierFeatureNames(prep.channels, spec.motion_features);
  a.motion_features = spec.motion_features;
  a.normalizer = normalizer;
  a.tbm = labelling.tbm;
  a.dbm = labelling.dbm;
  a.merge_gap = spec.merge_gap;
  a.classifier_input = spec.classifier_input;
  a.svm = svm.data();
  a.info = {{"created_by", "cep-trainer"},
            {"created_at", utcNow()},
            {"training_recordings", std::to_string(prep.inputs.size())},
            {"training_windows", std::to_string(set.size())},
            {"log2_c", fixed(best.log2_c, 3)},
            {"log2_gamma", fixed(best.log2_gamma, 3)},
            {"cv_" + std::string(toString(out.selected.kind)) + "_mean_recall", fixed(out.selected.mean_recall, 6)},
            {"cv_" + std::string(toString(out.other.kind)) + "_mean_recall", fixed(out.other.mean_recall, 6)}};
  a.validate();

  json params = json::parse(toJson(spec));
  params.erase("reviewed_segments_csv");
  params["reviewed_segments"] = !spec.reviewed_segments_csv.empty();
  params["c"] = final_params.c;
  params["gamma"] = final_params.gamma;
  params["log2_c_chosen"] = best.log2_c;
  params["log2_gamma_chosen"] = best.log2_gamma;
  params["sample_rate_hz"] = prep.sample_rate_hz;
  if (labelling.dbm) params["dbm_threshold"] = labelling.dbm->threshold();
  out.params_json = params.dump();

  json per_recording = json::array();
  for (std::size_t i = 0; i < labelling.recordings.size(); ++i) {
    const auto& lr = labelling.recordings[i];
    per_recording.push_back({{"name", lr.name},
                             {"class", lr.recording_class ? std::string(toString(*lr.recording_class)) : "mixed"},
                             {"events", lr.events.size()},
                             {"windows", lr.windows},
                             {"note", lr.note}});
  }
  json windows = json::object();
  for (std::size_t c = 0; c < kContactClassCount; ++c) {
    if (out.windows_per_class[c] != 0) windows[std::string(toString(kAllContactClasses[c]))] = out.windows_per_class[c];
  }
  json metrics = {{"cv", {{std::string(toString(out.selected.kind)), cvJson(out.selected)},
                          {std::string(toString(out.other.kind)), cvJson(out.other)}}},
                  {"selected_by", std::string(toString(spec.select_by))},
                  {"grid", json::array({gridJson(grid, spec.select_by, scored)})},
                  {"selection_classes", [&] {
                     json names = json::array();
                     for (int c : scored) names.push_back(className(c));
                     return names;
                   }()},
                  {"windows", windows},
                  {"windows_total", set.size()},
                  {"support_vectors", out.support_vectors},
                  {"recordings", per_recording},
                  {"seconds", {{"labelling", out.seconds_labelling}, {"cv", out.seconds_cv}, {"fit", out.seconds_fit},
                               {"analysis", out.seconds_analysis}}}};
  if (spec.full_grid_both) metrics["grid"].push_back(gridJson(other, other_kind, scored));
  if (labelling.dbm) metrics["dbm_threshold"] = labelling.dbm->threshold();
  out.metrics_json = metrics.dump();

  // 6. Report.
  phases.report("report", 0.0, "report");
  ReportInput ri;
  ri.title = "CEP contact type classifier (" + std::string(toString(spec.method)) + ")";
  ri.summary = {{"method", std::string(toString(spec.method))},
                {"created", a.info[1].second},
                {"window N / kappa / omega_max", std::to_string(spec.features.window) + " / " +
                                                     std::to_string(spec.features.lag) + " / " +
                                                     fixed(spec.features.omega_max_hz, 0) + " Hz"},
                {"C (log2)", fixed(final_params.c, 4) + " (" + fixed(best.log2_c, 1) + ")"},
                {"gamma (log2)", fixed(final_params.gamma, 6) + " (" + fixed(best.log2_gamma, 1) + ")"},
                {"selected by", std::string(toString(spec.select_by)) + " " + std::to_string(spec.folds) +
                                    "-fold CV, mean recall over " + scored_names},
                {"support vectors", std::to_string(out.support_vectors)},
                {"channels", std::to_string(prep.channels.columnNames().size()) + " columns, " +
                                 std::to_string(a.feature_names.size()) + " features"},
                {"training time", fixed(out.seconds_labelling + out.seconds_cv + out.seconds_fit, 1) + " s (labelling " +
                                      fixed(out.seconds_labelling, 1) + ", CV " + fixed(out.seconds_cv, 1) + ", fit " +
                                      fixed(out.seconds_fit, 1) + ")"}};
  if (spec.method == DetectionMethod::kTbm) ri.summary.emplace_back("TBM k", fixed(spec.tbm_k, 2) + " sigma");
  if (labelling.dbm) ri.summary.emplace_back("DBM threshold", fixed(labelling.dbm->threshold(), 3));
  ri.dataset = {{"recordings", std::to_string(prep.inputs.size()) + " (" + std::to_string(used_recordings) + " gave windows)"},
                {"windows", std::to_string(set.size()) + " (stride " + std::to_string(spec.stride) + ")"}};
  for (std::size_t c = 0; c < kContactClassCount; ++c) {
    if (out.windows_per_class[c] != 0) {
      ri.dataset.emplace_back("windows " + std::string(toString(kAllContactClasses[c])), std::to_string(out.windows_per_class[c]));
    }
  }
  const CvSummary& random_cv = out.selected.kind == CvKind::kRandomWindows ? out.selected : out.other;
  const CvSummary& grouped_cv = out.selected.kind == CvKind::kGroupedByRecording ? out.selected : out.other;
  ri.confusions.push_back(confusionReport(std::to_string(spec.folds) + "-fold CV, random windows (thesis-style)",
                                          random_cv, spec.method, true));
  ri.confusions.push_back(confusionReport(std::to_string(spec.folds) + "-fold CV grouped by recording (honest)",
                                          grouped_cv, spec.method, false));
  ri.grids.push_back(gridReport(std::string(toString(spec.select_by)) + " CV: mean class recall", grid, scored));
  if (spec.full_grid_both) {
    ri.grids.push_back(gridReport(std::string(toString(other_kind)) + " CV: mean class recall", other, scored));
  }
  ri.sweeps = sweeps;
  ri.rankings = rankings;
  ri.notes.push_back(
      "Random-window CV puts overlapping neighbouring windows of one event into different folds, so it is "
      "optimistic (as the thesis' figures); the grouped CV holds out whole recordings and is the honest estimate.");
  ri.notes.push_back("Windows are normalised with the min-max map of the whole training set before cross-validation.");
  if (spec.method != DetectionMethod::kTbm) {
    ri.notes.push_back(
        "DBM/HYBRID: events come from changepoints of the distance with K = 2 x contacts. Against a reference run that "
        "contains the task's own contacts (thesis §2.2) K = 2 x interactions (the human contact events) and task-contact "
        "windows are trained as none; task-contact recordings whose reference is a free-air run are not used.");
  }
  out.report_html = renderReportHtml(ri);
  phases.report("report", 1.0, "done");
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

/// The registry recordings `spec` selects: its recording ids, or those of its split (unassigned
/// ones count as train), plus for DBM and HYBRID the references they name.
std::vector<registry::RecordingInfo> selectRecordings(const registry::Registry& registry, const TrainingSpec& spec) {
  std::vector<registry::RecordingInfo> infos;
  if (!spec.recording_ids.empty()) {
    for (std::int64_t id : spec.recording_ids) {
      const auto info = registry.recording(id);
      if (!info) throw InvalidArgument("train: recording id " + std::to_string(id) + " is not in the registry");
      infos.push_back(*info);
    }
    return infos;
  }
  for (const auto& info : registry.listRecordings()) {
    const std::string_view split = toString(info.split);
    if (spec.split.empty() || split == spec.split || (info.split == Split::kUnassigned && spec.split == "train")) {
      infos.push_back(info);
    }
  }
  // A DBM execution needs its reference even when the reference belongs to the other split.
  if (spec.method != DetectionMethod::kTbm) {
    std::set<std::string> have;
    for (const auto& i : infos) have.insert(i.name);
    const auto selected = infos;
    for (const auto& i : selected) {
      if (i.reference.empty() || have.count(i.reference) != 0) continue;
      if (const auto ref = registry.recordingByName(i.reference)) {
        infos.push_back(*ref);
        have.insert(ref->name);
      }
    }
  }
  if (infos.empty()) throw InvalidArgument("train: the registry has no recordings for split \"" + spec.split + "\"");
  return infos;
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
  const std::vector<registry::RecordingInfo> infos = selectRecordings(registry, spec);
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
