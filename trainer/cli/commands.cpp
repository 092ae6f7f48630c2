#include "commands.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <mutex>
#include <set>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cep/core/contact_event_pipeline.hpp"
#include "cep/core/error.hpp"
#include "cep/core/evaluation.hpp"
#include "cep/core/model_artifact.hpp"
#include "cep/core/name_rule.hpp"
#include "cep/core/number_format.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/registry/registry.hpp"
#include "cep/trainer/labelling.hpp"
#include "cep/trainer/registry_job_control.hpp"
#include "cep/trainer/replay.hpp"

namespace cep::trainer::cli {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;


std::vector<std::filesystem::path> csvFiles(const std::filesystem::path& dir) {
  if (!std::filesystem::is_directory(dir)) throw Error(dir.string() + " is not a directory");
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.is_regular_file() && e.path().extension() == ".csv") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) throw Error("no .csv recordings in " + dir.string());
  return files;
}

/// file name -> split from DIR/manifest.json (cep-sim dataset), empty when there is none.
std::map<std::string, std::string> manifestSplits(const std::filesystem::path& dir) {
  std::map<std::string, std::string> out;
  const auto path = dir / "manifest.json";
  if (!std::filesystem::exists(path)) return out;
  const json m = json::parse(readFile(path), nullptr, false);
  if (m.is_discarded() || !m.contains("recordings") || !m["recordings"].is_array()) {
    throw Error(path.string() + ": not a dataset manifest (expected an object with a 'recordings' array)");
  }
  for (const auto& r : m["recordings"]) {
    if (r.contains("file") && r["file"].is_string() && r.contains("split") && r["split"].is_string()) {
      out[r["file"].get<std::string>()] = r["split"].get<std::string>();
    }
  }
  return out;
}

/// Opens a registry that must already exist (commands that only read or administer it should
/// not create an empty database at a mistyped path).
registry::Registry openExisting(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) {
    throw Error("registry " + path.string() + " does not exist (import recordings or train first, or check --registry)");
  }
  return registry::Registry(path);
}

std::string percent(double v, int digits = 2) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << 100.0 * v << " %";
  return s.str();
}

/// Set from the SIGINT/SIGTERM handler (a lock-free atomic is async-signal-safe): the job
/// stops at its next checkpoint and ends cancelled.
std::atomic<bool> g_interrupted{false};
static_assert(std::atomic<bool>::is_always_lock_free);

extern "C" void onInterrupt(int) { g_interrupted.store(true); }

/// The job's registry row (RegistryJobControl) plus progress on a terminal (one redrawn bar)
/// or as plain lines (logs, CI).
class CliJobControl final : public RegistryJobControl {
 public:
  CliJobControl(registry::Registry& reg, std::int64_t job, bool quiet)
      : RegistryJobControl(reg, job, g_interrupted), quiet_(quiet), tty_(isatty(fileno(stderr)) != 0) {}
  ~CliJobControl() override {
    if (bar_shown_) std::fprintf(stderr, "\n");
  }

 private:
  void onProgress(double fraction, const std::string& stage) override {
    if (quiet_) return;
    const auto now = Clock::now();
    if (tty_) {
      if (now - last_draw_ < std::chrono::milliseconds(100) && fraction < 1.0) return;
      last_draw_ = now;
      const int width = 30;
      const int filled = static_cast<int>(fraction * width);
      std::string bar(static_cast<std::size_t>(filled), '#');
      bar.resize(width, '.');
      std::fprintf(stderr, "\r[%s] %5.1f %%  %-48.48s", bar.c_str(), 100.0 * fraction, stage.c_str());
      std::fflush(stderr);
      bar_shown_ = true;
    } else {
      const int step = static_cast<int>(fraction * 20);  // a line every 5 %
      if (step == last_step_ && fraction < 1.0) return;
      last_step_ = step;
      std::fprintf(stderr, "progress %5.1f %% %s\n", 100.0 * fraction, stage.c_str());
    }
  }
  void onLog(const std::string& line, bool /*recorded*/) override {
    if (quiet_) return;
    if (bar_shown_) std::fprintf(stderr, "\r%*s\r", 90, "");
    std::fprintf(stderr, "%s\n", line.c_str());
    bar_shown_ = false;
  }

  bool quiet_, tty_;
  Clock::time_point last_draw_{};
  int last_step_ = -1;
  bool bar_shown_ = false;
};

void printConfusion(const json& cv, std::ostream& out) {
  const auto& classes = cv["classes"];
  out << "  " << std::left << std::setw(17) << "truth \\ predicted";
  for (const auto& c : classes) out << std::right << std::setw(17) << c.get<std::string>();
  out << std::right << std::setw(10) << "recall" << '\n';
  for (std::size_t i = 0; i < classes.size(); ++i) {
    out << "  " << std::left << std::setw(17) << classes[i].get<std::string>();
    std::size_t row = 0;
    for (const auto& v : cv["confusion"][i]) row += v.get<std::size_t>();
    for (const auto& v : cv["confusion"][i]) out << std::right << std::setw(17) << v.get<std::size_t>();
    const double recall = row == 0 ? 0.0 : cv["confusion"][i][i].get<double>() / static_cast<double>(row);
    out << std::right << std::setw(10) << percent(recall) << '\n';
  }
  out << "  accuracy " << percent(cv["accuracy"].get<double>()) << ", mean class recall "
      << percent(cv["mean_recall"].get<double>()) << '\n';
}

void printModelSummary(const registry::ModelInfo& m, std::ostream& out) {
  const json params = json::parse(m.params_json);
  const json metrics = json::parse(m.metrics_json);
  out << "model version " << m.version << " (" << m.method << ", " << registry::toString(m.status) << ")\n";
  out << "  C = " << params.value("c", 0.0) << " (log2 " << params.value("log2_c_chosen", 0.0) << "), gamma = "
      << params.value("gamma", 0.0) << " (log2 " << params.value("log2_gamma_chosen", 0.0) << "), selected by "
      << metrics.value("selected_by", "?") << " CV; " << metrics.value("support_vectors", 0) << " support vectors\n";
  out << "  windows:";
  for (const auto& [k, v] : metrics["windows"].items()) out << ' ' << k << ' ' << v.get<std::size_t>();
  out << " (total " << metrics.value("windows_total", 0) << ")\n";
  for (const char* kind : {"random", "grouped"}) {
    if (!metrics["cv"].contains(kind)) continue;
    const json& cv = metrics["cv"][kind];
    out << "\n" << cv["folds"].get<int>() << "-fold CV, "
        << (std::string(kind) == "random" ? "random windows (thesis-style)" : "grouped by recording") << ":\n";
    printConfusion(cv, out);
  }
  const json& s = metrics["seconds"];
  out << "\ntraining time: labelling " << std::fixed << std::setprecision(1) << s.value("labelling", 0.0)
      << " s, cross-validation " << s.value("cv", 0.0) << " s, final fit " << s.value("fit", 0.0) << " s";
  if (s.value("analysis", 0.0) > 0) out << ", analysis " << s.value("analysis", 0.0) << " s";
  out << std::defaultfloat << '\n';
}

}  // namespace

std::string readFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw Error("cannot read " + p.string());
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

int runImport(const ImportOptions& o, std::ostream& out) {
  registry::Registry reg(o.registry);
  const auto splits = manifestSplits(o.recordings);
  std::size_t added = 0, duplicates = 0, rejected = 0;
  for (const auto& f : csvFiles(o.recordings)) {
    const std::string name = f.stem().string();
    std::string split = o.split;
    if (split.empty()) {
      const auto it = splits.find(f.filename().string());
      if (it != splits.end()) split = it->second;
    }
    try {
      const std::optional<Split> parsed = parseSplit(split);
      if (!parsed) throw InvalidArgument("split '" + quoteExcerpt(split) + "' is not train or test");
      const auto r = reg.importRecording(readFile(f), name, *parsed);
      (r.duplicate ? duplicates : added) += 1;
    } catch (const Error& e) {
      ++rejected;
      out << "rejected " << f.string() << ": " << e.what() << '\n';
    }
  }
  // Runs named as references (free air, or the task with its own contacts) become their task's
  // reference (DBM).
  std::set<std::string> tasks;
  for (const auto& r : reg.listRecordings()) {
    if (r.reference.empty()) continue;
    const auto ref = reg.recordingByName(r.reference);
    if (ref && (ref->kind == RecordingKind::kFreeAir || ref->kind == RecordingKind::kTaskContact) && !r.task.empty() &&
        reg.taskReference(r.task) != ref->id) {
      reg.setTaskReference(r.task, ref->id);
      tasks.insert(r.task);
    }
  }
  const std::size_t references = tasks.size();
  out << "imported " << added << " recordings into " << o.registry.string() << " (" << duplicates
      << " already there, " << rejected << " rejected); " << references << " task references set or changed\n";
  return rejected == 0 ? 0 : 1;
}

int runTrain(const TrainOptions& o, std::ostream& out) {
  if (o.recordings) {
    ImportOptions io;
    io.recordings = *o.recordings;
    io.registry = o.registry;
    if (runImport(io, out) != 0) out << "(continuing without the rejected recordings)\n";
  }
  TrainingSpec spec = o.spec;
  if (o.segments) spec.reviewed_segments_csv = readFile(*o.segments);
  if (o.activate && !spec.auto_activate_margin) spec.actor = "cli";
  spec.validate();
  registry::Registry reg(o.registry);
  reg.markInterruptedJobs("its trainer process ended before the job finished");
  const std::int64_t job = reg.createJob("train", toJson(spec), registry::currentProcessOwner());
  out << "training job " << job << ": " << toString(spec.method) << ", " << spec.folds << "-fold CV over "
      << spec.log2_c.size() << " x " << spec.log2_gamma.size() << " (log2 C, log2 gamma), selected by "
      << toString(spec.select_by) << " CV\n";
  out.flush();
  const auto t0 = Clock::now();
  std::optional<std::int64_t> version;
  {
    CliJobControl control(reg, job, o.quiet);
    // Ctrl-C / SIGTERM: stop at the next checkpoint and end the job cancelled, not left running.
    std::signal(SIGINT, onInterrupt);
    std::signal(SIGTERM, onInterrupt);
    version = runTrainingJob(reg, job, control);
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
  }
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  if (!version) {
    const auto info = reg.job(job);
    out << "training job " << job << " " << (info ? toString(info->state) : "?") << ": "
        << (info ? info->error : "unknown") << '\n';
    return 1;
  }
  if (o.activate) {
    const auto m = reg.model(*version);
    if (m && m->status != registry::ModelStatus::kActive) reg.activateModel(*version, "cli", "cep-trainer train --activate");
  }
  out << '\n';
  printModelSummary(*reg.model(*version), out);
  out << "job wall time " << std::fixed << std::setprecision(1) << seconds << " s" << std::defaultfloat << '\n';
  out << "registry " << o.registry.string() << ": model version " << *version
      << (reg.model(*version)->status == registry::ModelStatus::kActive ? " is active" : " is staged (activate with: cep-trainer activate " + std::to_string(*version) + ")")
      << '\n';
  return 0;
}

int runSegments(const SegmentsOptions& o, std::ostream& out) {
  std::vector<Recording> recs;
  std::vector<LabellingInput> inputs;
  const auto files = csvFiles(o.recordings);
  for (const auto& f : files) recs.push_back(readRecordingCsv(f));
  ChannelSet channels = ChannelSet::all();
  for (std::size_t i = 0; i < files.size(); ++i) {
    inputs.push_back({files[i].stem().string(), &recs[i], nullptr});
    channels = channels.common(recs[i].channels);
  }
  LabellingConfig lc;
  lc.method = DetectionMethod::kTbm;
  lc.channels = channels;
  lc.features.sample_rate_hz = recs.front().sampleRateHz();
  lc.tbm_k = o.tbm_k;
  lc.merge_gap = o.merge_gap;
  lc.stride = 1000000;  // windows are not needed here, only the detected segments
  const Labelling l = labelRecordings(inputs, lc);
  std::ofstream f(o.out);
  if (!f) throw Error("cannot write " + o.out.string());
  f << segmentsCsv(l, inputs);
  std::size_t n = 0;
  for (const auto& r : l.recordings) n += r.events.size();
  out << "wrote " << n << " detected segments of " << files.size() << " recordings to " << o.out.string()
      << "\ncorrect the label column (none: a false detection, trained as none), then train with --segments " << o.out.string()
      << '\n';
  return 0;
}

int runEvaluate(const EvaluateOptions& o, std::ostream& out) {
  registry::Registry reg = openExisting(o.registry);
  std::int64_t version = o.version;
  if (version == 0) {
    const auto active = reg.activeModel();
    if (!active) throw Error("no active model in " + o.registry.string() + "; name a version");
    version = active->version;
  }
  const auto info = reg.model(version);
  if (!info) throw registry::RegistryError("no model version " + std::to_string(version) + " in " + o.registry.string());
  auto model = std::make_shared<const PipelineModel>(parseArtifact(reg.modelArtifact(version), "model " + std::to_string(version)));

  // Recordings (and the references DBM needs), from a directory or the registry.
  std::vector<std::string> names;
  std::map<std::string, Recording> pool;  // every loaded recording by name
  if (o.recordings) {
    const auto splits = manifestSplits(*o.recordings);
    for (const auto& f : csvFiles(*o.recordings)) {
      const std::string name = f.stem().string();
      pool.emplace(name, readRecordingCsv(f));
      const auto it = splits.find(f.filename().string());
      if (o.split.empty() || (it != splits.end() && it->second == o.split)) names.push_back(name);
    }
  } else {
    for (const auto& r : reg.listRecordings()) {
      if (!o.split.empty() && toString(r.split) != o.split) continue;
      names.push_back(r.name);
      pool.emplace(r.name, reg.loadRecording(r.id));
    }
    for (const auto& name : std::vector<std::string>(names)) {
      const auto ref = pool.at(name).meta("reference");
      if (!ref || ref->empty() || pool.count(*ref) != 0) continue;
      if (const auto r = reg.recordingByName(*ref)) pool.emplace(*ref, reg.loadRecording(r->id));
    }
  }
  if (names.empty()) throw Error("no recordings to evaluate (split \"" + o.split + "\")");
  std::vector<LabellingInput> inputs;
  for (const auto& name : names) {
    const Recording& r = pool.at(name);
    if (isTaskReference(r)) continue;  // the task's nominal run: a reference, not an example
    // Free-air runs without ground truth are skipped by the replay; with it they count false stops.
    LabellingInput in{name, &r, nullptr};
    if (const auto ref = r.meta("reference"); ref && pool.count(*ref) != 0) in.reference = &pool.at(*ref);
    if (model->artifact().method != DetectionMethod::kTbm && in.reference == nullptr) {
      if (r.meta("kind").value_or("") == "free_air") in.reference = &r;  // a reference run against itself
      else if (r.meta("kind").value_or("") == "task_contact") continue;  // not a DBM class, and no task reference
    }
    inputs.push_back(in);
  }
  ReplayOptions replay_options;
  replay_options.hold_frames = o.hold_frames;
  replay_options.filter = o.filter;
  const auto results = replayRecordings(model, inputs, replay_options);
  Evaluation all;
  for (const auto& r : results) all.merge(r.evaluation);

  out << "model v" << version << " (" << info->method << ") on " << results.size() << " recordings"
      << (o.split.empty() ? "" : " of split " + o.split) << ", replayed frame by frame:\n";
  out << "  instance accuracy " << percent(all.instanceAccuracy()) << " over " << all.labelled_samples
      << " labelled samples\n";
  out << "  " << std::left << std::setw(17) << "truth \\ verdict";
  for (ContactClass c : kAllContactClasses) out << std::right << std::setw(17) << toString(c);
  out << '\n';
  for (ContactClass t : kAllContactClasses) {
    out << "  " << std::left << std::setw(17) << toString(t);
    for (ContactClass v : kAllContactClasses) out << std::right << std::setw(17) << all.confusion[toId(t)][toId(v)];
    out << '\n';
  }
  json j = {{"model_version", version}, {"method", info->method}, {"recordings", results.size()},
            {"instance_accuracy", all.instanceAccuracy()}, {"false_stops", all.false_stops},
            {"missed_collisions", all.missed_collisions}, {"events", json::object()}};
  out << "  strict event accuracy:";
  std::size_t tc_ok = 0, tc_n = 0;
  for (ContactClass c : kAllContactClasses) {
    std::size_t ok = 0, n = 0;
    std::vector<double> latency;
    for (const auto& e : all.events) {
      if (e.truth != c) continue;
      ++n;
      ok += e.correct ? 1 : 0;
      if (e.latency_s) latency.push_back(*e.latency_s);
    }
    if (n == 0) continue;
    if (c == ContactClass::kTaskContact || c == ContactClass::kControlContact) {
      tc_ok += ok;
      tc_n += n;
    }
    std::sort(latency.begin(), latency.end());
    const double median = latency.empty() ? 0.0 : latency[latency.size() / 2];
    out << ' ' << toString(c) << ' ' << ok << '/' << n;
    j["events"][std::string(toString(c))] = {{"correct", ok}, {"total", n}, {"median_latency_s", latency.empty() ? json(nullptr) : json(median)}};
  }
  out << "; all " << percent(all.eventAccuracy()) << '\n';
  if (tc_n != 0) {
    out << "  task and control events: " << tc_ok << '/' << tc_n << " = " << percent(static_cast<double>(tc_ok) / static_cast<double>(tc_n)) << '\n';
    j["task_control_event_accuracy"] = static_cast<double>(tc_ok) / static_cast<double>(tc_n);
  }
  // Diagnostics beside the strict metric: the first non-none verdict alone (the decision the
  // reaction follows first), and the verdict in force at onset + 300 ms (the decision point of
  // `cep separability`'s single-threshold rules). Task vs control as balanced accuracy (mean
  // of the two recalls), as the rules are scored.
  auto verdictLine = [&](const char* title, const char* key, auto verdictOf) {
    out << "  " << title << ':';
    std::optional<double> recall_task, recall_control;
    for (ContactClass c : kAllContactClasses) {
      std::size_t ok = 0, n = 0;
      for (const auto& e : all.events) {
        if (e.truth != c) continue;
        ++n;
        ok += verdictOf(e) == c ? 1 : 0;
      }
      if (n == 0) continue;
      const double recall = static_cast<double>(ok) / static_cast<double>(n);
      if (c == ContactClass::kTaskContact) recall_task = recall;
      if (c == ContactClass::kControlContact) recall_control = recall;
      out << ' ' << toString(c) << ' ' << ok << '/' << n;
      j["events"][std::string(toString(c))][key] = ok;
    }
    if (recall_task && recall_control) {
      const double balanced = (*recall_task + *recall_control) / 2.0;
      out << "; task vs control balanced " << percent(balanced);
      j[std::string(key) + "_task_control_balanced"] = balanced;
    }
    out << '\n';
  };
  verdictLine("first verdict right", "first_verdict_correct", [](const EventOutcome& e) { return e.first_verdict; });
  verdictLine("verdict at onset + 300 ms right", "decision_verdict_correct",
              [](const EventOutcome& e) { return e.decision_verdict; });
  // The verdict at onset + 300 ms read as one of the rules' two-way questions, class a against
  // class b, as balanced accuracy: `right_a` / `right_b` say which verdicts count as right.
  auto twoWayLine = [&](const char* title, ContactClass a, const char* a_reading, ContactClass b, const char* b_reading,
                        const char* key, auto right_a, auto right_b) {
    std::size_t a_ok = 0, a_n = 0, b_ok = 0, b_n = 0;
    for (const auto& e : all.events) {
      if (e.truth == a) {
        ++a_n;
        a_ok += right_a(e.decision_verdict) ? 1 : 0;
      } else if (e.truth == b) {
        ++b_n;
        b_ok += right_b(e.decision_verdict) ? 1 : 0;
      }
    }
    if (a_n == 0 || b_n == 0) return;
    const double balanced =
        (static_cast<double>(a_ok) / static_cast<double>(a_n) + static_cast<double>(b_ok) / static_cast<double>(b_n)) /
        2.0;
    out << "  " << title << " at onset + 300 ms: " << toString(a) << a_reading << ' ' << a_ok << '/' << a_n << ' '
        << toString(b) << b_reading << ' ' << b_ok << '/' << b_n << "; balanced " << percent(balanced) << '\n';
    j[key] = balanced;
  };
  using Verdict = std::optional<ContactClass>;
  // Task contact or a person's: a task event is right if called task, a control event if called
  // control or collision (a human contact either way; a collision verdict stops the robot where
  // compliance was asked, which the line above counts).
  twoWayLine(
      "task vs human contact", ContactClass::kTaskContact, "", ContactClass::kControlContact, " (control or collision)",
      "decision_task_vs_human_balanced", [](const Verdict& v) { return v == ContactClass::kTaskContact; },
      [](const Verdict& v) { return v == ContactClass::kControlContact || v == ContactClass::kCollision; });
  // Control contact or collision, as the stop decision: a collision is right if called collision,
  // a control event if not (any verdict but collision: the robot does not stop; the four-class
  // line counts a control event called task or none as wrong).
  twoWayLine(
      "control vs collision", ContactClass::kControlContact, " (not collision)", ContactClass::kCollision, "",
      "decision_control_vs_collision_balanced", [](const Verdict& v) { return v != ContactClass::kCollision; },
      [](const Verdict& v) { return v == ContactClass::kCollision; });
  out << "  false stops " << all.false_stops << ", missed collisions " << all.missed_collisions << '\n';
  out << "  median latency (onset > 1 N to first correct verdict / stop):";
  for (const auto& [name, e] : j["events"].items()) {
    if (!e["median_latency_s"].is_null()) out << ' ' << name << ' ' << std::lround(e["median_latency_s"].get<double>() * 1000) << " ms";
  }
  out << "\n\n";
  for (const auto& r : results) {
    std::size_t ok = 0;
    for (const auto& e : r.evaluation.events) ok += e.correct ? 1 : 0;
    out << "  " << std::left << std::setw(28) << r.name << " instances " << std::setw(9) << percent(r.evaluation.instanceAccuracy(), 1)
        << " events " << ok << '/' << r.evaluation.events.size() << "  false stops " << r.evaluation.false_stops << '\n';
  }
  if (o.dump_dir) {
    std::filesystem::create_directories(*o.dump_dir);
    for (const auto& r : results) {
      const Recording& rec = pool.at(r.name);
      const std::filesystem::path path = *o.dump_dir / (r.name + ".csv");
      std::ofstream f(path);
      f << "t,detected,verdict,frame_verdict,p_none,p_task_contact,p_control_contact,p_collision,reaction,label,event\n";
      for (std::size_t i = 0; i < r.verdicts.size(); ++i) {
        f << rec.frames[i].t << ',' << (r.detected[i] ? 1 : 0) << ',' << toString(r.verdicts[i]) << ','
          << toString(r.frame_verdicts[i]) << ',';
        for (double p : r.probabilities[i]) f << toShortest(p) << ',';
        f
          << toString(r.reactions[i]) << ',' << (i < rec.labels.size() && rec.labels[i] ? toString(*rec.labels[i]) : std::string_view()) << ','
          << (i < rec.events.size() ? rec.events[i] : 0) << '\n';
      }
      if (!f) throw Error("cannot write " + path.string());
    }
  }
  if (o.json_out) {
    std::ofstream f(*o.json_out);
    f << j.dump(2) << '\n';
    if (!f) throw Error("cannot write " + o.json_out->string());
  }
  return 0;
}

int runListModels(const std::filesystem::path& registry, std::ostream& out) {
  registry::Registry reg = openExisting(registry);
  out << std::left << std::setw(8) << "version" << std::setw(8) << "method" << std::setw(9) << "status" << std::setw(26)
      << "created" << std::setw(12) << "random CV" << std::setw(12) << "grouped CV" << "parent\n";
  for (const auto& m : reg.listModels()) {
    const json metrics = json::parse(m.metrics_json, nullptr, false);
    auto recall = [&](const char* kind) {
      if (metrics.is_discarded() || !metrics.contains("cv") || !metrics["cv"].contains(kind)) return std::string("-");
      return percent(metrics["cv"][kind]["mean_recall"].get<double>());
    };
    out << std::left << std::setw(8) << m.version << std::setw(8) << m.method << std::setw(9) << registry::toString(m.status)
        << std::setw(26) << m.created_at << std::setw(12) << recall("random") << std::setw(12) << recall("grouped")
        << (m.parent_version ? std::to_string(*m.parent_version) : "-") << '\n';
  }
  return 0;
}

int runListRecordings(const std::filesystem::path& registry, std::ostream& out) {
  registry::Registry reg = openExisting(registry);
  out << std::left << std::setw(6) << "id" << std::setw(26) << "name" << std::setw(17) << "kind" << std::setw(7) << "split"
      << std::setw(9) << "samples" << std::setw(9) << "contacts" << "sha256\n";
  for (const auto& r : reg.listRecordings()) {
    out << std::left << std::setw(6) << r.id << std::setw(26) << r.name << std::setw(17)
        << (r.kind ? std::string(toString(*r.kind)) : std::string()) << std::setw(7)
        << (r.split == Split::kUnassigned ? std::string("-") : std::string(toString(r.split))) << std::setw(9) << r.samples << std::setw(9)
        << (r.contacts < 0 ? std::string("-") : std::to_string(r.contacts)) << r.sha256.substr(0, 16) << '\n';
  }
  return 0;
}

int runListJobs(const std::filesystem::path& registry, std::ostream& out) {
  registry::Registry reg = openExisting(registry);
  for (const auto& j : reg.listJobs()) {
    out << "job " << j.id << " " << j.kind << " " << registry::toString(j.state) << " " << percent(j.progress, 0) << " "
        << j.stage << (j.model_version ? " -> model " + std::to_string(*j.model_version) : "")
        << (j.error.empty() ? "" : " (" + j.error + ")") << '\n';
  }
  return 0;
}

int runShowModel(const std::filesystem::path& registry, std::int64_t version, std::ostream& out) {
  registry::Registry reg = openExisting(registry);
  const auto m = reg.model(version);
  if (!m) throw registry::RegistryError("no model version " + std::to_string(version) + " in " + registry.string());
  printModelSummary(*m, out);
  out << "artifact sha256 " << m->artifact_sha256 << " (" << m->artifact_bytes << " bytes), trained on "
      << m->training_recordings.size() << " recordings\n";
  return 0;
}

int runExport(const std::filesystem::path& registry, std::int64_t version, const std::filesystem::path& artifact,
              const std::optional<std::filesystem::path>& report, std::ostream& out) {
  registry::Registry reg = openExisting(registry);
  if (version == 0) {
    const auto active = reg.activeModel();
    if (!active) throw registry::RegistryError("no active model in " + registry.string() + "; name a version");
    version = active->version;
  }
  const std::string bytes = reg.modelArtifact(version);
  saveArtifact(parseArtifact(bytes, "model " + std::to_string(version)), artifact);
  out << "wrote model " << version << " to " << artifact.string() << '\n';
  if (report) {
    std::ofstream f(*report, std::ios::binary);
    f << reg.modelReport(version);
    if (!f) throw Error("cannot write " + report->string());
    out << "wrote its report to " << report->string() << '\n';
  }
  return 0;
}

int runActivate(const std::filesystem::path& registry, std::int64_t version, const std::string& reason,
                std::ostream& out) {
  registry::Registry reg = openExisting(registry);
  reg.activateModel(version, "cli", reason);
  out << "model " << version << " is active\n";
  return 0;
}

int runRollback(const std::filesystem::path& registry, const std::string& reason, std::ostream& out) {
  registry::Registry reg = openExisting(registry);
  const std::int64_t v = reg.rollback("cli", reason);
  out << "rolled back: model " << v << " is active\n";
  return 0;
}

int runAudit(const std::filesystem::path& registry, std::ostream& out) {
  registry::Registry reg = openExisting(registry);
  for (const auto& a : reg.auditLog()) {
    out << a.at << "  " << a.action << "  " << (a.from_version ? std::to_string(*a.from_version) : "-") << " -> "
        << a.to_version << "  by " << a.actor << (a.reason.empty() ? "" : ": " + a.reason) << '\n';
  }
  return 0;
}

}  // namespace cep::trainer::cli
