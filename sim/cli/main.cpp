// cep-sim — run twin scenarios and write their recordings.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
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

namespace {

// `cep-sim run`: simulates the scenario open loop and writes the recording; one summary line.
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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cep-sim — the MuJoCo twin of a 7-DoF cobot: run scenarios and record them"};
  app.require_subcommand(1);
  std::string scenario_path, out;
  auto* run = app.add_subcommand("run", "Run a scenario open loop and write its recording CSV (SPEC §3)");
  run->add_option("scenario", scenario_path, "Scenario JSON (docs/scenarios.md)")->required()->check(CLI::ExistingFile);
  run->add_option("--out", out, "Output recording CSV")->required();
  std::string recording_path, plot_out;
  double width = 1200.0;
  auto* plot = app.add_subcommand("plot", "Draw a recording (tau_ext, wrench, labels over time) as SVG");
  plot->add_option("recording", recording_path, "Recording CSV")->required()->check(CLI::ExistingFile);
  plot->add_option("--out", plot_out, "Output SVG file")->required();
  plot->add_option("--width", width, "Width [px]")->capture_default_str();
  std::string dataset_kind, dataset_out;
  std::uint64_t dataset_seed = cep::sim::DatasetOptions{}.seed;
  unsigned dataset_threads = 0;
  auto* dataset = app.add_subcommand("dataset", "Generate the paper (SPEC §8) or painting dataset with manifest.json");
  dataset->add_option("kind", dataset_kind, "paper or painting")
      ->required()
      ->check(CLI::IsMember({"paper", "painting"}));
  dataset->add_option("--out", dataset_out, "Output directory")->required();
  dataset->add_option("--seed", dataset_seed, "Dataset seed")->capture_default_str();
  dataset->add_option("--threads", dataset_threads, "Worker threads (0 = all cores)")->capture_default_str();
  std::string scenarios_kind, scenarios_out;
  std::uint64_t scenarios_seed = cep::sim::DatasetOptions{}.seed;
  auto* scenarios = app.add_subcommand(
      "scenarios", "Write a dataset's planned scenarios as JSON (no simulation; `run` one to record it)");
  scenarios->add_option("kind", scenarios_kind, "paper or painting")
      ->required()
      ->check(CLI::IsMember({"paper", "painting"}));
  scenarios->add_option("--out", scenarios_out, "Output directory")->required();
  scenarios->add_option("--seed", scenarios_seed, "Dataset seed")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "cep-sim: " << e.what() << "\n";
    return 2;
  }
  try {
    if (*run) return runCommand(scenario_path, out);
    if (*plot) return plotCommand(recording_path, plot_out, width);
    if (*dataset) return datasetCommand(dataset_kind, dataset_out, dataset_seed, dataset_threads);
    if (*scenarios) return scenariosCommand(scenarios_kind, scenarios_out, scenarios_seed);
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return 2;
  }
  return 0;
}
