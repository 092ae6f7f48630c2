// cep — the offline CLI for people who work with recordings.
#include <CLI/CLI.hpp>

#include <exception>
#include <functional>
#include <iostream>

#include "cep/core/error.hpp"
#include "commands.hpp"

namespace {

using namespace cep::cli;

/// A subcommand and what runs it once its options are parsed.
struct Command {
  CLI::App* app = nullptr;
  std::function<int()> run;
};

Command addFeatures(CLI::App& app, FeaturesOptions& o) {
  auto* c = app.add_subcommand("features", "Compute the window features of a recording (SPEC §4)");
  c->add_option("--recording", o.recording, "Recording CSV")->required()->check(CLI::ExistingFile);
  c->add_option("--out", o.out, "Output CSV: t,<feature names>, one row per full window")->required();
  c->add_option("--window", o.window, "Window length N [samples]")->capture_default_str();
  c->add_option("--lag", o.lag, "Autocorrelation lag kappa [samples]")->capture_default_str();
  c->add_option("--omega-max", o.omega_max_hz, "Upper frequency of the spectral norm band [Hz]")->capture_default_str();
  return {c, [&o] { return runFeatures(o, std::cerr); }};
}

Command addChangepoints(CLI::App& app, ChangepointsOptions& o) {
  auto* c = app.add_subcommand("changepoints", "Find K changepoints of a series (RMS level, SPEC §5)");
  c->add_option("--series", o.series, "CSV with one numeric column, optional header")->required()->check(CLI::ExistingFile);
  c->add_option("--count", o.count, "Number of changepoints K")->required();
  c->add_option("--min-length", o.min_length, "Minimum segment length [samples]")->capture_default_str();
  return {c, [&o] { return runChangepoints(o, std::cout, std::cerr); }};
}

Command addDetect(CLI::App& app, DetectOptions& o) {
  auto* c = app.add_subcommand("detect", "Contact events of a recording (TBM or DBM)");
  c->add_option("--recording", o.recording, "Recording CSV")->required()->check(CLI::ExistingFile);
  c->add_option("--model", o.model, "Model artifact whose detector to use")->check(CLI::ExistingFile);
  c->add_option("--free-air", o.free_air, "Free-air recordings to fit the detector on (repeatable)")
      ->check(CLI::ExistingFile);
  c->add_option("--reference", o.reference, "The task's free-air reference run (DBM)")->check(CLI::ExistingFile);
  c->add_option("--method", o.method, "auto, tbm or dbm")->check(CLI::IsMember({"auto", "tbm", "dbm"}))->capture_default_str();
  c->add_option("--k", o.k, "TBM threshold factor k (sigmas)")->capture_default_str();
  c->add_option("--merge-gap", o.merge_gap, "Bridge gaps shorter than this [samples]")->capture_default_str();
  c->add_option("--contacts", o.contacts, "DBM offline labelling: number of contacts (K = 2*contacts changepoints)");
  c->add_option("--flags-out", o.flags_out, "Write per-sample t,flag[,distance] CSV here");
  c->add_flag("--terms", o.terms, "DBM: add the distance's term of every dimension to the --flags-out CSV (d_px ... d_q7)");
  return {c, [&o] { return runDetect(o, std::cout, std::cerr); }};
}

/// --split of the recording reports: train or test.
void addSplit(CLI::App* c, std::optional<cep::Split>& split) {
  c->add_option_function<std::string>(
       "--split", [&split](const std::string& v) { split = cep::parseSplit(v); },
       "Only recordings of this split, train or test (manifest field, else metadata `split`)")
      ->check(CLI::IsMember({"train", "test"}));
}

Command addSeparability(CLI::App& app, SeparabilityCliOptions& o) {
  auto* c = app.add_subcommand(
      "separability", "Best single-threshold rules between two contact classes over the true events of recordings");
  c->add_option("--recordings", o.recordings, "Folder of *.csv recordings (manifest.json gives splits)")->required();
  c->add_option("--classes", o.class_pairs, "Two classes 'a,b' (repeatable; default task_contact,control_contact)");
  c->add_option("--top", o.top, "Rules to list per comparison")->capture_default_str();
  c->add_option("--merge-gap", o.merge_gap, "Bridge gaps of event 0 shorter than this between runs of one event id [samples]")
      ->capture_default_str();
  addSplit(c, o.split);
  c->add_option("--out", o.out, "Also write the report as markdown here");
  c->add_flag("--motion-features", o.motion_features,
              "Also the planned-motion features (plan_speed, plan_work, plan_cos, deviation_work) against each "
              "recording's reference run (metadata `reference`, a file of the folder)");
  return {c, [&o] { return runSeparability(o, std::cout, std::cerr); }};
}

Command addStats(CLI::App& app, StatsCliOptions& o) {
  auto* c = app.add_subcommand("stats", "Free-air residuals and contact-event force statistics of recordings");
  c->add_option("--recordings", o.recordings, "Folder of *.csv recordings (manifest.json gives splits)")->required();
  c->add_option("--merge-gap", o.merge_gap, "Bridge gaps of event 0 shorter than this between runs of one event id [samples]")
      ->capture_default_str();
  addSplit(c, o.split);
  c->add_option("--out", o.out, "Also write the tables as markdown here");
  return {c, [&o] { return runStats(o, std::cout, std::cerr); }};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cep — Contact Event Pipeline, offline tools for recordings and models"};
  app.require_subcommand(1);
  FeaturesOptions features;
  ChangepointsOptions changepoints;
  DetectOptions detect;
  std::filesystem::path inspect_model;
  DemoOptions demo{"data/samples", "out/demo"};
  SeparabilityCliOptions separability;
  StatsCliOptions stats;
  std::vector<Command> commands{addFeatures(app, features), addChangepoints(app, changepoints), addDetect(app, detect)};
  auto* inspect = app.add_subcommand("inspect", "Show what is in a model artifact");
  inspect->add_option("--model", inspect_model, "Model artifact")->required()->check(CLI::ExistingFile);
  commands.push_back({inspect, [&] { return runInspect(inspect_model, std::cout); }});
  auto* d = app.add_subcommand("demo", "End-to-end demonstration of the core on the sample recordings");
  d->add_option("--samples", demo.samples, "Folder with the sample recordings")->check(CLI::ExistingDirectory)->capture_default_str();
  d->add_option("--out", demo.out, "Output folder")->capture_default_str();
  commands.push_back({d, [&] { return runDemo(demo, std::cout); }});
  commands.push_back(addSeparability(app, separability));
  commands.push_back(addStats(app, stats));

  CLI11_PARSE(app, argc, argv);
  try {
    for (const auto& c : commands) {
      if (c.app->parsed()) return c.run();
    }
  } catch (const cep::Error& e) {
    std::cerr << e.what() << '\n';
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "cep: unexpected error: " << e.what() << '\n';
    return 3;
  }
  return 1;
}
