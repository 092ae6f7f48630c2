#include "cep/core/model_artifact.hpp"

#include <set>
#include <sstream>
#include <system_error>

#include <nlohmann/json.hpp>

#include "cep/core/error.hpp"
#include "cep/core/motion_features.hpp"
#include "cep/core/sha256.hpp"

namespace cep {
namespace {

using nlohmann::json;

constexpr std::string_view kMagic = "CEP-MODEL-ARTIFACT";

// ---- reading helpers: every failure names the JSON path -----------------------------

[[noreturn]] void fail(const std::string& source, const std::string& what) {
  throw ModelError("model artifact " + source + ": " + what);
}

const json& field(const json& obj, const std::string& key, const std::string& path, const std::string& source) {
  if (!obj.is_object()) fail(source, path + " is not an object");
  auto it = obj.find(key);
  if (it == obj.end()) fail(source, "missing field " + path + "/" + key);
  return *it;
}

double getDouble(const json& obj, const std::string& key, const std::string& path, const std::string& source) {
  const json& v = field(obj, key, path, source);
  if (!v.is_number()) fail(source, path + "/" + key + " is not a number");
  return v.get<double>();
}

std::size_t getSize(const json& obj, const std::string& key, const std::string& path, const std::string& source) {
  const json& v = field(obj, key, path, source);
  if (!v.is_number_unsigned()) fail(source, path + "/" + key + " is not a non-negative integer");
  return v.get<std::size_t>();
}

int getInt(const json& obj, const std::string& key, const std::string& path, const std::string& source) {
  const json& v = field(obj, key, path, source);
  if (!v.is_number_integer()) fail(source, path + "/" + key + " is not an integer");
  return v.get<int>();
}

std::string getString(const json& obj, const std::string& key, const std::string& path, const std::string& source) {
  const json& v = field(obj, key, path, source);
  if (!v.is_string()) fail(source, path + "/" + key + " is not a string");
  return v.get<std::string>();
}

std::vector<double> getDoubles(const json& obj, const std::string& key, const std::string& path,
                               const std::string& source) {
  const json& v = field(obj, key, path, source);
  if (!v.is_array()) fail(source, path + "/" + key + " is not an array");
  std::vector<double> out;
  out.reserve(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_number()) fail(source, path + "/" + key + "/" + std::to_string(i) + " is not a number");
    out.push_back(v[i].get<double>());
  }
  return out;
}

std::vector<int> getInts(const json& obj, const std::string& key, const std::string& path, const std::string& source) {
  const json& v = field(obj, key, path, source);
  if (!v.is_array()) fail(source, path + "/" + key + " is not an array");
  std::vector<int> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_number_integer()) fail(source, path + "/" + key + "/" + std::to_string(i) + " is not an integer");
    out.push_back(v[i].get<int>());
  }
  return out;
}

std::vector<std::string> getStrings(const json& obj, const std::string& key, const std::string& path,
                                    const std::string& source) {
  const json& v = field(obj, key, path, source);
  if (!v.is_array()) fail(source, path + "/" + key + " is not an array");
  std::vector<std::string> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_string()) fail(source, path + "/" + key + "/" + std::to_string(i) + " is not a string");
    out.push_back(v[i].get<std::string>());
  }
  return out;
}

template <std::size_t N>
std::array<double, N> toArray(const std::vector<double>& v, const std::string& path, const std::string& source) {
  if (v.size() != N) {
    fail(source, path + " has " + std::to_string(v.size()) + " values, expected " + std::to_string(N));
  }
  std::array<double, N> a{};
  std::copy(v.begin(), v.end(), a.begin());
  return a;
}

ChannelSet channelsFromColumns(const std::vector<std::string>& columns, const std::string& source) {
  ChannelSet all = ChannelSet::all();
  const std::vector<std::string> known = all.columnNames();
  std::set<std::string> present(columns.begin(), columns.end());
  for (const auto& c : columns) {
    if (std::find(known.begin(), known.end(), c) == known.end()) fail(source, "/channels: unknown channel '" + c + "'");
  }
  ChannelSet s;
  auto has = [&](const std::string& n) { return present.count(n) > 0; };
  s.position = has("px") && has("py") && has("pz");
  s.orientation = has("qw") && has("qx") && has("qy") && has("qz");
  if (s.position != (has("px") || has("py") || has("pz"))) fail(source, "/channels: px, py, pz must come together");
  if (s.orientation != (has("qw") || has("qx") || has("qy") || has("qz"))) {
    fail(source, "/channels: qw, qx, qy, qz must come together");
  }
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
    const bool on = has(std::string(kSensorChannelNames[c]));
    if (c < kJointCount) {
      s.tau[c] = on;
    } else {
      s.wrench[c - kJointCount] = on;
    }
  }
  for (std::size_t j = 0; j < kJointCount; ++j) s.joint[j] = has("q" + std::to_string(j + 1));
  return s;
}

// ---- writing ------------------------------------------------------------------------

json toJson(const ChannelSet& s) { return s.columnNames(); }

json toJson(const FeatureConfig& f) {
  return {{"window", f.window}, {"lag", f.lag}, {"omega_max_hz", f.omega_max_hz}, {"sample_rate_hz", f.sample_rate_hz}};
}

json toJson(const SvmModelData& d) {
  json sv = json::array();
  for (std::size_t i = 0; i < d.support_vectors.rows(); ++i) {
    auto r = d.support_vectors.row(i);
    sv.push_back(std::vector<double>(r.begin(), r.end()));
  }
  return {{"nr_class", d.nr_class}, {"gamma", d.gamma},   {"label", d.label},   {"n_sv", d.n_sv},
          {"n_features", d.support_vectors.cols()},      {"support_vectors", sv}, {"sv_coef", d.sv_coef},
          {"rho", d.rho},           {"prob_a", d.prob_a}, {"prob_b", d.prob_b}};
}

template <std::size_t N>
std::vector<double> toVector(const std::array<double, N>& a) {
  return {a.begin(), a.end()};
}

// ---- reading ------------------------------------------------------------------------

FeatureConfig featureConfigFromJson(const json& j, const std::string& source) {
  FeatureConfig f;
  f.window = getSize(j, "window", "/features", source);
  f.lag = getSize(j, "lag", "/features", source);
  f.omega_max_hz = getDouble(j, "omega_max_hz", "/features", source);
  f.sample_rate_hz = getDouble(j, "sample_rate_hz", "/features", source);
  try {
    f.validate();
  } catch (const Error& e) {
    fail(source, "/features: " + reason(e));
  }
  return f;
}

SvmModelData svmFromJson(const json& j, std::size_t expected_features, const std::string& source) {
  const std::string p = "/svm";
  SvmModelData d;
  d.nr_class = getInt(j, "nr_class", p, source);
  d.gamma = getDouble(j, "gamma", p, source);
  d.label = getInts(j, "label", p, source);
  d.n_sv = getInts(j, "n_sv", p, source);
  const std::size_t n_features = getSize(j, "n_features", p, source);
  if (n_features != expected_features) {
    fail(source, p + "/n_features is " + std::to_string(n_features) + ", the model has " +
                     std::to_string(expected_features) + " feature names");
  }
  const json& sv = field(j, "support_vectors", p, source);
  if (!sv.is_array()) fail(source, p + "/support_vectors is not an array");
  d.support_vectors = FeatureMatrix(sv.size(), n_features);
  for (std::size_t i = 0; i < sv.size(); ++i) {
    const std::string rp = p + "/support_vectors/" + std::to_string(i);
    if (!sv[i].is_array() || sv[i].size() != n_features) {
      fail(source, rp + " is not an array of " + std::to_string(n_features) + " numbers");
    }
    for (std::size_t c = 0; c < n_features; ++c) {
      if (!sv[i][c].is_number()) fail(source, rp + "/" + std::to_string(c) + " is not a number");
      d.support_vectors(i, c) = sv[i][c].get<double>();
    }
  }
  const json& coef = field(j, "sv_coef", p, source);
  if (!coef.is_array()) fail(source, p + "/sv_coef is not an array");
  for (std::size_t k = 0; k < coef.size(); ++k) {
    json wrap = {{"row", coef[k]}};
    d.sv_coef.push_back(getDoubles(wrap, "row", p + "/sv_coef/" + std::to_string(k), source));
  }
  d.rho = getDoubles(j, "rho", p, source);
  d.prob_a = getDoubles(j, "prob_a", p, source);
  d.prob_b = getDoubles(j, "prob_b", p, source);
  return d;
}

}  // namespace

std::string_view toString(DetectionMethod m) noexcept {
  switch (m) {
    case DetectionMethod::kTbm: return "tbm";
    case DetectionMethod::kDbm: return "dbm";
    case DetectionMethod::kHybrid: return "hybrid";
  }
  return "unknown";
}

std::optional<DetectionMethod> parseDetectionMethod(std::string_view name) noexcept {
  for (auto m : {DetectionMethod::kTbm, DetectionMethod::kDbm, DetectionMethod::kHybrid}) {
    if (toString(m) == name) return m;
  }
  return std::nullopt;
}

std::string_view toString(ClassifierInput input) noexcept {
  switch (input) {
    case ClassifierInput::kSensors: return "sensors";
    case ClassifierInput::kDeviation: return "deviation";
    case ClassifierInput::kTauDeviation: return "tau_deviation";
  }
  return "unknown";
}

std::optional<ClassifierInput> parseClassifierInput(std::string_view name) noexcept {
  for (auto c : {ClassifierInput::kSensors, ClassifierInput::kDeviation, ClassifierInput::kTauDeviation}) {
    if (toString(c) == name) return c;
  }
  return std::nullopt;
}

void ModelArtifact::validate() const {
  auto bad = [](const std::string& what) { throw ModelError("model artifact: " + what); };
  try {
    features.validate();
  } catch (const Error& e) {
    bad("feature config: " + reason(e));
  }
  if (featureNames(channels).empty()) bad("the channel set yields no features");
  if (motion_features && method == DetectionMethod::kTbm) {
    bad("planned-motion features need a reference run: method dbm or hybrid, not tbm");
  }
  if (motion_features && !hasMotionJoints(channels)) bad("planned-motion features need a joint with tau_ext and q");
  const auto expected = classifierFeatureNames(channels, motion_features);
  if (feature_names != expected) {
    bad("feature names do not match the channel set (" + std::to_string(feature_names.size()) + " stored, " +
        std::to_string(expected.size()) + " expected for channels)");
  }
  if (normalizer.size() != feature_names.size()) {
    bad("normaliser has " + std::to_string(normalizer.size()) + " features, expected " +
        std::to_string(feature_names.size()));
  }
  const bool need_tbm = method == DetectionMethod::kTbm || method == DetectionMethod::kHybrid;
  const bool need_dbm = method == DetectionMethod::kDbm || method == DetectionMethod::kHybrid;
  if (need_tbm != tbm.has_value()) {
    bad(std::string("method ") + std::string(toString(method)) + (need_tbm ? " needs" : " must not have") +
        " a threshold detector");
  }
  if (need_dbm != dbm.has_value()) {
    bad(std::string("method ") + std::string(toString(method)) + (need_dbm ? " needs" : " must not have") +
        " a distance detector");
  }
  if (classifier_input != ClassifierInput::kSensors && !need_dbm) {
    bad("classifier input '" + std::string(toString(classifier_input)) +
        "' needs a reference run: method dbm or hybrid, not " + std::string(toString(method)));
  }
  if (tbm && !channels.covers(tbm->channels())) bad("threshold detector uses channels the model lacks");
  if (dbm && !channels.covers(dbm->channels())) bad("distance detector uses channels the model lacks");
  // SVM structure.
  const auto& s = svm;
  if (s.nr_class < 2) bad("SVM has " + std::to_string(s.nr_class) + " classes, needs at least 2");
  const auto k = static_cast<std::size_t>(s.nr_class);
  const std::size_t pairs = k * (k - 1) / 2;
  if (s.label.size() != k || s.n_sv.size() != k) bad("SVM label/n_sv sizes do not match nr_class");
  if (s.support_vectors.cols() != feature_names.size()) {
    bad("SVM has " + std::to_string(s.support_vectors.cols()) + " features, expected " +
        std::to_string(feature_names.size()));
  }
  std::size_t total = 0;
  for (int n : s.n_sv) {
    if (n < 0) bad("SVM n_sv is negative");
    total += static_cast<std::size_t>(n);
  }
  if (total != s.support_vectors.rows()) bad("SVM n_sv does not add up to the number of support vectors");
  if (s.sv_coef.size() != k - 1) bad("SVM sv_coef must have nr_class - 1 rows");
  for (const auto& row : s.sv_coef) {
    if (row.size() != total) bad("SVM sv_coef row length differs from the number of support vectors");
  }
  if (s.rho.size() != pairs) bad("SVM rho must have nr_class*(nr_class-1)/2 values");
  if (s.prob_a.size() != pairs || s.prob_b.size() != pairs) bad("SVM is not a probability model (probA/probB)");
  if (!(s.gamma > 0.0) || !std::isfinite(s.gamma)) bad("SVM gamma must be positive and finite");
  std::set<int> labels;
  for (int l : s.label) {
    auto c = contactClassFromId(l);
    if (!c) bad("SVM label " + std::to_string(l) + " is not a contact class id (0..3)");
    if ((method == DetectionMethod::kDbm || method == DetectionMethod::kHybrid) && *c == ContactClass::kTaskContact) {
      bad("a DBM classifier must not predict task_contact (task contact belongs to the reference run)");
    }
    if (!labels.insert(l).second) bad("SVM label " + std::to_string(l) + " appears twice");
  }
  auto finite = [&](const std::vector<double>& v, const char* what) {
    for (double x : v) {
      if (!std::isfinite(x)) bad(std::string("SVM ") + what + " holds a non-finite value");
    }
  };
  finite(s.support_vectors.data(), "support vectors");
  for (const auto& row : s.sv_coef) finite(row, "sv_coef");
  finite(s.rho, "rho");
  finite(s.prob_a, "prob_a");
  finite(s.prob_b, "prob_b");
  finite(normalizer.min(), "normaliser min");
  finite(normalizer.max(), "normaliser max");
}

bool ModelArtifact::operator==(const ModelArtifact& o) const {
  auto same_tbm = [](const std::optional<ThresholdDetector>& a, const std::optional<ThresholdDetector>& b) {
    if (a.has_value() != b.has_value()) return false;
    return !a || (a->channels() == b->channels() && a->mean() == b->mean() && a->stddev() == b->stddev() &&
                  a->k() == b->k());
  };
  auto same_dbm = [](const std::optional<DistanceDetector>& a, const std::optional<DistanceDetector>& b) {
    if (a.has_value() != b.has_value()) return false;
    return !a || (a->channels() == b->channels() && a->scales() == b->scales() && a->threshold() == b->threshold() &&
                  a->relativeTolerance() == b->relativeTolerance());
  };
  return method == o.method && features == o.features && classifier_input == o.classifier_input &&
         motion_features == o.motion_features && channels == o.channels && feature_names == o.feature_names &&
         normalizer == o.normalizer && same_tbm(tbm, o.tbm) && same_dbm(dbm, o.dbm) && merge_gap == o.merge_gap &&
         svm == o.svm && info == o.info;
}

std::string serializeArtifact(const ModelArtifact& a) {
  a.validate();
  json j;
  j["format"] = ModelArtifact::kFormatVersion;
  j["method"] = std::string(toString(a.method));
  j["features"] = toJson(a.features);
  j["classifier_input"] = std::string(toString(a.classifier_input));
  if (a.motion_features) j["motion_features"] = true;
  j["channels"] = toJson(a.channels);
  j["feature_names"] = a.feature_names;
  j["normalizer"] = {{"min", a.normalizer.min()}, {"max", a.normalizer.max()}};
  if (a.tbm) {
    j["tbm"] = {{"channels", toJson(a.tbm->channels())},
                {"mean", toVector(a.tbm->mean())},
                {"stddev", toVector(a.tbm->stddev())},
                {"k", a.tbm->k()}};
  }
  if (a.dbm) {
    j["dbm"] = {{"channels", toJson(a.dbm->channels())},
                {"scales", toVector(a.dbm->scales())},
                {"threshold", a.dbm->threshold()}};
    // Written only when set, so that a SPEC-distance model's artifact is as before.
    if (a.dbm->relativeTolerance() > 0.0) j["dbm"]["relative_tolerance"] = a.dbm->relativeTolerance();
  }
  j["merge_gap"] = a.merge_gap;
  j["svm"] = toJson(a.svm);
  json info = json::array();
  for (const auto& [k, v] : a.info) info.push_back({k, v});
  j["info"] = info;
  const std::string payload = j.dump();
  std::ostringstream out;
  out << kMagic << ' ' << ModelArtifact::kFormatVersion << ' ' << payload.size() << ' ' << sha256Hex(payload) << '\n'
      << payload;
  return out.str();
}

ModelArtifact parseArtifact(std::string_view bytes, const std::string& source) {
  const auto nl = bytes.find('\n');
  if (nl == std::string_view::npos || bytes.substr(0, kMagic.size()) != kMagic) {
    fail(source, "not a CEP model artifact (missing '" + std::string(kMagic) + "' header line)");
  }
  std::istringstream header{std::string(bytes.substr(0, nl))};
  std::string magic;
  long long format = -1;
  long long length = -1;
  std::string checksum;
  if (!(header >> magic >> format >> length >> checksum) || length < 0 || checksum.size() != 64) {
    fail(source, "malformed header line (expected: magic, format, payload length, sha256)");
  }
  if (format < 1 || format > ModelArtifact::kFormatVersion) {
    fail(source, "format version " + std::to_string(format) + " is not supported by this build (supports 1.." +
                     std::to_string(ModelArtifact::kFormatVersion) + ")");
  }
  const std::string_view payload = bytes.substr(nl + 1);
  if (payload.size() != static_cast<std::size_t>(length)) {
    fail(source, "payload is " + std::to_string(payload.size()) + " bytes, header says " + std::to_string(length) +
                     (payload.size() < static_cast<std::size_t>(length) ? " (truncated)" : " (trailing data)"));
  }
  if (sha256Hex(payload) != checksum) fail(source, "checksum mismatch: the artifact is corrupt");
  json j;
  try {
    j = json::parse(payload);
  } catch (const json::exception& e) {
    fail(source, std::string("payload is not valid JSON: ") + e.what());
  }
  ModelArtifact a;
  const std::string method = getString(j, "method", "", source);
  auto m = parseDetectionMethod(method);
  if (!m) fail(source, "/method '" + method + "' is not one of tbm, dbm, hybrid");
  a.method = *m;
  a.features = featureConfigFromJson(field(j, "features", "", source), source);
  if (j.contains("classifier_input")) {
    const std::string input = getString(j, "classifier_input", "", source);
    const auto c = parseClassifierInput(input);
    if (!c) fail(source, "/classifier_input '" + input + "' is not one of sensors, deviation, tau_deviation");
    a.classifier_input = *c;
  }
  if (j.contains("motion_features")) {
    if (!j["motion_features"].is_boolean()) fail(source, "/motion_features must be true or false");
    a.motion_features = j["motion_features"].get<bool>();
  }
  a.channels = channelsFromColumns(getStrings(j, "channels", "", source), source);
  a.feature_names = getStrings(j, "feature_names", "", source);
  const json& norm = field(j, "normalizer", "", source);
  try {
    a.normalizer = Normalizer(getDoubles(norm, "min", "/normalizer", source), getDoubles(norm, "max", "/normalizer", source));
  } catch (const ModelError&) {
    throw;
  } catch (const Error& e) {
    fail(source, "/normalizer: " + reason(e));
  }
  try {
    if (j.contains("tbm")) {
      const json& t = j["tbm"];
      a.tbm.emplace(channelsFromColumns(getStrings(t, "channels", "/tbm", source), source),
                    toArray<kSensorChannelCount>(getDoubles(t, "mean", "/tbm", source), "/tbm/mean", source),
                    toArray<kSensorChannelCount>(getDoubles(t, "stddev", "/tbm", source), "/tbm/stddev", source),
                    getDouble(t, "k", "/tbm", source));
    }
    if (j.contains("dbm")) {
      const json& d = j["dbm"];
      a.dbm.emplace(channelsFromColumns(getStrings(d, "channels", "/dbm", source), source),
                    toArray<kDistanceDimCount>(getDoubles(d, "scales", "/dbm", source), "/dbm/scales", source),
                    getDouble(d, "threshold", "/dbm", source),
                    d.contains("relative_tolerance") ? getDouble(d, "relative_tolerance", "/dbm", source) : 0.0);
    }
  } catch (const ModelError&) {
    throw;
  } catch (const Error& e) {
    fail(source, "detector: " + reason(e));
  }
  a.merge_gap = getSize(j, "merge_gap", "", source);
  a.svm = svmFromJson(field(j, "svm", "", source), a.feature_names.size(), source);
  const json& info = field(j, "info", "", source);
  if (!info.is_array()) fail(source, "/info is not an array");
  for (std::size_t i = 0; i < info.size(); ++i) {
    if (!info[i].is_array() || info[i].size() != 2 || !info[i][0].is_string() || !info[i][1].is_string()) {
      fail(source, "/info/" + std::to_string(i) + " is not a [key, value] pair of strings");
    }
    a.info.emplace_back(info[i][0].get<std::string>(), info[i][1].get<std::string>());
  }
  try {
    a.validate();
  } catch (const ModelError& e) {
    fail(source, reason(e));
  }
  return a;
}

std::string artifactChecksum(std::string_view bytes) { return sha256Hex(bytes); }

}  // namespace cep
