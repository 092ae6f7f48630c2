// `cep separability` and `cep stats`: offline analyses of a folder of recordings for the
// realism and "not too easy" reports of the robot twin (issue 3).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <numeric>
#include <sstream>

#include "cep/core/error.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/analysis/recording_stats.hpp"
#include "cep/analysis/separability.hpp"
#include "cep/core/training_set.hpp"
#include "cep/io/dataset_directory.hpp"
#include "cep/io/recording_file.hpp"
#include "commands.hpp"

namespace cep::cli {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using namespace analysis;  // the reports this file prints

struct Loaded {
  std::string name;   ///< the file name
  std::string kind;   ///< metadata `kind`, "?" when absent
  Recording rec;
  Split split = Split::kUnassigned;  ///< manifest field, else metadata `split`
};

/// Reads the recordings of `dir` (io::listDatasetDirectory), keeping those of `split` when one is
/// asked for, and skipping the tasks' reference runs. `each` runs per kept recording (index,
/// loaded) and returns the detail of its progress line.
template <class Each>
std::vector<std::string> forEachRecording(const fs::path& dir, const std::optional<Split>& split, std::ostream& log,
                                          Each each) {
  const io::DatasetDirectory listed = io::listDatasetDirectory(dir);
  const std::size_t n = listed.recordings.size();
  std::vector<std::string> names;
  for (std::size_t i = 0; i < n; ++i) {
    const auto t0 = Clock::now();
    const io::DirectoryEntry& entry = listed.recordings[i];
    Loaded l{entry.file, {}, io::readRecordingFile(entry.path), Split::kUnassigned};
    l.kind = l.rec.meta("kind").value_or("?");
    l.split = io::splitOf(entry, l.rec);
    const std::string at = "[" + std::to_string(i + 1) + "/" + std::to_string(n) + "] " + l.name;
    if (split && l.split != *split) {
      log << at << ": skipped (split " << (l.split == Split::kUnassigned ? "none" : toString(l.split)) << ")\n";
      continue;
    }
    if (isTaskReference(l.rec)) {
      log << at << ": skipped (the reference run of its task)\n";
      continue;
    }
    const std::string detail = each(names.size(), l);
    names.push_back(l.name);
    const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    log << at << " (" << l.kind << "): " << detail << " (" << std::fixed << std::setprecision(2) << secs << " s)\n"
        << std::defaultfloat;
  }
  if (names.empty()) {
    throw Error("--split " + std::string(split ? toString(*split) : "") + ": no recording of that split in " +
                dir.string());
  }
  return names;
}

std::string num(double v, int precision) {
  if (std::isnan(v)) return "—";
  std::ostringstream s;
  s << std::fixed << std::setprecision(precision) << v;
  return s.str();
}

std::string pct(double v) {
  return num(100.0 * v, 1) + " %";
}

std::pair<ContactClass, ContactClass> parsePair(const std::string& text) {
  const auto comma = text.find(',');
  if (comma == std::string::npos) {
    throw InvalidArgument("--classes '" + text + "': expected two class names separated by a comma");
  }
  const std::string a = text.substr(0, comma), b = text.substr(comma + 1);
  const auto ca = parseContactClass(a), cb = parseContactClass(b);
  for (const auto& [name, c] : {std::pair{a, ca}, std::pair{b, cb}}) {
    if (!c || *c == ContactClass::kNone) {
      throw InvalidArgument("--classes: '" + name +
                            "' is not a contact class (task_contact, control_contact, collision)");
    }
  }
  if (*ca == *cb) throw InvalidArgument("--classes '" + text + "': the two classes must differ");
  return {*ca, *cb};
}

void emit(const std::string& report, const std::optional<fs::path>& path, std::ostream& out) {
  out << report;
  if (!path) return;
  std::ofstream f(*path, std::ios::trunc);
  if (!f) throw Error("cannot write " + path->string());
  f << report;
  if (!f.flush()) throw Error("cannot write " + path->string());
}

std::string describeRule(const ThresholdRule& r, const std::vector<std::string>& names, ContactClass a) {
  std::ostringstream s;
  s << toString(a) << " iff " << names[r.feature] << (r.greater_is_a ? " > " : " <= ") << std::setprecision(6) << r.cut;
  return s.str();
}

/// The section of `cep separability`'s report for class a against class b: the best rules
/// in-sample, leave-one-recording-out, and (with `test_recordings`) train → test.
void appendPairReport(std::ostream& md, std::span<const EventSummary> events, const std::vector<std::string>& names,
                      std::span<const std::size_t> window_only, ContactClass a, ContactClass b, std::size_t top,
                      const std::vector<std::size_t>* test_recordings) {
  std::map<ContactClass, std::size_t> per_class, test_per_class;
  for (const auto& e : events) {
    ++per_class[e.cls];
    if (test_recordings != nullptr &&
        std::find(test_recordings->begin(), test_recordings->end(), e.recording) != test_recordings->end()) {
      ++test_per_class[e.cls];
    }
  }
  md << "\n## " << toString(a) << " (A) vs " << toString(b) << " (B)\n\n";
  if (per_class[a] == 0 || per_class[b] == 0) {
    md << "Not enough events: " << toString(a) << ' ' << per_class[a] << ", " << toString(b) << ' ' << per_class[b]
       << ".\n";
    return;
  }
  const auto rules = bestSingleThresholdRules(events, a, b, top);
  md << "| rank | feature | rule | balanced accuracy |\n|---:|---|---|---:|\n";
  for (std::size_t k = 0; k < rules.size(); ++k) {
    md << "| " << k + 1 << " | `" << names[rules[k].feature] << "` | " << describeRule(rules[k], names, a) << " | "
       << pct(rules[k].balanced_accuracy) << " |\n";
  }
  const auto loro = leaveOneRecordingOut(events, a, b);
  const auto rules_w = bestSingleThresholdRules(events, a, b, 1, window_only);
  const auto loro_w = leaveOneRecordingOut(events, a, b, window_only);
  auto loroLine = [&](const HeldOutAccuracy& h) {
    std::ostringstream s;
    s << pct(h.balanced_accuracy) << " (A " << h.correct_a << "/" << h.events_a << ", B " << h.correct_b << "/"
      << h.events_b << "; " << h.folds << (h.folds == 1 ? " fold, " : " folds, ") << h.folds_without_rule
      << " without a rule)";
    return s.str();
  };
  md << "\n| figure | all summaries | window features only |\n|---|---|---|\n";
  md << "| best rule, in-sample | " << (rules.empty() ? "—" : pct(rules[0].balanced_accuracy)) << " | "
     << (rules_w.empty() ? "—" : pct(rules_w[0].balanced_accuracy)) << " |\n";
  md << "| best rule | " << (rules.empty() ? "—" : "`" + describeRule(rules[0], names, a) + "`") << " | "
     << (rules_w.empty() ? "—" : "`" + describeRule(rules_w[0], names, a) + "`") << " |\n";
  md << "| leave-one-recording-out | " << loroLine(loro) << " | " << loroLine(loro_w) << " |\n";
  // The split a trained model is evaluated on (`cep-trainer evaluate`): comparable with it.
  if (test_recordings != nullptr && test_per_class[a] > 0 && test_per_class[b] > 0) {
    md << "| rule from split train, scored on split test | "
       << loroLine(heldOutRecordings(events, *test_recordings, a, b)) << " | "
       << loroLine(heldOutRecordings(events, *test_recordings, a, b, window_only)) << " |\n";
  }
}

/// One recording's free-air residuals, for `cep stats`.
struct ResidualRow {
  std::string name, kind;
  ResidualStats res;
};

/// `cep stats`' residual table (per recording, then pooled over free-air recordings and over
/// the contact-free samples of the others) and the pooled free-air bias.
void appendResidualTables(std::ostream& md, const std::vector<ResidualRow>& rows) {
  md << "## Free-air residuals (RMS over contact-free samples)\n\n"
        "Contact-free: every sample of a `free_air` recording; elsewhere samples with event 0 and no contact "
        "label. tau_ext in Nm, force in N, moment in Nm.\n\n";
  md << "| recording | kind | samples |";
  for (int j = 1; j <= 7; ++j) md << " tau" << j << " |";
  for (const char* d : {"fx", "fy", "fz", "mx", "my", "mz"}) md << ' ' << d << " |";
  md << "\n|---|---|---:|";
  for (int k = 0; k < 13; ++k) md << "---:|";
  md << '\n';
  auto resRow = [&](const std::string& name, const std::string& kind, const ResidualStats& r) {
    md << "| " << name << " | " << kind << " | " << r.samples << " |";
    for (double v : r.tau_rms) md << ' ' << num(v, 3) << " |";
    for (double v : r.wrench_rms) md << ' ' << num(v, 3) << " |";
    md << '\n';
  };
  std::vector<ResidualStats> free_air, contact_free;
  for (const auto& r : rows) {
    resRow(r.name, r.kind, r.res);
    (r.kind == toString(RecordingKind::kFreeAir) ? free_air : contact_free).push_back(r.res);
  }
  if (!free_air.empty()) resRow("**pooled: free_air recordings**", "free_air", poolResiduals(free_air));
  if (!contact_free.empty()) resRow("**pooled: contact-free samples of the others**", "—", poolResiduals(contact_free));
  if (!free_air.empty()) {
    const auto p = poolResiduals(free_air);
    md << "\nBias (mean) of the pooled free-air residual: tau";
    for (double v : p.tau_mean) md << ' ' << num(v, 3);
    md << " Nm; wrench (N, Nm)";
    for (double v : p.wrench_mean) md << ' ' << num(v, 3);
    md << ".\n";
  }

}

}  // namespace

int runSeparability(const SeparabilityCliOptions& o, std::ostream& out, std::ostream& log) {
  if (o.top == 0) throw InvalidArgument("--top must be at least 1");
  std::vector<std::pair<ContactClass, ContactClass>> pairs;
  for (const auto& p : o.class_pairs) pairs.push_back(parsePair(p));
  const auto t0 = Clock::now();
  std::vector<EventSummary> events;
  std::optional<ChannelSet> channels;
  std::string first_name;
  std::size_t skipped_total = 0, with_events = 0;
  SeparabilityOptions options;
  options.merge_gap = o.merge_gap;
  options.motion_features = o.motion_features;
  std::vector<std::size_t> test_recordings;  // indices of recordings of split `test`
  bool has_train = false;
  const auto names_read = forEachRecording(o.recordings, o.split, log, [&](std::size_t index, Loaded& l) {
    const bool is_test = l.split == Split::kTest;
    if (is_test) test_recordings.push_back(index);
    if (l.split == Split::kTrain) has_train = true;
    if (!channels) {
      channels = l.rec.channels;
      first_name = l.name;
    } else if (!(l.rec.channels == *channels)) {
      throw InvalidArgument(l.name + " has other channels than " + first_name + " (" +
                            l.rec.channels.missing(*channels) + " missing / extra " +
                            channels->missing(l.rec.channels) + "): summaries would not align");
    }
    std::size_t skipped = 0;
    // The reference run of the recording's task, a file of the same folder (metadata `reference`).
    std::optional<Recording> reference;
    const auto ref_name = l.rec.meta("reference");
    if (o.motion_features && ref_name && !ref_name->empty()) {
      // Named with or without its .csv.
      fs::path ref_path = o.recordings / *ref_name;
      if (!fs::is_regular_file(ref_path)) ref_path = o.recordings / (*ref_name + ".csv");
      if (!fs::is_regular_file(ref_path)) {
        throw InvalidArgument(l.name + ": its reference '" + *ref_name + "' is not a file of " + o.recordings.string());
      }
      reference = cep::io::readRecordingFile(ref_path);
    }
    std::vector<EventSummary> s;
    try {
      s = summariseEvents(l.rec, index, options, &skipped, reference ? &*reference : nullptr);
    } catch (const InvalidArgument& e) {
      throw InvalidArgument(l.name + ": " + reason(e));
    }
    skipped_total += skipped;
    if (!s.empty()) ++with_events;
    const std::string detail =
        std::to_string(s.size()) + " events summarised" + (skipped ? ", " + std::to_string(skipped) + " skipped" : "");
    events.insert(events.end(), std::make_move_iterator(s.begin()), std::make_move_iterator(s.end()));
    return detail;
  });
  const auto names = summaryNames(*channels, o.motion_features);
  std::vector<std::size_t> window_only(names.size() - kEventDescriptorCount);
  std::iota(window_only.begin(), window_only.end(), std::size_t{0});

  std::map<ContactClass, std::size_t> per_class;
  for (const auto& e : events) ++per_class[e.cls];
  std::ostringstream md;
  md << "# Separability by a single threshold\n\n";
  md << "Recordings: " << names_read.size() << " read from `" << o.recordings.string() << "`"
     << (o.split ? " (split " + std::string(toString(*o.split)) + ")" : "") << ", " << with_events << " with contact events. Events:";
  for (const auto& [c, n] : per_class) md << ' ' << toString(c) << ' ' << n << ';';
  md << " skipped " << skipped_total << " (no class, or no full window in the decision window).";
  if (o.merge_gap > 0) md << " Runs of one event id less than " << o.merge_gap << " samples apart count as one event.";
  md << "\n\n";
  md << "Per event, each of the " << window_only.size()
     << " window features is the median over the windows ending in the first "
     << num(1000.0 * options.decision_window_s, 0)
     << " ms after onset (first sample with contact_force > 1 N); the four `event_*` descriptors "
        "cover the whole event and are not known at decision time. A rule is one feature, one cut, "
        "one direction; its score is the balanced event accuracy (recall A + recall B) / 2. "
        "Leave-one-recording-out (LORO) chooses feature and cut without the held-out recording — "
        "the honest figure.\n";
  for (const auto& [a, b] : pairs) {
    appendPairReport(md, events, names, window_only, a, b, o.top, has_train ? &test_recordings : nullptr);
  }
  md << "\nComputed in " << num(std::chrono::duration<double>(Clock::now() - t0).count(), 1) << " s.\n";
  emit(md.str(), o.out, out);
  return 0;
}

int runStats(const StatsCliOptions& o, std::ostream& out, std::ostream& log) {
  std::vector<ResidualRow> rows;
  std::vector<EventStats> events;
  std::vector<std::string> rec_names;
  std::vector<double> starts;  // t of each event's first sample [s]
  forEachRecording(o.recordings, o.split, log, [&](std::size_t index, Loaded& l) {
    rows.push_back({l.name, l.kind, freeAirResiduals(l.rec)});
    EventStatsOptions so;
    so.merge_gap = o.merge_gap;
    auto ev = eventStats(l.rec, index, so);
    const std::string detail =
        std::to_string(ev.size()) + " events, " + std::to_string(rows.back().res.samples) + " contact-free samples";
    for (const auto& e : ev) starts.push_back(l.rec.frames[e.begin].t);
    events.insert(events.end(), ev.begin(), ev.end());
    rec_names.push_back(l.name);
    return detail;
  });

  std::ostringstream md;
  md << "# Recording statistics\n\n";
  md << rows.size() << " recordings from `" << o.recordings.string() << "`"
     << (o.split ? " (split " + std::string(toString(*o.split)) + ")" : "") << ", " << events.size() << " classified contact events"
     << (o.merge_gap > 0 ? " (runs of one event id less than " + std::to_string(o.merge_gap) + " samples apart merged)"
                         : "")
     << ".\n\n";
  appendResidualTables(md, rows);

  auto dist = [](const Distribution& d, double scale, int precision) {
    if (d.count == 0) return std::string("—");
    return num(scale * d.median, precision) + " (" + num(scale * d.p10, precision) + "–" +
           num(scale * d.p90, precision) + ")";
  };
  md << "\n## Contact events per class\n\n"
        "Median (10 %–90 % percentile) over the events. Rise 10→90 %: main rising edge of contact_force; "
        "1 N→peak: from the onset crossing to the peak sample; steady force: median over the middle 50 % "
        "of the event (meaningful for task contacts).\n\n";
  const auto classes = aggregateByClass(events);
  md << "| class | events | peak force [N] | rise 10→90 % [ms] | rise 1 N→peak [ms] | duration [s] | steady force [N] "
        "| "
        "peak ‖tau_ext‖ [Nm] | peak wrist force [N] |\n|---|---:|---|---|---|---|---|---|---|\n";
  for (const auto& c : classes) {
    md << "| " << toString(c.cls) << " | " << c.events << " | " << dist(c.peak_force_n, 1, 1) << " | "
       << dist(c.rise_10_90_s, 1000, 1) << " | " << dist(c.rise_onset_to_peak_s, 1000, 1) << " | "
       << dist(c.duration_s, 1, 2) << " | " << dist(c.steady_force_n, 1, 1) << " | " << dist(c.peak_tau_norm, 1, 1)
       << " | " << dist(c.peak_wrist_force, 1, 1) << " |\n";
  }
  md << "\nImpact phase only (event start to 200 ms after onset: the first peak, before any clamping or "
        "pushing that follows):\n\n| class | impact peak force [N] | impact rise 10→90 % [ms] | "
        "impact rise 1 N→peak [ms] |\n|---|---|---|---|\n";
  for (const auto& c : classes) {
    md << "| " << toString(c.cls) << " | " << dist(c.impact_peak_force_n, 1, 1) << " | "
       << dist(c.impact_rise_10_90_s, 1000, 1) << " | " << dist(c.impact_rise_onset_to_peak_s, 1000, 1) << " |\n";
  }
  md << "\n## Events\n\n| recording | event | class | t [s] | duration [s] | peak force [N] | rise 10→90 % [ms] | "
        "rise 1 N→peak [ms] | impact peak [N] | impact rise 10→90 % [ms] | steady force [N] | peak ‖tau_ext‖ [Nm] | "
        "peak wrist force [N] |\n|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  auto opt = [](const std::optional<double>& v, double scale, int precision) {
    return v ? num(scale * *v, precision) : std::string("—");
  };
  for (std::size_t k = 0; k < events.size(); ++k) {
    const EventStats& e = events[k];
    md << "| " << rec_names[e.recording] << " | " << e.id << " | " << toString(e.cls) << " | " << num(starts[k], 3)
       << " | " << num(e.duration_s, 3) << " | " << opt(e.peak_force_n, 1, 1) << " | " << opt(e.rise_10_90_s, 1000, 1)
       << " | " << opt(e.rise_onset_to_peak_s, 1000, 1) << " | " << opt(e.impact_peak_force_n, 1, 1) << " | "
       << opt(e.impact_rise_10_90_s, 1000, 1) << " | " << opt(e.steady_force_n, 1, 1) << " | "
       << num(e.peak_tau_norm, 2) << " | " << num(e.peak_wrist_force, 2) << " |\n";
  }
  emit(md.str(), o.out, out);
  return 0;
}

}  // namespace cep::cli
