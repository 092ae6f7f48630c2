// cep-sim — run twin scenarios and write their recordings.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <system_error>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/sim/dataset.hpp"
#include "cep/sim/recording_plot.hpp"
#include "cep/sim/scenario.hpp"
#include "cep/sim/twin.hpp"
#include "cep/io/recording_file.hpp"
#include "pose_command.hpp"

namespace {

// One line per contact event of a recording: id, classes, start and end, peak force.
void printContactEpisodes(const cep::Recording& rec) {
  for (const cep::sim::ContactEpisode& e : cep::sim::contactEpisodes(rec)) {
    std::string classes;
    for (cep::ContactClass c : e.classes) classes += (classes.empty() ? "" : "+") + std::string(cep::toString(c));
    char line[256];
    std::snprintf(line, sizeof(line), "  event %d: %s, %.3f s to %.3f s, peak contact force %.1f N\n", e.event,
                  classes.empty() ? "unlabelled" : classes.c_str(), e.start_s, e.end_s, e.peak_force_n);
    std::cout << line;
  }
}

// `cep-sim run`: simulates the scenario open loop and writes the recording; one summary line,
// then one line per contact event.
int runCommand(const std::string& scenario_path, const std::string& out) {
  const cep::sim::Scenario scenario = cep::sim::loadScenario(scenario_path);
  const auto start = std::chrono::steady_clock::now();
  const cep::Recording rec = cep::sim::runScenario(scenario);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  cep::io::writeRecordingFile(rec, out);
  const double peak =
      rec.contact_force.empty() ? 0.0 : *std::max_element(rec.contact_force.begin(), rec.contact_force.end());
  std::cout << out << ": " << rec.frames.size() << " frames, " << rec.meta("contacts").value_or("0")
            << " contact events, peak contact force " << peak << " N, " << rec.frames.back().t << " s simulated in "
            << wall << " s\n";
  printContactEpisodes(rec);
  return 0;
}

// `cep-sim plot`: a recording as an SVG picture (tau_ext, wrench, labels over time).
int plotCommand(const std::string& recording_path, const std::string& out, double width) {
  const cep::Recording rec = cep::io::readRecordingFile(recording_path);
  cep::sim::PlotOptions options;
  options.width_px = width;
  const std::string svg = cep::sim::plotRecordingSvg(rec, options);
  std::ofstream file(out, std::ios::trunc);
  if (!file) throw cep::Error("cannot write " + out);
  file << svg;
  if (!file) throw cep::Error("write failed for " + out);
  std::cout << out << ": plot of " << rec.frames.size() << " frames\n";
  return 0;
}

// The dataset kind named on the command line (CLI11 has already checked it is paper or painting).
cep::sim::DatasetKind datasetKindOf(const std::string& which) {
  return which == "paper" ? cep::sim::DatasetKind::kPaper : cep::sim::DatasetKind::kPainting;
}

// `cep-sim dataset`: generates the paper or painting dataset into a directory.
int datasetCommand(const std::string& which, const std::string& out, std::uint64_t seed, unsigned threads) {
  cep::sim::DatasetOptions options;
  options.seed = seed;
  options.threads = threads;
  const cep::sim::DatasetKind kind = datasetKindOf(which);
  const auto start = std::chrono::steady_clock::now();
  const cep::sim::DatasetManifest m = cep::sim::buildDataset(kind, out, options, std::cout);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << out << ": " << m.recordings.size() << " recordings of the " << m.name << " dataset and manifest.json in "
            << wall << " s\n";
  return 0;
}

// `cep-sim scenarios`: writes the planned scenarios of a dataset as JSON files (no simulation),
// so any recording of it can be inspected, edited and re-run with `cep-sim run`.
int scenariosCommand(const std::string& which, const std::string& out, std::uint64_t seed) {
  cep::sim::DatasetOptions options;
  options.seed = seed;
  const cep::sim::DatasetKind kind = datasetKindOf(which);
  const std::vector<cep::sim::Scenario> scenarios = cep::sim::datasetScenarios(kind, options);
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) throw cep::Error("cannot create " + out + ": " + ec.message());
  for (const cep::sim::Scenario& s : scenarios) {
    const std::filesystem::path path = std::filesystem::path(out) / (s.name + ".json");
    std::ofstream file(path, std::ios::trunc);
    if (!file) throw cep::Error("cannot write " + path.string());
    file << cep::sim::toJson(s) << '\n';
    if (!file) throw cep::Error("write failed for " + path.string());
  }
  std::cout << out << ": " << scenarios.size() << " scenarios of the " << cep::sim::datasetName(kind)
            << " dataset (seed " << seed << ")\n";
  return 0;
}

// The options of every subcommand but `pose`, filled by CLI11.
struct Options {
  CLI::App* run = nullptr;
  CLI::App* plot = nullptr;
  CLI::App* dataset = nullptr;
  CLI::App* scenarios = nullptr;
  std::string scenario_path, out;
  std::string recording_path, plot_out;
  double width = 1200.0;
  std::string dataset_kind, dataset_out;
  std::uint64_t dataset_seed = cep::sim::DatasetOptions{}.seed;
  unsigned dataset_threads = 0;
  std::string scenarios_kind, scenarios_out;
  std::uint64_t scenarios_seed = cep::sim::DatasetOptions{}.seed;
};

void addRunAndPlot(CLI::App& app, Options& o) {
  o.run = app.add_subcommand("run", "Run a scenario open loop and write its recording CSV (SPEC §3)");
  o.run->add_option("scenario", o.scenario_path, "Scenario JSON (docs/scenarios.md)")
      ->required()
      ->check(CLI::ExistingFile);
  o.run->add_option("--out", o.out, "Output recording CSV")->required();
  o.plot = app.add_subcommand("plot", "Draw a recording (tau_ext, wrench, labels over time) as SVG");
  o.plot->add_option("recording", o.recording_path, "Recording CSV")->required()->check(CLI::ExistingFile);
  o.plot->add_option("--out", o.plot_out, "Output SVG file")->required();
  o.plot->add_option("--width", o.width, "Width [px]")->capture_default_str();
}

void addDatasetCommands(CLI::App& app, Options& o) {
  o.dataset = app.add_subcommand("dataset", "Generate the paper (SPEC §8) or painting dataset with manifest.json");
  o.dataset->add_option("kind", o.dataset_kind, "paper or painting")
      ->required()
      ->check(CLI::IsMember({"paper", "painting"}));
  o.dataset->add_option("--out", o.dataset_out, "Output directory")->required();
  o.dataset->add_option("--seed", o.dataset_seed, "Dataset seed")->capture_default_str();
  o.dataset->add_option("--threads", o.dataset_threads, "Worker threads (0 = all cores)")->capture_default_str();
  o.scenarios = app.add_subcommand(
      "scenarios", "Write a dataset's planned scenarios as JSON (no simulation; `run` one to record it)");
  o.scenarios->add_option("kind", o.scenarios_kind, "paper or painting")
      ->required()
      ->check(CLI::IsMember({"paper", "painting"}));
  o.scenarios->add_option("--out", o.scenarios_out, "Output directory")->required();
  o.scenarios->add_option("--seed", o.scenarios_seed, "Dataset seed")->capture_default_str();
}

int dispatch(const Options& o, const cep::sim::cli::PoseOptions& pose) {
  if (*o.run) return runCommand(o.scenario_path, o.out);
  if (*o.plot) return plotCommand(o.recording_path, o.plot_out, o.width);
  if (*o.dataset) return datasetCommand(o.dataset_kind, o.dataset_out, o.dataset_seed, o.dataset_threads);
  if (*o.scenarios) return scenariosCommand(o.scenarios_kind, o.scenarios_out, o.scenarios_seed);
  if (*pose.pose) return cep::sim::cli::runPoseCommand(pose);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cep-sim — the MuJoCo twin of a 7-DoF cobot: run scenarios and record them"};
  app.require_subcommand(1);
  Options o;
  cep::sim::cli::PoseOptions pose;
  addRunAndPlot(app, o);
  addDatasetCommands(app, o);
  cep::sim::cli::addPoseCommand(app, pose);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "cep-sim: " << e.what() << "\n";
    return 2;
  }
  try {
    return dispatch(o, pose);
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return 2;
  }
}
