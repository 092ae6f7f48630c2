#include "commands.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <span>
#include <sstream>

#include "cep/core/changepoints.hpp"
#include "cep/core/distance_detector.hpp"
#include "cep/core/error.hpp"
#include "cep/core/number_format.hpp"
#include "cep/core/feature_extractor.hpp"
#include "cep/core/model_artifact.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/core/threshold_detector.hpp"
#include "cep/io/recording_file.hpp"
#include "cep/io/artifact_file.hpp"

namespace cep::cli {
namespace {

std::ofstream openOut(const std::filesystem::path& path) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw Error("cannot write " + path.string());
  return out;
}

std::string trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string_view::npos) return {};
  const auto e = s.find_last_not_of(" \t\r");
  return std::string(s.substr(b, e - b + 1));
}

/// One numeric column, optional header line.
std::vector<double> readSeries(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw Error("cannot open series " + path.string());
  std::vector<double> d;
  std::string line;
  std::size_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line_no == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // UTF-8 byte-order mark
    const std::string cell = trim(line);
    if (cell.empty()) {
      if (in.peek() == std::char_traits<char>::eof()) break;
      throw RecordingError(path.string(), line_no, "empty line in series");
    }
    if (cell.find(',') != std::string::npos) {
      throw RecordingError(path.string(), line_no, "expected one column, found several");
    }
    double v = 0.0;
    auto [ptr, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), v);
    if (ec != std::errc() || ptr != cell.data() + cell.size()) {
      // Only a first line with a name in it is a header; anything else is a malformed number.
      const bool named = std::any_of(cell.begin(), cell.end(), [](unsigned char c) { return std::isalpha(c); });
      if (line_no == 1 && named) continue;
      throw RecordingError(path.string(), line_no, "'" + cell + "' is not a number");
    }
    if (!std::isfinite(v)) throw RecordingError(path.string(), line_no, "value is NaN or infinite");
    d.push_back(v);
  }
  if (d.empty()) throw RecordingError(path.string(), 0, "the series has no values");
  return d;
}

void writeEvents(std::ostream& out, const Recording& r, const std::vector<ContactEvent>& events) {
  out << "event,begin,end,t_begin,t_end,duration_s\n";
  for (std::size_t i = 0; i < events.size(); ++i) {
    const auto& e = events[i];
    const double tb = r.frames[e.begin].t;
    const double te = r.frames[e.end - 1].t;
    out << i + 1 << ',' << e.begin << ',' << e.end << ',' << tb << ',' << te << ',' << (te - tb) << '\n';
  }
}

}  // namespace

int runFeatures(const FeaturesOptions& o, std::ostream& log) {
  const Recording rec = cep::io::readRecordingFile(o.recording);
  FeatureConfig cfg;
  cfg.window = o.window;
  cfg.lag = o.lag;
  cfg.omega_max_hz = o.omega_max_hz;
  cfg.sample_rate_hz = rec.sampleRateHz();
  cfg.validate();
  if (rec.frames.size() < cfg.window) {
    throw InvalidArgument("recording " + o.recording.string() + " has " + std::to_string(rec.frames.size()) +
                          " samples, fewer than one window of " + std::to_string(cfg.window));
  }
  FeatureExtractor fx(cfg, rec.channels);
  std::ofstream out = openOut(o.out);
  std::string line = "t";
  for (const auto& n : fx.names()) line += "," + n;
  out << line << '\n';
  std::size_t rows = 0;
  for (const Frame& f : rec.frames) {
    if (!fx.push(f)) continue;
    line.clear();
    appendShortest(line, f.t);
    for (double v : fx.features()) {
      line += ',';
      appendShortest(line, v);
    }
    out << line << '\n';
    ++rows;
  }
  if (!out) throw Error("write failed for " + o.out.string());
  log << "cep features: " << rows << " rows x " << fx.featureCount() << " features -> " << o.out.string() << '\n';
  return 0;
}

int runChangepoints(const ChangepointsOptions& o, std::ostream& out, std::ostream& log) {
  const std::vector<double> d = readSeries(o.series);
  ChangepointOptions opt;
  opt.min_length = o.min_length;
  const ChangepointResult r = findChangepoints(d, o.count, opt);
  for (std::size_t cp : r.changepoints) out << cp << '\n';
  log << "cep changepoints: " << r.changepoints.size() << " changepoints in " << d.size() << " samples, cost "
      << std::setprecision(12) << r.cost << (r.exact ? " (exact optimum)" : " (best found, not certified exact)")
      << '\n';
  return 0;
}

namespace {

/// What `cep detect` found: events, per-sample flags and (DBM) the distance and its terms.
struct Detection {
  std::vector<ContactEvent> events;
  std::vector<bool> flags;
  std::vector<double> distance;
  std::vector<std::array<double, kDistanceDimCount>> terms;  // --terms: per dimension
};

Detection detectTbm(const DetectOptions& o, const Recording& rec, const std::optional<ModelArtifact>& artifact,
                    const std::vector<Recording>& free_air, std::ostream& log) {
  std::optional<ThresholdDetector> tbm;
  if (artifact && artifact->tbm) {
    tbm = artifact->tbm;
  } else if (!free_air.empty()) {
    tbm = ThresholdDetector::fit(free_air, o.k);
  } else {
    throw InvalidArgument("detect --method tbm needs --model with a threshold detector or --free-air recordings");
  }
  Detection d;
  d.flags = tbm->flags(rec);
  d.events = eventsFromFlags(d.flags, o.merge_gap);
  log << "cep detect: TBM, k = " << tbm->k() << ", " << d.events.size() << " event(s)\n";
  return d;
}

Detection detectDbm(const DetectOptions& o, const Recording& rec, const std::optional<ModelArtifact>& artifact,
                    const std::vector<Recording>& free_air, const std::optional<Recording>& reference,
                    std::ostream& log) {
  if (!reference) throw InvalidArgument("detect --method dbm needs --reference (the task's free-air run)");
  std::optional<DistanceDetector> dbm;
  if (artifact && artifact->dbm) {
    dbm = artifact->dbm;
  } else {
    std::vector<Recording> scale_runs = free_air;
    if (scale_runs.empty()) scale_runs.push_back(*reference);
    dbm.emplace(rec.channels, DistanceDetector::fitScales(scale_runs, rec.channels), 0.0);
  }
  Detection d;
  d.distance = dbm->distances(rec, *reference);
  if (o.terms) d.terms = dbm->termSeries(rec, *reference);
  if (o.contacts) {
    // Offline labelling (thesis §2.2.2): K = 2 * contacts changepoints enclose the events.
    const ChangepointResult cps = findChangepoints(d.distance, 2 * *o.contacts);
    d.events = DistanceDetector::eventsFromChangepoints(cps.changepoints);
    const std::vector<std::vector<double>> ds{d.distance};
    const std::vector<std::vector<std::size_t>> cs{cps.changepoints};
    const double threshold = cps.changepoints.empty() ? 0.0 : DistanceDetector::thresholdFromChangepoints(ds, cs);
    d.flags.assign(rec.frames.size(), false);
    for (const auto& e : d.events) {
      for (std::size_t i = e.begin; i < e.end; ++i) d.flags[i] = true;
    }
    log << "cep detect: DBM offline labelling, " << cps.changepoints.size() << " changepoints"
        << (cps.exact ? " (exact)" : "") << ", online threshold from them " << threshold << '\n';
    return d;
  }
  if (!(dbm->threshold() > 0.0)) {
    throw InvalidArgument("detect --method dbm without a model needs --contacts (offline labelling)");
  }
  d.flags.resize(d.distance.size());
  for (std::size_t i = 0; i < d.distance.size(); ++i) d.flags[i] = d.distance[i] > dbm->threshold();
  d.events = eventsFromFlags(d.flags, o.merge_gap);
  log << "cep detect: DBM, threshold " << dbm->threshold() << ", " << d.events.size() << " event(s)\n";
  return d;
}

/// --flags-out: t,flag[,distance[,d_<dimension>...]] per sample.
void writeFlags(const std::filesystem::path& path, const Recording& rec, const Detection& d) {
  std::ofstream f = openOut(path);
  std::string line = d.distance.empty() ? "t,flag" : "t,flag,distance";
  if (!d.terms.empty()) {
    for (std::string_view name : kDistanceDimNames) {
      line += ",d_";
      line += name;
    }
  }
  f << line << '\n';
  for (std::size_t i = 0; i < rec.frames.size(); ++i) {
    line.clear();
    appendShortest(line, rec.frames[i].t);
    line += d.flags[i] ? ",1" : ",0";
    if (!d.distance.empty()) {
      line += ',';
      appendShortest(line, d.distance[i]);
    }
    for (double v : d.terms.empty() ? std::span<const double>() : std::span<const double>(d.terms[i])) {
      line += ',';
      appendShortest(line, v);
    }
    f << line << '\n';
  }
  if (!f) throw Error("cannot write " + path.string());
}

}  // namespace

int runDetect(const DetectOptions& o, std::ostream& out, std::ostream& log) {
  const Recording rec = io::readRecordingFile(o.recording);
  std::optional<ModelArtifact> artifact;
  if (o.model) artifact = io::loadArtifactFile(*o.model);
  std::vector<Recording> free_air;
  for (const auto& p : o.free_air) free_air.push_back(io::readRecordingFile(p));
  std::optional<Recording> reference;
  if (o.reference) reference = io::readRecordingFile(*o.reference);

  std::string method = o.method;
  if (method == "auto") {
    if (artifact) {
      method = artifact->dbm && reference ? "dbm" : (artifact->tbm ? "tbm" : "dbm");
    } else {
      method = reference ? "dbm" : "tbm";
    }
  }
  if (method == "tbm" && o.terms) {
    throw InvalidArgument("detect --terms needs the DBM (--method dbm): TBM has no distance");
  }
  if (o.terms && !o.flags_out) throw InvalidArgument("detect --terms needs --flags-out (the CSV the terms go into)");
  const Detection d = method == "tbm" ? detectTbm(o, rec, artifact, free_air, log)
                                      : detectDbm(o, rec, artifact, free_air, reference, log);
  writeEvents(out, rec, d.events);
  if (o.flags_out) writeFlags(*o.flags_out, rec, d);
  return 0;
}

int runInspect(const std::filesystem::path& model, std::ostream& out) {
  std::ifstream in(model, std::ios::binary);
  if (!in) throw Error("cannot open model artifact " + model.string());
  std::ostringstream buf;
  buf << in.rdbuf();
  const std::string bytes = buf.str();
  const ModelArtifact a = parseArtifact(bytes, model.string());
  out << "model artifact   " << model.string() << '\n';
  out << "format           " << ModelArtifact::kFormatVersion << ", " << bytes.size() << " bytes, sha256 "
      << artifactChecksum(bytes) << '\n';
  out << "method           " << toString(a.method) << '\n';
  out << "features         " << a.feature_names.size() << " (N = " << a.features.window << ", kappa = "
      << a.features.lag << ", omega_max = " << a.features.omega_max_hz << " Hz, rate = " << a.features.sample_rate_hz
      << " Hz)\n";
  out << "classifier input " << toString(a.classifier_input)
      << (a.classifier_input == ClassifierInput::kDeviation      ? " (tau_ext and w minus the reference run's)"
          : a.classifier_input == ClassifierInput::kTauDeviation ? " (tau_ext minus the reference run's, w as measured)"
                                                                 : "")
      << (a.motion_features ? ", with the planned-motion features" : "") << '\n';
  std::string cols;
  for (const auto& c : a.channels.columnNames()) cols += (cols.empty() ? "" : ",") + c;
  out << "channels         " << cols << '\n';
  if (a.tbm) {
    out << "TBM detector     k = " << a.tbm->k() << ", " << a.tbm->channels().sensorCount() << " channels\n";
    for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
      if (!a.tbm->channels().hasSensor(c)) continue;
      out << "  " << std::left << std::setw(5) << kSensorChannelNames[c] << " mu = " << std::setw(12)
          << a.tbm->mean()[c] << " sigma = " << a.tbm->stddev()[c] << '\n';
    }
  }
  if (a.dbm) {
    out << "DBM detector     threshold = " << a.dbm->threshold();
    if (a.dbm->relativeTolerance() > 0.0) out << ", relative tolerance = " << a.dbm->relativeTolerance();
    out << '\n';
  }
  out << "merge gap        " << a.merge_gap << " samples\n";
  out << "SVM              RBF C-SVC, gamma = " << a.svm.gamma << ", " << a.svm.support_vectors.rows()
      << " support vectors, classes:";
  for (std::size_t i = 0; i < a.svm.label.size(); ++i) {
    const auto c = contactClassFromId(a.svm.label[i]);
    out << ' ' << (c ? toString(*c) : "?") << " (" << a.svm.n_sv[i] << " SV)";
  }
  out << '\n';
  for (const auto& [k, v] : a.info) out << "info             " << k << " = " << v << '\n';
  return 0;
}

}  // namespace cep::cli
