// Phase 4 of train(): the analyses of thesis Fig. 3.3, 3.5 and 3.6, a sweep of the feature
// parameters N, kappa and omega_max at the chosen (C, gamma), and the MRMR and ReliefF rankings.

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "cep/core/motion_features.hpp"
#include "cep/trainer/feature_ranking.hpp"
#include "training_phases.hpp"

namespace cep::trainer::detail {
namespace {

using nlohmann::json;

/// The feature parameter a sweep point varies.
enum class SweepParameter : std::uint8_t {
  kWindow = 0,    ///< N [samples]
  kLag = 1,       ///< kappa [samples]
  kOmegaMax = 2,  ///< omega_max [Hz]
};

/// The axis label of the report and the JSON's "parameter".
std::string labelOf(SweepParameter p) {
  switch (p) {
    case SweepParameter::kWindow:
      return "N [samples]";
    case SweepParameter::kLag:
      return "kappa [samples]";
    case SweepParameter::kOmegaMax:
      return "omega_max [Hz]";
  }
  return "unknown";
}

/// The value of `p` the model uses.
double chosenValue(SweepParameter p, const FeatureConfig& f) {
  switch (p) {
    case SweepParameter::kWindow:
      return static_cast<double>(f.window);
    case SweepParameter::kLag:
      return static_cast<double>(f.lag);
    case SweepParameter::kOmegaMax:
      return f.omega_max_hz;
  }
  return std::nan("");
}

struct SweepPoint {
  SweepParameter parameter;
  double value;
  FeatureConfig config;  ///< the spec's features with `parameter` set to `value`
};

/// The thesis' sweep values around the spec's features; kappa values not below N and omega_max
/// values above the Nyquist frequency are left out.
std::vector<SweepPoint> sweepPoints(const FeatureConfig& features, double sample_rate_hz) {
  std::vector<SweepPoint> points;
  for (std::size_t n : {25, 45, 65, 85, 105, 125}) {
    FeatureConfig f = features;
    f.window = n;
    f.lag = std::min(f.lag, n - 1);
    points.push_back({SweepParameter::kWindow, static_cast<double>(n), f});
  }
  for (std::size_t k : {2, 5, 10, 15, 20, 30}) {
    FeatureConfig f = features;
    if (k >= f.window) continue;
    f.lag = k;
    points.push_back({SweepParameter::kLag, static_cast<double>(k), f});
  }
  for (double w : {30.0, 60.0, 110.0, 160.0, 200.0, 240.0}) {
    FeatureConfig f = features;
    if (w > sample_rate_hz / 2) continue;
    f.omega_max_hz = w;
    points.push_back({SweepParameter::kOmegaMax, w, f});
  }
  return points;
}

/// One sweep point, re-labelled and cross-validated at the chosen cell.
struct PointResult {
  double mean_recall = std::nan("");
  double accuracy = std::nan("");
  std::size_t windows = 0;
  std::string error;  ///< why the point was not evaluated, "" when it was
};

PointResult evaluatePoint(const TrainingSpec& spec, const Prepared& prep, const ParameterSelection& sel,
                          const SweepPoint& pt, Phases& phases) {
  PointResult r;
  try {
    const Labelling sl = labelRecordings(prep.inputs, labellingConfig(spec, prep, pt.config));
    r.windows = sl.set.size();
    FeatureMatrix sx = sl.set.x;
    classifierNormalizer(spec, sx).apply(sx);
    const std::vector<int> fold = foldsFor(spec.select_by, sl.set, spec.folds, spec.seed);
    GridOptions go;
    go.threads = spec.threads;
    go.cancelled = [&] { return phases.control().cancelled(); };
    go.selection_classes = sel.scored;
    const double best_c[] = {sel.best().log2_c};
    const double best_g[] = {sel.best().log2_gamma};
    const GridResult g = gridSearch(sx, sl.set.y, fold, best_c, best_g, baseParams(spec, sl.set), go);
    r.mean_recall = g.bestCell().confusion.meanRecall(sel.scored);
    r.accuracy = g.bestCell().confusion.accuracy();
  } catch (const JobCancelled&) {
    throw;
  } catch (const std::exception& e) {
    // One point that cannot be cross-validated (e.g. too few recordings with windows at
    // this N) is recorded as not evaluated; it does not throw the finished model away.
    r.error = e.what();
    phases.control().log("sweep " + labelOf(pt.parameter) + " = " + fixed(pt.value, 0) + " not evaluated: " + r.error);
  }
  return r;
}

/// The sweep: one curve per parameter for the report, every point in `points_json`.
void runSweep(const TrainingSpec& spec, const Prepared& prep, const ParameterSelection& sel,
              const std::vector<SweepPoint>& points, std::size_t steps, Phases& phases, Analyses& a) {
  std::map<SweepParameter, SweepReport> by_parameter;
  json points_json = json::array();
  for (std::size_t i = 0; i < points.size(); ++i) {
    phases.checkCancelled();
    const SweepPoint& pt = points[i];
    const std::string label = labelOf(pt.parameter);
    phases.report("analysis", static_cast<double>(i) / static_cast<double>(steps),
                  "sweep " + label + " = " + fixed(pt.value, 0));
    const PointResult r = evaluatePoint(spec, prep, sel, pt, phases);
    SweepReport& sr = by_parameter[pt.parameter];
    sr.parameter = label;
    sr.metric = "mean class recall";
    sr.values.push_back(pt.value);
    sr.accuracy.push_back(r.mean_recall);
    sr.chosen = chosenValue(pt.parameter, spec.features);
    json point = {{"parameter", label}, {"value", pt.value}, {"windows", r.windows}};
    point["mean_recall"] = std::isnan(r.mean_recall) ? json(nullptr) : json(r.mean_recall);
    point["accuracy"] = std::isnan(r.accuracy) ? json(nullptr) : json(r.accuracy);
    if (!r.error.empty()) point["error"] = r.error;
    points_json.push_back(point);
  }
  for (auto& [parameter, sr] : by_parameter) a.sweeps.push_back(sr);
  a.json["sweep"] = {{"cv", std::string(toString(spec.select_by))},
                     {"folds", spec.folds},
                     {"log2_c", sel.best().log2_c},
                     {"log2_gamma", sel.best().log2_gamma},
                     {"points", points_json}};
}

json rankingJson(const std::vector<FeatureRank>& ranks) {
  json a = json::array();
  for (const auto& f : ranks) a.push_back({{"feature", f.name}, {"score", f.score}});
  return a;
}

RankingReport rankingReport(const std::string& method, const std::vector<FeatureRank>& ranks) {
  RankingReport rr;
  rr.method = method;
  for (std::size_t i = 0; i < ranks.size() && i < 25; ++i) rr.features.emplace_back(ranks[i].name, ranks[i].score);
  return rr;
}

/// MRMR and ReliefF over the training windows, after the sweep's `done` of `steps`.
void runRankings(const TrainingSpec& spec, const Prepared& prep, const ParameterSelection& sel, const TrainingSet& set,
                 std::size_t done, std::size_t steps, Phases& phases, Analyses& a) {
  const std::vector<std::string> names = classifierFeatureNames(prep.channels, spec.motion_features);
  phases.report("analysis", static_cast<double>(done) / static_cast<double>(steps), "MRMR ranking");
  const auto mrmr = rankMrmr(sel.scaled, set.y, names);
  phases.checkCancelled();
  phases.report("analysis", static_cast<double>(done + 1) / static_cast<double>(steps), "ReliefF ranking");
  ReliefFOptions ro;
  ro.seed = spec.seed;
  const auto relief = rankReliefF(sel.scaled, set.y, names, ro);
  a.json["mrmr"] = rankingJson(mrmr);
  a.json["relieff"] = rankingJson(relief);
  a.rankings.push_back(rankingReport("MRMR", mrmr));
  a.rankings.push_back(rankingReport("ReliefF", relief));
}

}  // namespace

Analyses runAnalyses(const TrainingSpec& spec, const Prepared& prep, const ParameterSelection& sel,
                     const TrainingSet& set, Phases& phases, TrainingOutcome& out) {
  Analyses a;
  if (!spec.analysis) return a;
  const auto t0 = Clock::now();
  const std::vector<SweepPoint> points = sweepPoints(spec.features, prep.sample_rate_hz);
  const std::size_t steps = points.size() + 2;  // the points, then the two rankings
  runSweep(spec, prep, sel, points, steps, phases, a);
  runRankings(spec, prep, sel, set, points.size(), steps, phases, a);
  out.seconds_analysis = secondsSince(t0);
  phases.report("analysis", 1.0, "analysis done");
  return a;
}

}  // namespace cep::trainer::detail
