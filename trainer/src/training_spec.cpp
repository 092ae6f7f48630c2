#include "cep/trainer/training_spec.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "cep/core/error.hpp"
#include "cep/core/json_unique.hpp"
#include "cep/core/name_rule.hpp"
#include "cep/core/number_format.hpp"
#include "cep/core/recording_kind.hpp"
#include "cep/registry/registry.hpp"

namespace cep::trainer {
namespace {

using nlohmann::json;

constexpr std::uint64_t kSizeMax = std::numeric_limits<std::size_t>::max();

// --- Errors ---------------------------------------------------------------------------------

[[noreturn]] void specError(const std::string& path, const std::string& why) {
  throw InvalidArgument("training spec: " + path + ": " + why);
}

/// The JSON text of a value as given, short and escaped.
std::string given(const json& v) {
  return "got " + quoteExcerpt(v.dump());
}

/// "$.key" for a top-level key, escaped (keys are untrusted bytes).
std::string pathOf(const std::string& key) {
  return "$." + quoteExcerpt(key);
}

[[noreturn]] void outOfRange(const std::string& field, const std::string& range, const std::string& value) {
  throw InvalidArgument("training spec: " + field + " must be " + range + ", got " + value);
}

std::string text(double v) {
  return toShortest(v);
}

// --- JSON getters ---------------------------------------------------------------------------

double getNumber(const json& v, const std::string& path) {
  if (!v.is_number()) specError(path, "expected a number, " + given(v));
  const double d = v.get<double>();
  if (!std::isfinite(d)) specError(path, "must be finite, " + given(v));
  return d;
}

bool getBool(const json& v, const std::string& path) {
  if (!v.is_boolean()) specError(path, "expected true or false, " + given(v));
  return v.get<bool>();
}

std::string getString(const json& v, const std::string& path) {
  if (!v.is_string()) specError(path, "expected a string, " + given(v));
  return v.get<std::string>();
}

/// A non-negative integer that fits `max` (the field's type); larger values are refused
/// with the value given, never clamped.
std::uint64_t getCount(const json& v, const std::string& path,
                       std::uint64_t max = std::numeric_limits<std::uint64_t>::max()) {
  if (!v.is_number_integer()) specError(path, "expected a non-negative integer, " + given(v));
  if (!v.is_number_unsigned() && v.get<std::int64_t>() < 0) {
    specError(path, "expected a non-negative integer, " + given(v));
  }
  const auto u = v.get<std::uint64_t>();
  if (u > max) specError(path, "must be at most " + std::to_string(max) + ", " + given(v));
  return u;
}

std::vector<double> getNumbers(const json& v, const std::string& path) {
  if (!v.is_array()) specError(path, "expected an array of numbers, " + given(v));
  std::vector<double> out;
  for (std::size_t i = 0; i < v.size(); ++i) out.push_back(getNumber(v[i], path + "[" + std::to_string(i) + "]"));
  return out;
}

template <typename Enum>
Enum getEnum(const json& v, const std::string& path, std::optional<Enum> (*parse)(std::string_view) noexcept,
             const char* expected) {
  const auto e = v.is_string() ? parse(v.get<std::string>()) : std::nullopt;
  if (!e) specError(path, std::string("expected ") + expected + ", " + given(v));
  return *e;
}

// --- Duplicate keys -------------------------------------------------------------------------

/// Parses JSON text, refusing a key repeated in one object (nlohmann keeps the last one
/// silently, so `{"folds": 3, "folds": 50}` would train with 50) with the path of the repeat.
json parseUnique(std::string_view text) {
  try {
    return parseJsonUniqueKeys(text);
  } catch (const JsonDuplicateKey& e) {
    std::string p = "$";
    for (const JsonStep& s : e.path()) p += s.in_array ? "[" + std::to_string(s.index) + "]" : "." + quoteExcerpt(s.key);
    specError(p, "duplicate key");
  } catch (const json::exception& e) {
    // Syntax errors and numbers beyond double range (1e400); the message quotes the input.
    throw InvalidArgument("training spec: not valid JSON: " + quoteExcerpt(e.what(), 200));
  }
}

// --- Fields ---------------------------------------------------------------------------------

using Setter = void (*)(TrainingSpec&, const json&, const std::string& path);

/// Every spec field by its JSON name (toJson() writes the same names).
const std::map<std::string, Setter, std::less<>>& fieldSetters() {
  static const std::map<std::string, Setter, std::less<>> setters = {
      {"method",
       [](TrainingSpec& s, const json& v, const std::string& p) {
         const std::string name = getString(v, p);
         const auto m = parseDetectionMethod(name);
         if (!m) specError(p, "unknown method \"" + quoteExcerpt(name) + "\" (tbm, dbm, hybrid)");
         s.method = *m;
       }},
      {"window", [](TrainingSpec& s, const json& v, const std::string& p) { s.features.window = getCount(v, p, kMaxFeatureWindow); }},
      {"kappa", [](TrainingSpec& s, const json& v, const std::string& p) { s.features.lag = getCount(v, p, kMaxFeatureWindow); }},
      {"omega_max_hz", [](TrainingSpec& s, const json& v, const std::string& p) { s.features.omega_max_hz = getNumber(v, p); }},
      {"tbm_k", [](TrainingSpec& s, const json& v, const std::string& p) { s.tbm_k = getNumber(v, p); }},
      {"merge_gap", [](TrainingSpec& s, const json& v, const std::string& p) { s.merge_gap = getCount(v, p, kSizeMax); }},
      {"min_segment", [](TrainingSpec& s, const json& v, const std::string& p) { s.min_segment = getCount(v, p, kSizeMax); }},
      {"dbm_none_factor", [](TrainingSpec& s, const json& v, const std::string& p) { s.dbm_none_factor = getNumber(v, p); }},
      {"dbm_threshold_factor",
       [](TrainingSpec& s, const json& v, const std::string& p) { s.dbm_threshold_factor = getNumber(v, p); }},
      {"dbm_relative_tolerance",
       [](TrainingSpec& s, const json& v, const std::string& p) { s.dbm_relative_tolerance = getNumber(v, p); }},
      {"dbm_repeatability_scales",
       [](TrainingSpec& s, const json& v, const std::string& p) { s.dbm_repeatability_scales = getBool(v, p); }},
      {"train_unlabelled_contact",
       [](TrainingSpec& s, const json& v, const std::string& p) { s.train_unlabelled_contact = getBool(v, p); }},
      {"classifier_input",
       [](TrainingSpec& s, const json& v, const std::string& p) {
         s.classifier_input = getEnum(v, p, &parseClassifierInput, "\"sensors\", \"deviation\" or \"tau_deviation\"");
       }},
      {"contact_horizon_s", [](TrainingSpec& s, const json& v, const std::string& p) { s.contact_horizon_s = getNumber(v, p); }},
      {"label_contact_tails", [](TrainingSpec& s, const json& v, const std::string& p) { s.label_contact_tails = getBool(v, p); }},
      {"motion_features", [](TrainingSpec& s, const json& v, const std::string& p) { s.motion_features = getBool(v, p); }},
      {"motion_weight", [](TrainingSpec& s, const json& v, const std::string& p) { s.motion_weight = getNumber(v, p); }},
      {"stride", [](TrainingSpec& s, const json& v, const std::string& p) { s.stride = getCount(v, p, kSizeMax); }},
      {"balance_classes", [](TrainingSpec& s, const json& v, const std::string& p) { s.balance_classes = getBool(v, p); }},
      {"folds",
       [](TrainingSpec& s, const json& v, const std::string& p) {
         const std::uint64_t folds = getCount(v, p);
         if (folds > static_cast<std::uint64_t>(kMaxFolds))
           outOfRange("folds", "in [2, " + std::to_string(kMaxFolds) + "]", std::to_string(folds));
         s.folds = static_cast<int>(folds);
       }},
      {"log2_c", [](TrainingSpec& s, const json& v, const std::string& p) { s.log2_c = getNumbers(v, p); }},
      {"log2_gamma", [](TrainingSpec& s, const json& v, const std::string& p) { s.log2_gamma = getNumbers(v, p); }},
      {"select_by",
       [](TrainingSpec& s, const json& v, const std::string& p) {
         s.select_by = getEnum(v, p, &parseCvKind, "\"grouped\" or \"random\"");
       }},
      {"full_grid_both", [](TrainingSpec& s, const json& v, const std::string& p) { s.full_grid_both = getBool(v, p); }},
      {"split",
       [](TrainingSpec& s, const json& v, const std::string& p) {
         const std::string split = getString(v, p);
         if (split == "all" || split.empty()) {
           s.split = std::nullopt;
         } else {
           s.split = parseSplit(split);
           if (!s.split) specError(p, "expected \"train\", \"test\" or \"all\", got \"" + quoteExcerpt(split) + "\"");
         }
       }},
      {"recording_ids",
       [](TrainingSpec& s, const json& v, const std::string& p) {
         if (!v.is_array()) specError(p, "expected an array of recording ids, " + given(v));
         for (std::size_t i = 0; i < v.size(); ++i) {
           const auto max = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
           s.recording_ids.push_back(static_cast<std::int64_t>(getCount(v[i], p + "[" + std::to_string(i) + "]", max)));
         }
       }},
      {"seed", [](TrainingSpec& s, const json& v, const std::string& p) { s.seed = getCount(v, p); }},
      {"threads",
       [](TrainingSpec& s, const json& v, const std::string& p) {
         const std::uint64_t threads = getCount(v, p);
         if (threads > kMaxThreads) outOfRange("threads", "at most " + std::to_string(kMaxThreads), std::to_string(threads));
         s.threads = static_cast<unsigned>(threads);
       }},
      {"analysis", [](TrainingSpec& s, const json& v, const std::string& p) { s.analysis = getBool(v, p); }},
      {"auto_activate_margin",
       [](TrainingSpec& s, const json& v, const std::string& p) {
         if (!v.is_null()) s.auto_activate_margin = getNumber(v, p);
       }},
      {"actor", [](TrainingSpec& s, const json& v, const std::string& p) { s.actor = getString(v, p); }},
      {"reviewed_segments_csv",
       [](TrainingSpec& s, const json& v, const std::string& p) { s.reviewed_segments_csv = getString(v, p); }},
  };
  return setters;
}

// --- Validation -----------------------------------------------------------------------------

void validateFeatures(const TrainingSpec& s) {
  const FeatureConfig& f = s.features;
  if (f.window < 4 || f.window > kMaxFeatureWindow) {
    outOfRange("window", "in [4, " + std::to_string(kMaxFeatureWindow) + "] samples", std::to_string(f.window));
  }
  if (f.lag < 1 || f.lag >= f.window) {
    outOfRange("kappa", "in [1, window) = [1, " + std::to_string(f.window) + ") samples", std::to_string(f.lag));
  }
  if (!std::isfinite(f.omega_max_hz) || f.omega_max_hz <= 0.0)
    outOfRange("omega_max_hz", "> 0 Hz", text(f.omega_max_hz));
  FeatureConfig checked = f;
  checked.validate();  // the rest of FeatureConfig's own rules
}

void validateGrid(const std::string& axis, const std::vector<double>& values) {
  if (values.empty()) throw InvalidArgument("training spec: " + axis + " grid is empty");
  if (values.size() > kMaxGridValuesPerAxis) {
    outOfRange(axis, "a grid of at most " + std::to_string(kMaxGridValuesPerAxis) + " values",
               std::to_string(values.size()) + " values");
  }
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i]) || std::abs(values[i]) > kMaxGridLog2) {
      outOfRange(axis + "[" + std::to_string(i) + "]", "in [-30, 30]", text(values[i]));
    }
  }
}

/// Options of the distance-based detector and its classifier, which TBM does not have.
void validateDbmOptions(const TrainingSpec& s) {
  const auto needsReference = [&](bool used, const std::string& what) {
    if (used && s.method == DetectionMethod::kTbm) {
      throw InvalidArgument("training spec: " + what + " needs a reference run (method dbm or hybrid, not tbm)");
    }
  };
  if (!(s.dbm_none_factor > 0.0 && s.dbm_none_factor <= 1.0))
    outOfRange("dbm_none_factor", "in (0, 1]", text(s.dbm_none_factor));
  if (!(s.dbm_threshold_factor > 0.0 && s.dbm_threshold_factor <= 10.0)) {
    outOfRange("dbm_threshold_factor", "in (0, 10] (1: SPEC §5)", text(s.dbm_threshold_factor));
  }
  if (!(s.dbm_relative_tolerance >= 0.0 && s.dbm_relative_tolerance <= 1.0)) {
    outOfRange("dbm_relative_tolerance", "in [0, 1] (0: SPEC §5)", text(s.dbm_relative_tolerance));
  }
  needsReference(s.dbm_relative_tolerance > 0.0, "dbm_relative_tolerance");
  needsReference(s.dbm_repeatability_scales, "dbm_repeatability_scales");
  needsReference(s.motion_features, "motion_features");
  if (!(s.motion_weight >= 1.0 && s.motion_weight <= 100.0))
    outOfRange("motion_weight", "in [1, 100]", text(s.motion_weight));
  needsReference(s.classifier_input != ClassifierInput::kSensors,
                 "classifier_input \"" + std::string(toString(s.classifier_input)) + "\"");
}

// --- Registry checks ------------------------------------------------------------------------

/// Whether labelling can take windows from `r` (see labelRecordings): DBM skips free-air runs
/// without a reference and task-contact runs whose reference is a free-air run (or absent).
bool canGiveWindows(const TrainingSpec& spec, const registry::RecordingInfo& r,
                    const std::map<std::string, const registry::RecordingInfo*>& by_name) {
  if (spec.method == DetectionMethod::kTbm || !spec.reviewed_segments_csv.empty()) return true;
  const auto ref = by_name.find(r.reference);
  const registry::RecordingInfo* reference = ref == by_name.end() ? nullptr : ref->second;
  if (r.kind == RecordingKind::kFreeAir) return reference != nullptr;
  if (r.kind == RecordingKind::kTaskContact) {
    // A reference without a kind counts as free-air, as in labelling (referenceHasTaskContacts).
    return reference != nullptr && reference->kind.value_or(RecordingKind::kFreeAir) != RecordingKind::kFreeAir;
  }
  return true;
}

}  // namespace

std::string_view toString(CvKind k) noexcept {
  return k == CvKind::kRandomWindows ? "random" : "grouped";
}

std::optional<CvKind> parseCvKind(std::string_view s) noexcept {
  if (s == "random") return CvKind::kRandomWindows;
  if (s == "grouped") return CvKind::kGroupedByRecording;
  return std::nullopt;
}

void TrainingSpec::validate() const {
  validateFeatures(*this);
  if (!(tbm_k > 0.0) || !std::isfinite(tbm_k)) outOfRange("tbm_k", "a positive number", text(tbm_k));
  if (stride == 0) outOfRange("stride", "at least 1 sample", "0");
  if (min_segment == 0) outOfRange("min_segment", "at least 1 sample", "0");
  validateDbmOptions(*this);
  if (!(contact_horizon_s >= 0.0) || !(contact_horizon_s <= 600.0)) {
    outOfRange("contact_horizon_s", "in [0, 600] s (0: the whole event)", text(contact_horizon_s));
  }
  if (folds < 2 || folds > kMaxFolds)
    outOfRange("folds", "in [2, " + std::to_string(kMaxFolds) + "]", std::to_string(folds));
  validateGrid("log2_c", log2_c);
  validateGrid("log2_gamma", log2_gamma);
  if (log2_c.size() * log2_gamma.size() > kMaxGridCells) {
    outOfRange("the grid log2_c x log2_gamma", "at most " + std::to_string(kMaxGridCells) + " cells",
               std::to_string(log2_c.size()) + " x " + std::to_string(log2_gamma.size()) + " = " +
                   std::to_string(log2_c.size() * log2_gamma.size()));
  }
  if (split == Split::kUnassigned) outOfRange("split", "train, test or all (nullopt)", "the unassigned split");
  if (auto_activate_margin && !std::isfinite(*auto_activate_margin)) {
    outOfRange("auto_activate_margin", "finite", text(*auto_activate_margin));
  }
  if (threads > kMaxThreads) outOfRange("threads", "at most " + std::to_string(kMaxThreads), std::to_string(threads));
}

std::string splitName(const std::optional<Split>& split) { return split ? std::string(toString(*split)) : "all"; }

TrainingSpec parseTrainingSpec(std::string_view text) {
  const json j = parseUnique(text);
  if (!j.is_object()) specError("$", "expected a JSON object, " + given(j));
  TrainingSpec s;
  const auto& setters = fieldSetters();
  for (const auto& [key, v] : j.items()) {
    const auto setter = setters.find(key);
    if (setter == setters.end()) specError(pathOf(key), "unknown field");
    setter->second(s, v, pathOf(key));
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
            {"split", splitName(s.split)},
            {"recording_ids", s.recording_ids},
            {"seed", s.seed},
            {"threads", s.threads},
            {"analysis", s.analysis},
            {"auto_activate_margin", s.auto_activate_margin ? json(*s.auto_activate_margin) : json(nullptr)},
            {"actor", s.actor},
            {"reviewed_segments_csv", s.reviewed_segments_csv}};
  return pretty ? j.dump(2) : j.dump();
}

namespace {

/// Adds the references the selected DBM/HYBRID executions name that are not selected yet (from
/// another split, or not among explicit ids): an execution cannot be labelled without its reference.
void addReferences(const TrainingSpec& spec, const registry::Registry& registry,
                   std::vector<registry::RecordingInfo>& infos) {
  if (spec.method == DetectionMethod::kTbm) return;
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

}  // namespace

std::vector<registry::RecordingInfo> selectRecordings(const TrainingSpec& spec, const registry::Registry& registry) {
  std::vector<registry::RecordingInfo> infos;
  if (!spec.recording_ids.empty()) {
    std::set<std::int64_t> seen;
    for (std::size_t i = 0; i < spec.recording_ids.size(); ++i) {
      const std::int64_t id = spec.recording_ids[i];
      const std::string field = "recording_ids[" + std::to_string(i) + "]";
      if (!seen.insert(id).second)
        throw InvalidArgument("training spec: " + field + ": recording " + std::to_string(id) + " is given twice");
      const auto info = registry.recording(id);
      if (!info)
        throw InvalidArgument("training spec: " + field + ": no recording " + std::to_string(id) + " in the registry");
      infos.push_back(*info);
    }
  } else {
    for (const auto& info : registry.listRecordings()) {
      if (!spec.split || info.split == *spec.split || (info.split == Split::kUnassigned && spec.split == Split::kTrain)) {
        infos.push_back(info);
      }
    }
    if (infos.empty()) {
      throw InvalidArgument("training spec: split \"" + splitName(spec.split) + "\" selects no recording (the registry holds " +
                            std::to_string(registry.listRecordings().size()) + ")");
    }
  }
  addReferences(spec, registry, infos);
  return infos;
}

void checkSpecAgainstRegistry(const TrainingSpec& spec, const registry::Registry& registry) {
  const std::vector<registry::RecordingInfo> infos = selectRecordings(spec, registry);
  const std::string selection = spec.recording_ids.empty() ? "split \"" + splitName(spec.split) + "\"" : "recording_ids";
  std::map<std::string, const registry::RecordingInfo*> by_name;
  for (const auto& i : infos) by_name.emplace(i.name, &i);
  const bool free_air = std::any_of(infos.begin(), infos.end(), [](const registry::RecordingInfo& i) {
    return i.kind == RecordingKind::kFreeAir;
  });
  if (!free_air) {
    throw InvalidArgument("training spec: " + selection + " selects " + std::to_string(infos.size()) +
                          " recordings and no free_air run, which the contact event detector is fitted on");
  }
  const auto groups = static_cast<std::size_t>(std::count_if(
      infos.begin(), infos.end(), [&](const registry::RecordingInfo& i) { return canGiveWindows(spec, i, by_name); }));
  if (static_cast<std::size_t>(spec.folds) > groups) {
    throw InvalidArgument("training spec: folds must be at most the " + std::to_string(groups) + " recordings of " +
                          selection + " that can give training windows (one group each in the grouped CV), got " +
                          std::to_string(spec.folds));
  }
}

}  // namespace cep::trainer
