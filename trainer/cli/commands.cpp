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
#include "cep/core/model_artifact.hpp"
#include "cep/core/number_format.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/io/artifact_file.hpp"
#include "cep/io/atomic_file.hpp"
#include "cep/io/dataset_directory.hpp"
#include "cep/io/recording_file.hpp"
#include "cep/registry/registry.hpp"
#include "cep/trainer/labelling.hpp"
#include "cep/trainer/registry_job_control.hpp"
#include "cep/trainer/replay.hpp"

namespace cep::trainer::cli {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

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
  StopRequest stopRequest() const override {
    return {registry::JobState::kCancelled, "cancelled by cli: interrupted (SIGINT or SIGTERM)"};
  }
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
  if (!m.hold_reason.empty()) out << "  held by the quality gate: " << m.hold_reason << '\n';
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

std::string percent(double v, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << 100.0 * v << " %";
  return s.str();
}

registry::Registry openExistingRegistry(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) {
    throw Error("registry " + path.string() + " does not exist (import recordings or train first, or check --registry)");
  }
  return registry::Registry(path);
}

int runImport(const ImportOptions& o, std::ostream& out) {
  registry::Registry reg(o.registry);
  const io::DatasetDirectory dir = io::listDatasetDirectory(o.recordings);
  std::size_t added = 0, duplicates = 0, rejected = 0;
  for (const auto& f : dir.recordings) {
    try {
      const std::string csv = io::readFile(f.path);
      // --split, else the manifest's, else the recording's own `split` metadata.
      const Split split = o.split            ? *o.split
                          : f.manifest_split ? *f.manifest_split
                                             : parseRecordingCsv(std::string_view(csv), f.name).split();
      const auto r = reg.importRecording(csv, f.name, split);
      (r.duplicate ? duplicates : added) += 1;
    } catch (const Error& e) {
      ++rejected;
      out << "rejected " << f.path.string() << ": " << e.what() << '\n';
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
  if (o.segments) spec.reviewed_segments_csv = io::readFile(*o.segments);
  if (o.activate && !spec.auto_activate_margin) spec.actor = "cli";
  spec.validate();
  registry::Registry reg(o.registry);
  checkSpecAgainstRegistry(spec, reg);  // unknown ids, an empty split, too many folds: refused before the job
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
    version = runTrainingJob(reg, job, control, o.run);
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
  const registry::ModelInfo published = *reg.model(*version);
  const bool held = !published.hold_reason.empty();
  if (o.activate && !held && published.status != registry::ModelStatus::kActive) {
    reg.activateModel(*version, "cli", "cep-trainer train --activate");
  }
  out << '\n';
  printModelSummary(*reg.model(*version), out);
  out << "job wall time " << std::fixed << std::setprecision(1) << seconds << " s" << std::defaultfloat << '\n';
  out << "registry " << o.registry.string() << ": model version " << *version;
  if (held) {
    out << " is held by the quality gate (" << published.hold_reason << ")"
        << (o.activate ? "; not activated" : "") << "; activate it anyway with: cep-trainer activate " << *version
        << " --force\n";
    return o.activate ? 1 : 0;
  }
  out << (reg.model(*version)->status == registry::ModelStatus::kActive
              ? " is active"
              : " is staged (activate with: cep-trainer activate " + std::to_string(*version) + ")")
      << '\n';
  return 0;
}

int runSegments(const SegmentsOptions& o, std::ostream& out) {
  std::vector<Recording> recs;
  std::vector<LabellingInput> inputs;
  const io::DatasetDirectory dir = io::listDatasetDirectory(o.recordings);
  for (const auto& f : dir.recordings) recs.push_back(io::readRecordingFile(f.path));
  ChannelSet channels = ChannelSet::all();
  for (std::size_t i = 0; i < recs.size(); ++i) {
    inputs.push_back({dir.recordings[i].name, &recs[i], nullptr});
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
  out << "wrote " << n << " detected segments of " << recs.size() << " recordings to " << o.out.string()
      << "\ncorrect the label column (none: a false detection, trained as none), then train with --segments " << o.out.string()
      << '\n';
  return 0;
}

int runListModels(const std::filesystem::path& registry, std::ostream& out) {
  registry::Registry reg = openExistingRegistry(registry);
  out << std::left << std::setw(8) << "version" << std::setw(8) << "method" << std::setw(9) << "status" << std::setw(26)
      << "created" << std::setw(12) << "random CV" << std::setw(12) << "grouped CV" << std::setw(8) << "parent"
      << "held\n";
  for (const auto& m : reg.listModels()) {
    const json metrics = json::parse(m.metrics_json, nullptr, false);
    auto recall = [&](const char* kind) {
      if (metrics.is_discarded() || !metrics.contains("cv") || !metrics["cv"].contains(kind)) return std::string("-");
      return percent(metrics["cv"][kind]["mean_recall"].get<double>());
    };
    out << std::left << std::setw(8) << m.version << std::setw(8) << m.method << std::setw(9) << registry::toString(m.status)
        << std::setw(26) << m.created_at << std::setw(12) << recall("random") << std::setw(12) << recall("grouped")
        << std::setw(8) << (m.parent_version ? std::to_string(*m.parent_version) : "-")
        << (m.hold_reason.empty() ? "-" : m.hold_reason) << '\n';
  }
  return 0;
}

int runListRecordings(const std::filesystem::path& registry, std::ostream& out) {
  registry::Registry reg = openExistingRegistry(registry);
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
  registry::Registry reg = openExistingRegistry(registry);
  for (const auto& j : reg.listJobs()) {
    out << "job " << j.id << " " << j.kind << " " << registry::toString(j.state) << " " << percent(j.progress, 0) << " "
        << j.stage << (j.model_version ? " -> model " + std::to_string(*j.model_version) : "")
        << (j.error.empty() ? "" : " (" + j.error + ")") << '\n';
  }
  return 0;
}

int runShowModel(const std::filesystem::path& registry, std::int64_t version, std::ostream& out) {
  registry::Registry reg = openExistingRegistry(registry);
  const auto m = reg.model(version);
  if (!m) throw registry::NotFoundError("no model version " + std::to_string(version) + " in " + registry.string());
  printModelSummary(*m, out);
  out << "artifact sha256 " << m->artifact_sha256 << " (" << m->artifact_bytes << " bytes), trained on "
      << m->training_recordings.size() << " recordings\n";
  return 0;
}

int runExport(const std::filesystem::path& registry, std::int64_t version, const std::filesystem::path& artifact,
              const std::optional<std::filesystem::path>& report, std::ostream& out) {
  registry::Registry reg = openExistingRegistry(registry);
  if (version == 0) {
    const auto active = reg.activeModel();
    if (!active) throw registry::RegistryError("no active model in " + registry.string() + "; name a version");
    version = active->version;
  }
  const std::string bytes = reg.modelArtifact(version);
  cep::io::saveArtifactFile(parseArtifact(bytes, "model " + std::to_string(version)), artifact);
  out << "wrote model " << version << " to " << artifact.string() << '\n';
  if (report) {
    std::ofstream f(*report, std::ios::binary);
    f << reg.modelReport(version);
    if (!f) throw Error("cannot write " + report->string());
    out << "wrote its report to " << report->string() << '\n';
  }
  return 0;
}

int runActivate(const std::filesystem::path& registry, std::int64_t version, const std::string& reason, bool force,
                std::ostream& out) {
  registry::Registry reg = openExistingRegistry(registry);
  reg.activateModel(version, "cli", reason, force);
  out << "model " << version << " is active\n";
  return 0;
}

int runRollback(const std::filesystem::path& registry, const std::string& reason, std::ostream& out) {
  registry::Registry reg = openExistingRegistry(registry);
  const std::int64_t v = reg.rollback("cli", reason);
  out << "rolled back: model " << v << " is active\n";
  return 0;
}

int runAudit(const std::filesystem::path& registry, std::ostream& out) {
  registry::Registry reg = openExistingRegistry(registry);
  for (const auto& a : reg.auditLog()) {
    out << a.at << "  " << a.action << "  " << (a.from_version ? std::to_string(*a.from_version) : "-") << " -> "
        << a.to_version << "  by " << a.actor << (a.reason.empty() ? "" : ": " + a.reason) << '\n';
  }
  return 0;
}

}  // namespace cep::trainer::cli
