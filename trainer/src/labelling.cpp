#include "cep/trainer/labelling.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <mutex>
#include <set>
#include <sstream>

#include "cep/core/error.hpp"
#include "cep/core/motion_features.hpp"
#include "cep/core/number_format.hpp"
#include "parallel.hpp"

namespace cep::trainer {
namespace {

/// Events of `extra` that do not overlap any event of `base`.
std::vector<ContactEvent> outside(const std::vector<ContactEvent>& extra, const std::vector<ContactEvent>& base) {
  std::vector<ContactEvent> out;
  for (const auto& e : extra) {
    const bool overlaps = std::any_of(base.begin(), base.end(),
                                      [&](const ContactEvent& b) { return e.begin < b.end && b.begin < e.end; });
    if (!overlaps) out.push_back(e);
  }
  return out;
}

std::size_t countOf(const LabellingInput& in, const std::string& key) {
  const auto v = in.recording->meta(key);
  std::size_t n = 0;
  if (!v) throw InvalidArgument("labelling: DBM recording '" + in.name + "' has no metadata '" + key + "'");
  const auto [p, ec] = std::from_chars(v->data(), v->data() + v->size(), n);
  if (ec != std::errc() || p != v->data() + v->size()) {
    throw InvalidArgument("labelling: recording '" + in.name + "' has a malformed '" + key + "' value '" + *v + "'");
  }
  return n;
}

/// The reference of `in` contains the task's own contacts (DBM does not see them).
bool taskAwareReference(const LabellingInput& in) {
  return in.reference != nullptr && referenceHasTaskContacts(*in.reference);
}

/// DBM takes no windows from a task-contact recording whose reference lacks the task's contacts:
/// every task contact deviates from such a reference, and the DBM classes have no task contact.
bool dbmSkipsTaskContact(const LabellingInput& in) {
  return recordingClass(*in.recording) == ContactClass::kTaskContact && !taskAwareReference(in);
}

/// Number of events DBM must find in a contact recording: against a reference with the task's
/// contacts, the human interactions (metadata `interactions`; a task-contact recording without it
/// has none); otherwise every contact event (`contacts`).
std::size_t dbmEventsOf(const LabellingInput& in) {
  if (!taskAwareReference(in)) return countOf(in, "contacts");
  if (in.recording->meta("interactions")) return countOf(in, "interactions");
  if (recordingClass(*in.recording) == ContactClass::kTaskContact) return 0;
  throw InvalidArgument("labelling: DBM recording '" + in.name +
                        "' has a reference with task contacts but no metadata 'interactions' (the number of human "
                        "contact events the reference does not explain)");
}

/// Rows of `part` appended to `set`, dropping rows of class `drop` if given.
std::size_t appendRows(TrainingSet& set, const TrainingSet& part, std::optional<ContactClass> drop) {
  std::size_t added = 0;
  for (std::size_t i = 0; i < part.size(); ++i) {
    if (drop && part.y[i] == static_cast<int>(*drop)) continue;
    set.x.appendRow(part.x.row(i));
    set.y.push_back(part.y[i]);
    set.group.push_back(part.group[i]);
    set.sample.push_back(part.sample[i]);
    ++added;
  }
  return added;
}

// --- Configuration and inputs ---------------------------------------------------------------

void checkConfig(const LabellingConfig& config) {
  if (config.method != DetectionMethod::kTbm && config.method != DetectionMethod::kDbm) {
    throw InvalidArgument("labelling: method must be tbm or dbm, not " + std::string(toString(config.method)));
  }
  if (config.stride == 0) throw InvalidArgument("labelling: stride must be at least 1 sample");
  if (!(config.tbm_k > 0.0)) throw InvalidArgument("labelling: tbm_k must be > 0");
  // Options of the distance-based detector and its classifier, which TBM does not have.
  const auto needsReference = [&](bool used, const std::string& what) {
    if (used && config.method == DetectionMethod::kTbm) {
      throw InvalidArgument("labelling: " + what + " needs a reference run (method dbm or hybrid, not tbm)");
    }
  };
  needsReference(config.classifier_input != ClassifierInput::kSensors,
                 "classifier input '" + std::string(toString(config.classifier_input)) + "'");
  if (!(config.dbm_relative_tolerance >= 0.0 && config.dbm_relative_tolerance <= 1.0)) {
    throw InvalidArgument("labelling: dbm_relative_tolerance must be in [0, 1]");
  }
  needsReference(config.dbm_repeatability_scales, "dbm_repeatability_scales");
  needsReference(config.dbm_relative_tolerance > 0.0, "dbm_relative_tolerance");
  needsReference(config.motion_features, "motion_features");
  if (config.motion_features && !hasMotionJoints(config.channels)) {
    throw InvalidArgument("labelling: motion_features need a joint with both tau_ext and q in the model's channels");
  }
  if (!(config.dbm_none_factor > 0.0 && config.dbm_none_factor <= 1.0)) {
    throw InvalidArgument("labelling: dbm_none_factor must be in (0, 1]");
  }
  if (!(config.dbm_threshold_factor > 0.0 && config.dbm_threshold_factor <= 10.0)) {
    throw InvalidArgument("labelling: dbm_threshold_factor must be in (0, 10]");
  }
}

/// The free-air runs among `inputs` (the detector is fitted on them), after checking that every
/// input has a recording with the model's channels.
std::vector<Recording> freeAirRuns(std::span<const LabellingInput> inputs, const LabellingConfig& config) {
  std::vector<Recording> free_air;
  for (const auto& in : inputs) {
    if (in.recording == nullptr) throw InvalidArgument("labelling: input '" + in.name + "' has no recording");
    if (!in.recording->channels.covers(config.channels)) {
      throw InvalidArgument("labelling: recording '" + in.name + "' lacks model channels " +
                            config.channels.missing(in.recording->channels));
    }
    if (in.recording->isFreeAir()) free_air.push_back(*in.recording);
  }
  if (free_air.empty()) {
    throw InvalidArgument("labelling: no free-air recording (kind: free_air) to fit the contact event detector");
  }
  return free_air;
}

/// One warning per recording that reviewed segments name but `inputs` do not hold.
std::vector<std::string> unknownReviewedRecordings(std::span<const LabellingInput> inputs,
                                                   const LabellingConfig& config) {
  std::set<std::string> unknown;
  for (const auto& seg : config.reviewed) {
    if (std::none_of(inputs.begin(), inputs.end(),
                     [&](const LabellingInput& in) { return in.name == seg.recording; })) {
      unknown.insert(seg.recording);
    }
  }
  std::vector<std::string> warnings;
  for (const auto& name : unknown) {
    warnings.push_back("reviewed segments name recording '" + name +
                       "', which is not among the recordings being labelled; its segments are ignored");
  }
  return warnings;
}

// --- The DBM detector -----------------------------------------------------------------------

/// The scales s_k of the distance: the free-air spread (SPEC §5), or with
/// dbm_repeatability_scales the run-to-run repeatability of contact recordings against their references.
std::array<double, kDistanceDimCount> dbmScales(std::span<const LabellingInput> inputs, const LabellingConfig& config,
                                                const std::vector<Recording>& free_air) {
  auto scales = DistanceDetector::fitScales(free_air, config.channels);
  if (!config.dbm_repeatability_scales) return scales;
  std::vector<DistanceDetector::RunPair> runs;
  for (const auto& in : inputs) {
    const Recording& r = *in.recording;
    if (r.isFreeAir() || isTaskReference(r) || in.reference == nullptr) continue;
    // A task run against a free-air reference deviates through all its task contacts.
    if (dbmSkipsTaskContact(in)) continue;
    runs.push_back({&r, in.reference});
  }
  if (runs.empty()) {
    throw InvalidArgument("labelling: dbm_repeatability_scales needs contact recordings with their reference runs");
  }
  return DistanceDetector::fitRepeatabilityScales(runs, config.channels, scales);
}

/// The distance of contact recording `in` to its reference and its changepoints with
/// K = 2 x dbmEventsOf(in); nothing for recordings DBM does not label from changepoints.
struct Changepoints {
  std::vector<double> distance;
  std::vector<std::size_t> changepoints;
  std::vector<ContactEvent> events;  ///< between the changepoints
};

Changepoints changepointsOf(const LabellingInput& in, const DistanceDetector& unthresholded,
                            const ChangepointOptions& options) {
  Changepoints c;
  if (in.recording->isFreeAir() || isTaskReference(*in.recording) || dbmSkipsTaskContact(in)) return c;
  if (in.reference == nullptr) {
    throw InvalidArgument("labelling: DBM recording '" + in.name + "' has no reference run (metadata 'reference')");
  }
  const std::size_t contacts = dbmEventsOf(in);
  c.distance = unthresholded.distances(*in.recording, *in.reference);
  if (contacts == 0) return c;
  try {
    c.changepoints = findChangepoints(c.distance, 2 * contacts, options).changepoints;
    c.events = DistanceDetector::eventsFromChangepoints(c.changepoints);
  } catch (const Error& e) {
    throw InvalidArgument("labelling: changepoints of recording '" + in.name + "': " + e.what());
  }
  return c;
}

/// Fits the DBM detector into `out` (its threshold from the changepoints of every contact
/// recording, SPEC §5) and returns each input's changepoint events.
std::vector<std::vector<ContactEvent>> fitDbm(std::span<const LabellingInput> inputs, const LabellingConfig& config,
                                              const std::vector<Recording>& free_air, unsigned threads,
                                              Labelling& out) {
  const auto scales = dbmScales(inputs, config, free_air);
  const DistanceDetector unthresholded(config.channels, scales, 0.0, config.dbm_relative_tolerance);
  ChangepointOptions options;
  options.min_length = config.min_segment;
  std::vector<Changepoints> found(inputs.size());
  parallelFor(inputs.size(), threads,
              [&](std::size_t i) { found[i] = changepointsOf(inputs[i], unthresholded, options); });
  std::vector<std::vector<double>> d_used;
  std::vector<std::vector<std::size_t>> cp_used;
  std::vector<std::vector<ContactEvent>> events(inputs.size());
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    if (found[i].changepoints.empty()) continue;
    events[i] = found[i].events;
    d_used.push_back(found[i].distance);
    cp_used.push_back(found[i].changepoints);
  }
  if (cp_used.empty()) {
    throw InvalidArgument("labelling: DBM needs at least one control-contact or collision recording with contacts");
  }
  out.dbm = DistanceDetector(config.channels, scales,
                             config.dbm_threshold_factor * DistanceDetector::thresholdFromChangepoints(d_used, cp_used),
                             config.dbm_relative_tolerance);
  return events;
}

// --- Windows of one recording ---------------------------------------------------------------

/// What labelling one recording reads besides the recording.
struct RecordingLabeller {
  const LabellingConfig& config;
  const Labelling& detectors;                               ///< tbm or dbm fitted
  const std::vector<std::vector<ContactEvent>>& cp_events;  ///< DBM: changepoint events per input
  bool dbm = false;
  bool deviation = false;  ///< DBM windows from the deviation from the reference run

  /// The sensor windows of `in` the classifier sees: of the recording, or with `deviation` of
  /// its deviation from the reference run.
  FeatureMatrix sensorFeatures(const LabellingInput& in, const FeatureConfig& fc) const {
    if (!deviation || in.reference == nullptr) return extractFeatures(*in.recording, fc, config.channels);
    return extractFeatures(deviationRecording(*in.recording, *in.reference, deviationOf(config.classifier_input)), fc,
                           config.channels);
  }

  /// `x` with the planned-motion features of `in` appended when configured.
  FeatureMatrix withMotion(FeatureMatrix x, const LabellingInput& in, const FeatureConfig& fc) const {
    if (!config.motion_features) return x;
    if (in.reference == nullptr) {
      throw InvalidArgument("labelling: recording '" + in.name +
                            "' has windows but no reference run, which the planned-motion features need");
    }
    try {
      return appendColumns(x, extractMotionFeatures(*in.recording, *in.reference, fc, config.channels));
    } catch (const InvalidArgument& e) {
      throw InvalidArgument("labelling: recording '" + in.name + "': " + reason(e));
    }
  }

  FeatureConfig featureConfigOf(const Recording& r) const {
    FeatureConfig fc = config.features;
    fc.sample_rate_hz = r.sampleRateHz();
    return fc;
  }

  /// The reviewed segments of `in`, checked to lie inside it.
  std::vector<const ReviewedSegment*> reviewedOf(const LabellingInput& in) const {
    std::vector<const ReviewedSegment*> reviewed;
    for (const auto& seg : config.reviewed) {
      if (seg.recording != in.name) continue;
      if (seg.event.end > in.recording->frames.size()) {
        throw InvalidArgument("labelling: reviewed segment [" + std::to_string(seg.event.begin) + ", " +
                              std::to_string(seg.event.end) + ") is outside recording '" + in.name + "' (" +
                              std::to_string(in.recording->frames.size()) + " samples)");
      }
      reviewed.push_back(&seg);
    }
    return reviewed;
  }

  /// Windows from reviewed segments: the person's labels replace detector and ground truth, so
  /// a copy without ground truth is labelled.
  void labelReviewed(std::size_t i, const LabellingInput& in, const std::vector<const ReviewedSegment*>& reviewed,
                     std::size_t horizon, LabelledRecording& lr, TrainingSet& part) const {
    const Recording& r = *in.recording;
    Recording unlabelled = deviation && in.reference != nullptr
                               ? deviationRecording(r, *in.reference, deviationOf(config.classifier_input))
                               : r;
    unlabelled.labels.clear();
    unlabelled.events.clear();
    const FeatureConfig fc = featureConfigOf(r);
    const FeatureMatrix x = withMotion(extractFeatures(unlabelled, fc, config.channels), in, fc);
    for (const ReviewedSegment* seg : reviewed) {
      const ContactEvent e[] = {seg->event};
      appendEventWindows(part, unlabelled, x, fc.window - 1, e, seg->label, config.stride, i, false, horizon);
      lr.events.push_back(seg->event);
    }
    lr.note = "labelled from " + std::to_string(reviewed.size()) + " reviewed segments";
  }

  /// Windows inside the detected (or changepoint) `events` with the recording's class, and
  /// inside `false_detections` as `none`.
  void labelEvents(std::size_t i, const LabellingInput& in, const std::vector<ContactEvent>& events,
                   const std::vector<ContactEvent>& false_detections, std::size_t horizon, const LabelledRecording& lr,
                   TrainingSet& part) const {
    const Recording& r = *in.recording;
    const FeatureConfig fc = featureConfigOf(r);
    const FeatureMatrix x = withMotion(sensorFeatures(in, fc), in, fc);  // free-air runs and contact recordings alike
    const std::size_t first = fc.window - 1;
    // Contact tails: a window holds window - 1 samples before its newest.
    const std::size_t tail = config.label_contact_tails ? fc.window - 1 : 0;
    appendEventWindows(part, r, x, first, events, lr.recording_class, config.stride, i,
                       !config.train_unlabelled_contact, horizon, tail);
    appendEventWindows(part, r, x, first, false_detections, ContactClass::kNone, config.stride, i, false, 0, tail);
    if (dbm && taskAwareReference(in)) {
      // Against a reference with the task's contacts those contacts are normal execution:
      // for the DBM classifier they are `none` (HYBRID then calls them task contact).
      for (int& y : part.y)
        if (y == toId(ContactClass::kTaskContact)) y = toId(ContactClass::kNone);
    }
  }

  /// Labels input `i` into `lr` and its windows into `part`.
  void label(std::size_t i, const LabellingInput& in, LabelledRecording& lr, TrainingSet& part) const {
    const Recording& r = *in.recording;
    lr.name = in.name;
    lr.recording_class = recordingClass(r);
    const std::vector<const ReviewedSegment*> reviewed = reviewedOf(in);
    // The contact horizon in samples at this recording's rate (at least 1 when set).
    const std::size_t horizon =
        config.contact_horizon_s > 0.0
            ? std::max<std::size_t>(1,
                                    static_cast<std::size_t>(std::llround(config.contact_horizon_s * r.sampleRateHz())))
            : 0;
    std::vector<ContactEvent> events;
    std::vector<ContactEvent> false_detections;
    if (isTaskReference(r)) {
      lr.note = "skipped: the reference run of its task (not a labelled example)";
    } else if (!reviewed.empty()) {
      labelReviewed(i, in, reviewed, horizon, lr, part);
    } else if (!dbm) {
      events = detectors.tbm->detect(r, config.merge_gap);
    } else if (dbmSkipsTaskContact(in)) {
      lr.note = "skipped: task-contact recordings are not DBM classes (their reference has no task contact)";
    } else if (r.isFreeAir()) {
      // Free-air runs are references; their own DBM detections (against themselves) are empty.
      if (in.reference != nullptr) events = detectors.dbm->detect(r, *in.reference, config.merge_gap);
    } else {
      events = cp_events[i];
      const DistanceDetector& d = *detectors.dbm;
      const DistanceDetector near(config.channels, d.scales(), d.threshold() * config.dbm_none_factor,
                                  d.relativeTolerance());
      false_detections = outside(near.detect(r, *in.reference, config.merge_gap), events);
    }
    if (!events.empty() || !false_detections.empty()) labelEvents(i, in, events, false_detections, horizon, lr, part);
    lr.events.insert(lr.events.end(), events.begin(), events.end());
    lr.events.insert(lr.events.end(), false_detections.begin(), false_detections.end());
    std::sort(lr.events.begin(), lr.events.end(),
              [](const ContactEvent& a, const ContactEvent& b) { return a.begin < b.begin; });
  }
};

}  // namespace

Labelling labelRecordings(std::span<const LabellingInput> inputs, const LabellingConfig& config,
                          const LabellingProgress& progress) {
  checkConfig(config);
  const std::vector<Recording> free_air = freeAirRuns(inputs, config);
  Labelling out;
  out.recordings.resize(inputs.size());
  out.warnings = unknownReviewedRecordings(inputs, config);
  const bool dbm = config.method == DetectionMethod::kDbm;
  const unsigned threads = workerCount(config.threads, inputs.size());
  // The detector and, for DBM, the changepoint events of every contact recording.
  std::vector<std::vector<ContactEvent>> cp_events(inputs.size());
  if (dbm) {
    cp_events = fitDbm(inputs, config, free_air, threads, out);
  } else {
    out.tbm = ThresholdDetector::fit(free_air, config.tbm_k);
  }
  // Windows, recording by recording (in parallel), merged in input order.
  const RecordingLabeller labeller{config, out, cp_events, dbm,
                                   dbm && config.classifier_input != ClassifierInput::kSensors};
  std::vector<TrainingSet> parts(inputs.size());
  std::size_t done = 0;
  std::mutex progress_mutex;
  parallelFor(inputs.size(), threads, [&](std::size_t i) {
    labeller.label(i, inputs[i], out.recordings[i], parts[i]);
    if (progress) {
      std::lock_guard lock(progress_mutex);  // count under the lock so "k/n" never runs backwards
      progress(++done, inputs.size());
    }
  });
  const std::optional<ContactClass> drop = dbm ? std::optional<ContactClass>(ContactClass::kTaskContact) : std::nullopt;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    LabelledRecording& lr = out.recordings[i];
    lr.windows = appendRows(out.set, parts[i], drop);
    lr.used = lr.windows > 0;
    if (!lr.used && lr.note.empty()) lr.note = lr.events.empty() ? "no detected event" : "no window inside its events";
  }
  return out;
}

std::string segmentsCsv(const Labelling& labelling, std::span<const LabellingInput> inputs) {
  std::string out = "recording,event,begin_sample,end_sample,begin_s,end_s,label\n";
  for (std::size_t i = 0; i < inputs.size() && i < labelling.recordings.size(); ++i) {
    const LabelledRecording& lr = labelling.recordings[i];
    const Recording& r = *inputs[i].recording;
    int id = 0;
    for (const auto& e : lr.events) {
      if (e.begin >= e.end || e.end > r.frames.size()) continue;
      out += inputs[i].name + ',' + std::to_string(++id) + ',' + std::to_string(e.begin) + ',' + std::to_string(e.end) +
             ',';
      appendShortest(out, r.frames[e.begin].t);
      out += ',';
      appendShortest(out, r.frames[e.end - 1].t);
      out += ',';
      out += toString(lr.recording_class.value_or(ContactClass::kNone));
      out += '\n';
    }
  }
  return out;
}

std::vector<ReviewedSegment> parseSegmentsCsv(std::string_view csv, const std::string& source) {
  std::vector<ReviewedSegment> out;
  std::istringstream in{std::string(csv)};
  std::string line;
  std::size_t line_no = 0;
  auto fail = [&](const std::string& why) {
    throw InvalidArgument(source + ":" + std::to_string(line_no) + ": " + why);
  };
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> cells;
    std::size_t start = 0;
    for (;;) {
      const std::size_t comma = line.find(',', start);
      cells.push_back(line.substr(start, comma - start));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    if (line_no == 1 && !cells.empty() && cells[0] == "recording") continue;  // header
    if (cells.size() != 7)
      fail("expected 7 columns (recording,event,begin_sample,end_sample,begin_s,end_s,label), got " +
           std::to_string(cells.size()));
    auto parseIndex = [&](const std::string& s, const char* what) {
      std::size_t v = 0;
      const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
      if (ec != std::errc() || p != s.data() + s.size()) fail(std::string("malformed ") + what + " '" + s + "'");
      return v;
    };
    ReviewedSegment seg;
    seg.recording = cells[0];
    if (seg.recording.empty()) fail("empty recording name");
    seg.event.begin = parseIndex(cells[2], "begin_sample");
    seg.event.end = parseIndex(cells[3], "end_sample");
    if (seg.event.begin >= seg.event.end) fail("begin_sample must be < end_sample");
    const auto label = parseContactClass(cells[6]);
    if (!label) fail("unknown label '" + cells[6] + "' (none, task_contact, control_contact, collision)");
    seg.label = *label;
    out.push_back(std::move(seg));
  }
  return out;
}

}  // namespace cep::trainer
