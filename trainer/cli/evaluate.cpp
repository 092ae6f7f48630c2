// `cep-trainer evaluate`: held-out recordings replayed frame by frame through a registry model,
// scored with the SPEC §7 metrics of cep::analysis and printed (and written as JSON).
#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "cep/analysis/evaluation.hpp"
#include "cep/core/contact_event_pipeline.hpp"
#include "cep/core/error.hpp"
#include "cep/core/model_artifact.hpp"
#include "cep/core/name_rule.hpp"
#include "cep/core/number_format.hpp"
#include "cep/core/training_set.hpp"
#include "cep/io/dataset_directory.hpp"
#include "cep/io/recording_file.hpp"
#include "cep/registry/registry.hpp"
#include "cep/trainer/replay.hpp"
#include "commands.hpp"

namespace cep::trainer::cli {
namespace {

using nlohmann::json;

/// The recordings an evaluation replays (`names`, in order) and every recording it loaded, by
/// name (the references DBM needs among them).
struct Selection {
  std::vector<std::string> names;
  std::map<std::string, Recording> pool;
  /// What was searched and what it held, for the error when nothing is selected.
  std::string searched;
  std::map<std::string, std::size_t> splits_seen;  ///< split name ("none") -> recordings
  std::set<std::string> tasks_seen;
  bool directory_without_manifest = false;
  bool split_metadata_seen = false;                 ///< a directory's recording carries `split`
};

std::string splitName(std::optional<Split> s) {
  return !s ? "all" : *s == Split::kUnassigned ? "none" : std::string(toString(*s));
}

/// Whether a recording of `split` and `task` named `name` is replayed.
bool selected(const EvaluateOptions& o, const std::string& name, Split split, const std::string& task) {
  if (!o.names.empty()) return std::find(o.names.begin(), o.names.end(), name) != o.names.end();
  // As in training (TrainingSpec::split): a recording without a split counts as train.
  if (o.split && split != *o.split && !(split == Split::kUnassigned && *o.split == Split::kTrain)) return false;
  return !o.task || task == *o.task;
}

/// Counts what the search found; returns whether the recording is selected (and lists it).
bool note(Selection& s, const std::string& name, Split split, const std::string& task, const EvaluateOptions& o) {
  ++s.splits_seen[splitName(split)];
  if (!task.empty()) s.tasks_seen.insert(task);
  if (!selected(o, name, split, task)) return false;
  s.names.push_back(name);
  return true;
}

Selection fromDirectory(const EvaluateOptions& o) {
  const io::DatasetDirectory dir = io::listDatasetDirectory(*o.recordings);
  Selection s;
  s.searched = o.recordings->string();
  s.directory_without_manifest = !dir.has_manifest;
  for (const auto& e : dir.recordings) {
    Recording r = io::readRecordingFile(e.path);
    s.split_metadata_seen = s.split_metadata_seen || r.meta("split").has_value();
    note(s, e.name, io::splitOf(e, r), r.meta("task").value_or(""), o);
    s.pool.emplace(e.name, std::move(r));
  }
  return s;
}

Selection fromRegistry(const registry::Registry& reg, const EvaluateOptions& o) {
  Selection s;
  s.searched = "the registry " + o.registry.string();
  for (const auto& r : reg.listRecordings()) {
    const Split split = r.split;
    if (note(s, r.name, split, r.task, o)) s.pool.emplace(r.name, reg.loadRecording(r.id));
  }
  for (const auto& name : std::vector<std::string>(s.names)) {  // the references they name
    const auto ref = s.pool.at(name).meta("reference");
    if (!ref || ref->empty() || s.pool.count(*ref) != 0) continue;
    if (const auto r = reg.recordingByName(*ref)) s.pool.emplace(*ref, reg.loadRecording(r->id));
  }
  return s;
}

/// Why nothing was selected, with what the search found and how to get what was meant.
[[noreturn]] void nothingSelected(const Selection& s, const EvaluateOptions& o) {
  std::ostringstream m;
  m << "no recordings to evaluate in " << s.searched << " (split " << splitName(o.split);
  if (o.task) m << ", task \"" << *o.task << "\"";
  m << "); it holds";
  if (s.splits_seen.empty()) m << " no recordings;";
  for (const auto& [split, n] : s.splits_seen) m << ' ' << n << " of split " << split << ',';
  if (o.task) {
    m << " tasks:";
    for (const auto& t : s.tasks_seen) m << ' ' << t;
    m << ';';
  }
  if (s.directory_without_manifest && !s.split_metadata_seen) {
    m << " the directory has no manifest.json (cep-sim dataset writes one; cep-sim run does not) and no recording "
         "carries a `split` metadata line;";
  }
  m << (o.task ? " check --task, or pass --split all to replay every split" : " pass --split all to replay every recording");
  throw Error(m.str());
}

/// The pipeline inputs of the selected recordings, each with its reference (DBM, HYBRID).
std::vector<LabellingInput> replayInputs(const Selection& s, DetectionMethod method, bool named) {
  std::vector<LabellingInput> inputs;
  for (const auto& name : s.names) {
    const Recording& r = s.pool.at(name);
    if (isTaskReference(r)) {  // the task's nominal run: a reference, not an example
      if (named) throw Error("--recording " + name + ": it is the reference run of its task, not an example to score");
      continue;
    }
    // Free-air runs without ground truth are skipped by the replay; with it they count false stops.
    LabellingInput in{name, &r, nullptr};
    if (const auto ref = r.meta("reference"); ref && s.pool.count(*ref) != 0) in.reference = &s.pool.at(*ref);
    if (method != DetectionMethod::kTbm && in.reference == nullptr) {
      if (r.isFreeAir()) in.reference = &r;  // a reference run against itself
      else if (r.kind() == RecordingKind::kTaskContact) continue;  // not a DBM class, and no task reference
    }
    inputs.push_back(in);
  }
  return inputs;
}


std::string horizonText(double seconds) { return "onset + " + std::to_string(std::lround(seconds * 1000)) + " ms"; }

void printConfusion(const analysis::Evaluation& all, std::ostream& out) {
  out << "  " << std::left << std::setw(17) << "truth \\ verdict";
  for (ContactClass c : kAllContactClasses) out << std::right << std::setw(17) << toString(c);
  out << '\n';
  for (ContactClass t : kAllContactClasses) {
    out << "  " << std::left << std::setw(17) << toString(t);
    for (ContactClass v : kAllContactClasses) out << std::right << std::setw(17) << all.confusion[toId(t)][toId(v)];
    out << '\n';
  }
}

void printTwoWay(const char* title, const analysis::TwoWayDecision& d, const char* a_reading, const char* b_reading,
                 const std::string& horizon, std::ostream& out) {
  out << "  " << title << " at " << horizon << ": " << toString(d.a) << a_reading << ' ' << d.a_right.right << '/'
      << d.a_right.total << ' ' << toString(d.b) << b_reading << ' ' << d.b_right.right << '/' << d.b_right.total
      << "; balanced " << percent(d.balanced()) << '\n';
}

void printSummary(const analysis::Evaluation& all, const analysis::EvaluationSummary& s, std::ostream& out) {
  const std::string horizon = horizonText(s.decision_horizon_s);
  out << "  instance accuracy " << percent(all.instanceAccuracy()) << " over " << all.labelled_samples
      << " labelled samples\n";
  printConfusion(all, out);
  out << "  strict event accuracy:";
  for (const auto& k : s.classes) out << ' ' << toString(k.truth) << ' ' << k.strict.right << '/' << k.strict.total;
  out << "; all " << percent(all.eventAccuracy()) << '\n';
  if (s.task_and_control.total != 0) {
    out << "  task and control events: " << s.task_and_control.right << '/' << s.task_and_control.total << " = "
        << percent(s.task_and_control.fraction()) << '\n';
  }
  // Beside the strict metric: the first non-none verdict alone (the decision the reaction
  // follows first), and the verdict in force at the decision horizon (where the
  // single-threshold rules of `cep separability` decide).
  const auto verdictLine = [&](const std::string& title, auto tally, const std::optional<double>& balanced) {
    out << "  " << title << ':';
    for (const auto& k : s.classes) out << ' ' << toString(k.truth) << ' ' << tally(k).right << '/' << tally(k).total;
    if (balanced) out << "; task vs control balanced " << percent(*balanced);
    out << '\n';
  };
  verdictLine("first verdict right", [](const analysis::ClassEvents& k) { return k.first_verdict; },
              s.first_verdict_task_control_balanced);
  verdictLine("verdict at " + horizon + " right", [](const analysis::ClassEvents& k) { return k.decision_verdict; },
              s.decision_task_control_balanced);
  if (s.task_vs_human) printTwoWay("task vs human contact", *s.task_vs_human, "", " (control or collision)", horizon, out);
  if (s.control_vs_collision) printTwoWay("control vs collision", *s.control_vs_collision, " (not collision)", "", horizon, out);
  out << "  false stops " << all.false_stops << ", missed collisions " << all.missed_collisions << '\n';
  out << "  median latency (onset > 1 N to first correct verdict / stop):";
  for (const auto& k : s.classes) {
    if (k.median_latency_s) out << ' ' << toString(k.truth) << ' ' << std::lround(*k.median_latency_s * 1000) << " ms";
  }
  out << "\n\n";
}

json summaryJson(std::int64_t version, const std::string& method, std::size_t recordings, const analysis::Evaluation& all,
                 const analysis::EvaluationSummary& s) {
  json j = {{"model_version", version},
            {"method", method},
            {"recordings", recordings},
            {"decision_horizon_s", s.decision_horizon_s},
            {"instance_accuracy", all.instanceAccuracy()},
            {"false_stops", all.false_stops},
            {"missed_collisions", all.missed_collisions},
            {"events", json::object()}};
  for (const auto& k : s.classes) {
    j["events"][std::string(toString(k.truth))] = {
        {"correct", k.strict.right},
        {"total", k.strict.total},
        {"median_latency_s", k.median_latency_s ? json(*k.median_latency_s) : json(nullptr)},
        {"first_verdict_correct", k.first_verdict.right},
        {"decision_verdict_correct", k.decision_verdict.right}};
  }
  if (s.task_and_control.total != 0) j["task_control_event_accuracy"] = s.task_and_control.fraction();
  if (s.first_verdict_task_control_balanced) {
    j["first_verdict_correct_task_control_balanced"] = *s.first_verdict_task_control_balanced;
  }
  if (s.decision_task_control_balanced) j["decision_verdict_correct_task_control_balanced"] = *s.decision_task_control_balanced;
  if (s.task_vs_human) j["decision_task_vs_human_balanced"] = s.task_vs_human->balanced();
  if (s.control_vs_collision) j["decision_control_vs_collision_balanced"] = s.control_vs_collision->balanced();
  return j;
}

void printPerRecording(const std::vector<ReplayResult>& results, std::ostream& out) {
  for (const auto& r : results) {
    std::size_t ok = 0;
    for (const auto& e : r.evaluation.events) ok += e.correct ? 1 : 0;
    out << "  " << std::left << std::setw(28) << r.name << " instances " << std::setw(9)
        << percent(r.evaluation.instanceAccuracy(), 1) << " events " << ok << '/' << r.evaluation.events.size()
        << "  false stops " << r.evaluation.false_stops << '\n';
  }
}

/// One CSV per replayed recording: time, detection, verdicts, probabilities, reaction, truth.
void writeDumps(const std::filesystem::path& dir, const std::vector<ReplayResult>& results, const Selection& s) {
  std::filesystem::create_directories(dir);
  for (const auto& r : results) {
    const Recording& rec = s.pool.at(r.name);
    // Names become file names: one that breaks the rule (stored before the registry checked
    // names) must not lead out of `dir`.
    if (const std::string problem = nameProblem(r.name); !problem.empty()) {
      throw Error("--dump: recording name '" + quoteExcerpt(r.name) + "' cannot be a file name: " + problem);
    }
    const std::filesystem::path path = dir / (r.name + ".csv");
    std::ofstream f(path);
    f << "t,detected,verdict,frame_verdict,p_none,p_task_contact,p_control_contact,p_collision,reaction,label,event\n";
    for (std::size_t i = 0; i < r.verdicts.size(); ++i) {
      f << rec.frames[i].t << ',' << (r.detected[i] ? 1 : 0) << ',' << toString(r.verdicts[i]) << ','
        << toString(r.frame_verdicts[i]) << ',';
      for (double p : r.probabilities[i]) f << toShortest(p) << ',';
      f << toString(r.reactions[i]) << ','
        << (i < rec.labels.size() && rec.labels[i] ? toString(*rec.labels[i]) : std::string_view()) << ','
        << (i < rec.events.size() ? rec.events[i] : 0) << '\n';
    }
    if (!f) throw Error("cannot write " + path.string());
  }
}

}  // namespace

int runEvaluate(const EvaluateOptions& o, std::ostream& out) {
  if (!(o.decision_horizon_s >= 0.0) || !std::isfinite(o.decision_horizon_s)) {
    throw InvalidArgument("--decision-horizon must be a finite time >= 0 s");
  }
  registry::Registry reg = openExistingRegistry(o.registry);
  std::int64_t version = o.version;
  if (version == 0) {
    const auto active = reg.activeModel();
    if (!active) throw Error("no active model in " + o.registry.string() + "; name a version");
    version = active->version;
  }
  const auto info = reg.model(version);
  if (!info) throw registry::NotFoundError("no model version " + std::to_string(version) + " in " + o.registry.string());
  auto model = std::make_shared<const PipelineModel>(parseArtifact(reg.modelArtifact(version), "model " + std::to_string(version)));

  const Selection s = o.recordings ? fromDirectory(o) : fromRegistry(reg, o);
  for (const auto& name : o.names) {
    if (std::find(s.names.begin(), s.names.end(), name) == s.names.end()) {
      throw Error("--recording " + name + ": no such recording in " + s.searched);
    }
  }
  if (s.names.empty()) nothingSelected(s, o);
  ReplayOptions replay_options;
  replay_options.hold_frames = o.hold_frames;
  replay_options.filter = o.filter;
  replay_options.evaluation.decision_horizon_s = o.decision_horizon_s;
  const auto results = replayRecordings(model, replayInputs(s, model->artifact().method, !o.names.empty()), replay_options);
  analysis::Evaluation all;
  for (const auto& r : results) all.merge(r.evaluation);
  const analysis::EvaluationSummary summary = analysis::summarise(all, o.decision_horizon_s);

  out << "model v" << version << " (" << info->method << ") on " << results.size() << " recordings"
      << (o.names.empty() ? " of split " + splitName(o.split) : std::string(" named by --recording"))
      << (o.task ? " of task " + *o.task : std::string()) << ", replayed frame by frame:\n";
  printSummary(all, summary, out);
  printPerRecording(results, out);
  if (o.dump_dir) writeDumps(*o.dump_dir, results, s);
  if (o.json_out) {
    std::ofstream f(*o.json_out);
    f << summaryJson(version, info->method, results.size(), all, summary).dump(2) << '\n';
    if (!f) throw Error("cannot write " + o.json_out->string());
  }
  return 0;
}

}  // namespace cep::trainer::cli
