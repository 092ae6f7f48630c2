// `cep demo`: the whole core, end to end, on the bundled sample recordings.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <map>
#include <memory>
#include <ostream>
#include <sstream>

#include "cep/analysis/evaluation.hpp"
#include "cep/core/contact_event_pipeline.hpp"
#include "cep/core/error.hpp"
#include "cep/core/model_artifact.hpp"
#include "cep/core/number_format.hpp"
#include "cep/core/svm_model.hpp"
#include "cep/core/threshold_detector.hpp"
#include "cep/core/training_set.hpp"
#include "cep/io/artifact_file.hpp"
#include "cep/io/dataset_directory.hpp"
#include "cep/io/recording_file.hpp"
#include "commands.hpp"

namespace cep::cli {
namespace {

struct Sample {
  std::string name;  ///< the file name
  Recording recording;
  bool test = false;
};

std::vector<Sample> loadSamples(const std::filesystem::path& dir) {
  std::vector<Sample> samples;
  for (const auto& e : io::listDatasetDirectory(dir).recordings) {
    Sample s{e.file, io::readRecordingFile(e.path), false};
    s.test = io::splitOf(e, s.recording) == Split::kTest;
    samples.push_back(std::move(s));
  }
  return samples;
}

/// The samples by role: free-air training runs (the detector), training and test recordings.
struct Roles {
  std::vector<const Recording*> free_air, train, test;
  std::map<const Recording*, std::string> names;  ///< file stems
  bool held_out = true;                           ///< test holds recordings of split test
};

Roles assignRoles(const std::vector<Sample>& samples, const std::filesystem::path& dir, std::ostream& out) {
  Roles r;
  for (const auto& s : samples) {
    r.names[&s.recording] = std::filesystem::path(s.name).stem().string();
    out << "  " << std::left << std::setw(28) << s.name << std::setw(16) << s.recording.meta("kind").value_or("?")
        << std::setw(6) << (s.test ? "test" : "train") << s.recording.frames.size() << " samples\n";
    if (s.test) {
      r.test.push_back(&s.recording);
    } else {
      r.train.push_back(&s.recording);
      if (s.recording.isFreeAir()) r.free_air.push_back(&s.recording);
    }
  }
  if (r.free_air.empty()) throw Error("demo: no free-air training recording (kind: free_air) in " + dir.string());
  if (r.test.empty()) {
    out << "\n  (no recording has 'split: test': replaying the training recordings, so the figures are optimistic)\n";
    r.test = r.train;
    r.held_out = false;
  }
  return r;
}

ChannelSet commonChannels(const std::vector<const Recording*>& recs) {
  ChannelSet c = ChannelSet::all();
  for (const Recording* r : recs) c = c.common(r->channels);
  return c;
}

double accuracy(const std::vector<int>& truth, const std::vector<int>& predicted) {
  std::size_t ok = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) ok += truth[i] == predicted[i] ? 1 : 0;
  return truth.empty() ? 0.0 : static_cast<double>(ok) / static_cast<double>(truth.size());
}

std::string percent(double v) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << 100.0 * v << " %";
  return s.str();
}

/// Thesis Alg. 1 in small: the TBM detector from the free-air runs, training windows of the
/// detected events, (C, gamma) by 5-fold CV on a small grid, the final fit; as an artifact.
ModelArtifact trainDemoModel(const Roles& roles, std::ostream& out) {
  std::vector<Recording> free_air_copies;
  for (const Recording* r : roles.free_air) free_air_copies.push_back(*r);
  const ThresholdDetector tbm = ThresholdDetector::fit(free_air_copies, 8.0);
  const std::size_t merge_gap = 50;
  out << "\n1. TBM detector: k = 8 sigma from " << roles.free_air.size() << " free-air run(s)\n";

  FeatureConfig cfg;
  cfg.sample_rate_hz = roles.train.front()->sampleRateHz();
  const ChannelSet channels = commonChannels(roles.train);
  TrainingSet set;
  for (std::size_t i = 0; i < roles.train.size(); ++i) {
    const Recording& r = *roles.train[i];
    const FeatureMatrix x = extractFeatures(r, cfg, channels);
    appendEventWindows(set, r, x, cfg.window - 1, tbm.detect(r, merge_gap), recordingClass(r), 2, i);
  }
  out << "2. training windows (N = " << cfg.window << ", stride 2): " << set.size() << " —";
  for (ContactClass c : kAllContactClasses) out << ' ' << toString(c) << ' ' << set.count(c);
  out << '\n';
  if (set.size() < 10) throw Error("demo: too few training windows were detected");

  const Normalizer normalizer = Normalizer::fit(set.x);
  FeatureMatrix scaled = set.x;
  normalizer.apply(scaled);
  SvmParams best;
  double best_acc = -1.0;
  for (double log2c : {0.0, 3.0, 6.0}) {
    for (double log2g : {-9.0, -7.0, -5.0}) {
      SvmParams p;
      p.c = std::exp2(log2c);
      p.gamma = std::exp2(log2g);
      p.probability = false;
      const double acc = accuracy(set.y, crossValidate(scaled, set.y, p, 5));
      if (acc > best_acc) {
        best_acc = acc;
        best = p;
      }
    }
  }
  best.probability = true;
  const SvmModel svm = SvmModel::train(scaled, set.y, best);
  out << "3. SVM: 5-fold CV (random windows) picked C = " << best.c << ", gamma = " << best.gamma << " ("
      << percent(best_acc) << "), " << svm.supportVectorCount() << " support vectors\n";

  ModelArtifact artifact;
  artifact.method = DetectionMethod::kTbm;
  artifact.features = cfg;
  artifact.channels = channels;
  artifact.feature_names = featureNames(channels);
  artifact.normalizer = normalizer;
  artifact.tbm = tbm;
  artifact.merge_gap = merge_gap;
  artifact.svm = svm.data();
  artifact.info = {{"created_by", "cep demo"},
                   {"training_recordings", std::to_string(roles.train.size())},
                   {"training_windows", std::to_string(set.size())},
                   {"c", std::to_string(best.c)},
                   {"gamma", std::to_string(best.gamma)},
                   {"cv_accuracy_random_windows", std::to_string(best_acc)}};
  return artifact;
}

/// One recording replayed frame by frame through its own pipeline, as a robot stream would feed
/// it; every step goes to `log` as CSV, and each frame's cost [us] to `frame_us`.
analysis::Evaluation replay(std::shared_ptr<const PipelineModel> model, const Recording& r, std::ostream& log,
                            std::vector<double>& frame_us) {
  ContactEventPipeline pipeline(std::move(model), r.channels);
  std::vector<ContactClass> verdicts;
  std::vector<Reaction> reactions;
  log << "t,detected,verdict,p_none,p_task,p_control,p_collision,reaction,label\n";
  std::string line;
  for (std::size_t i = 0; i < r.frames.size(); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const PipelineStep& s = pipeline.process(r.frames[i]);
    frame_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    verdicts.push_back(s.verdict);
    reactions.push_back(s.command.reaction);
    // Open-loop replay: once a recorded event is over, the operator resumes a stopped robot.
    if (!r.events.empty() && i + 1 < r.frames.size() && r.events[i] != 0 && r.events[i + 1] == 0) {
      pipeline.resumeReactions();
    }
    line.clear();
    appendShortest(line, s.t);
    line += s.detected ? ",1," : ",0,";
    line += toString(s.verdict);
    for (double p : s.probability) {
      line += ',';
      appendShortest(line, p);
    }
    line += ',';
    line += toString(s.command.reaction);
    line += ',';
    if (!r.labels.empty() && r.labels[i]) line += toString(*r.labels[i]);
    log << line << '\n';
  }
  return analysis::evaluate(r, verdicts, reactions);
}

void printReplay(const std::string& name, const analysis::Evaluation& ev, std::ostream& out) {
  std::size_t ok = 0;
  for (const auto& e : ev.events) ok += e.correct ? 1 : 0;
  out << "   " << std::left << std::setw(34) << name << " instances " << std::setw(8) << percent(ev.instanceAccuracy())
      << " events " << ok << "/" << ev.events.size() << "  false stops " << ev.false_stops << '\n';
  for (const auto& e : ev.events) {
    out << "      event " << e.id << " " << std::setw(16) << toString(e.truth) << " first verdict " << std::setw(16)
        << (e.first_verdict ? toString(*e.first_verdict) : "-") << " latency "
        << (e.latency_s ? std::to_string(static_cast<int>(std::lround(*e.latency_s * 1000.0))) + " ms" : "-")
        << (e.correct ? "  ok" : "  WRONG") << '\n';
  }
}

}  // namespace

int runDemo(const DemoOptions& o, std::ostream& out) {
  std::filesystem::create_directories(o.out);
  out << "CEP demo: the core pipeline on " << o.samples.string() << "\n\n";
  const std::vector<Sample> samples = loadSamples(o.samples);
  const Roles roles = assignRoles(samples, o.samples, out);
  const ModelArtifact artifact = trainDemoModel(roles, out);

  // The model artifact: write, then load back what a server would load.
  const auto model_path = o.out / "model.cepmodel";
  io::saveArtifactFile(artifact, model_path);
  auto model = std::make_shared<const PipelineModel>(io::loadArtifactFile(model_path));
  out << "4. model artifact: " << model_path.string() << " (" << std::filesystem::file_size(model_path)
      << " bytes), reloaded and verified\n";

  out << "5. replay (" << (roles.held_out ? "held-out" : "training") << " recordings), frame by frame:\n";
  analysis::Evaluation total;
  std::vector<double> frame_us;
  for (const Recording* r : roles.test) {
    if (r->labels.empty() && r->events.empty()) continue;
    const std::string& name = roles.names.at(r);
    std::ofstream log(o.out / ("replay_" + name + ".csv"));
    const analysis::Evaluation ev = replay(model, *r, log, frame_us);
    if (!log) throw Error("cannot write " + (o.out / ("replay_" + name + ".csv")).string());
    printReplay(name, ev, out);
    total.merge(ev);
  }
  out << "\n   all: instance accuracy " << percent(total.instanceAccuracy()) << ", event accuracy "
      << percent(total.eventAccuracy()) << ", false stops " << total.false_stops << ", missed collisions "
      << total.missed_collisions << '\n';
  if (!frame_us.empty()) {
    std::sort(frame_us.begin(), frame_us.end());
    out << "   per-frame pipeline cost (wall clock, this run): median " << std::setprecision(3)
        << frame_us[frame_us.size() / 2] << " us, p99 " << frame_us[frame_us.size() * 99 / 100] << " us over "
        << frame_us.size() << " frames\n";
  }
  out << "\nOutputs in " << o.out.string() << ": model.cepmodel, replay_*.csv. Inspect the model with:\n"
      << "  build/bin/cep inspect --model " << model_path.string() << '\n';
  return 0;
}

}  // namespace cep::cli
