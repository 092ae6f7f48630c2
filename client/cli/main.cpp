// cep — the offline CLI for people who work with recordings.
#include <CLI/CLI.hpp>

#include <exception>
#include <iostream>

#include "cep/core/error.hpp"
#include "commands.hpp"

int main(int argc, char** argv) {
  using namespace cep::cli;
  CLI::App app{"cep — Contact Event Pipeline, offline tools for recordings and models"};
  app.require_subcommand(1);

  FeaturesOptions fo;
  auto* features = app.add_subcommand("features", "Compute the window features of a recording (SPEC §4)");
  features->add_option("--recording", fo.recording, "Recording CSV")->required()->check(CLI::ExistingFile);
  features->add_option("--out", fo.out, "Output CSV: t,<feature names>, one row per full window")->required();
  features->add_option("--window", fo.window, "Window length N [samples]")->capture_default_str();
  features->add_option("--lag", fo.lag, "Autocorrelation lag kappa [samples]")->capture_default_str();
  features->add_option("--omega-max", fo.omega_max_hz, "Upper frequency of the spectral norm band [Hz]")
      ->capture_default_str();

  ChangepointsOptions co;
  auto* changepoints = app.add_subcommand("changepoints", "Find K changepoints of a series (RMS level, SPEC §5)");
  changepoints->add_option("--series", co.series, "CSV with one numeric column, optional header")
      ->required()
      ->check(CLI::ExistingFile);
  changepoints->add_option("--count", co.count, "Number of changepoints K")->required();
  changepoints->add_option("--min-length", co.min_length, "Minimum segment length [samples]")->capture_default_str();

  DetectOptions dopt;
  std::vector<std::string> free_air;
  std::string model, reference, flags_out;
  std::size_t contacts = 0;
  auto* detect = app.add_subcommand("detect", "Contact events of a recording (TBM or DBM)");
  detect->add_option("--recording", dopt.recording, "Recording CSV")->required()->check(CLI::ExistingFile);
  detect->add_option("--model", model, "Model artifact whose detector to use")->check(CLI::ExistingFile);
  detect->add_option("--free-air", free_air, "Free-air recordings to fit the detector on (repeatable)")
      ->check(CLI::ExistingFile);
  detect->add_option("--reference", reference, "The task's free-air reference run (DBM)")->check(CLI::ExistingFile);
  detect->add_option("--method", dopt.method, "auto, tbm or dbm")
      ->check(CLI::IsMember({"auto", "tbm", "dbm"}))
      ->capture_default_str();
  detect->add_option("--k", dopt.k, "TBM threshold factor k (sigmas)")->capture_default_str();
  detect->add_option("--merge-gap", dopt.merge_gap, "Bridge gaps shorter than this [samples]")->capture_default_str();
  auto* contacts_opt = detect->add_option(
      "--contacts", contacts, "DBM offline labelling: number of contacts (K = 2*contacts changepoints)");
  detect->add_option("--flags-out", flags_out, "Write per-sample t,flag[,distance] CSV here");
  detect->add_flag("--terms", dopt.terms,
                   "DBM: add the distance's term of every dimension to the --flags-out CSV (d_px ... d_q7)");

  std::string inspect_model;
  auto* inspect = app.add_subcommand("inspect", "Show what is in a model artifact");
  inspect->add_option("--model", inspect_model, "Model artifact")->required()->check(CLI::ExistingFile);

  DemoOptions demo_opt{"data/samples", "out/demo"};
  auto* demo = app.add_subcommand("demo", "End-to-end demonstration of the core on the sample recordings");
  demo->add_option("--samples", demo_opt.samples, "Folder with the sample recordings")
      ->check(CLI::ExistingDirectory)
      ->capture_default_str();
  demo->add_option("--out", demo_opt.out, "Output folder")->capture_default_str();

  SeparabilityCliOptions sep_opt;
  std::vector<std::string> sep_classes;
  std::string sep_split, sep_out;
  auto* separability = app.add_subcommand(
      "separability", "Best single-threshold rules between two contact classes over the true events of recordings");
  separability->add_option("--recordings", sep_opt.recordings, "Folder: the files of its manifest.json, else every *.csv")
      ->required();
  separability->add_option("--classes", sep_classes, "Two classes 'a,b' (repeatable; default task_contact,control_contact)");
  separability->add_option("--top", sep_opt.top, "Rules to list per comparison")->capture_default_str();
  separability->add_option("--merge-gap", sep_opt.merge_gap,
                           "Bridge gaps of event 0 shorter than this between runs of one event id [samples]")
      ->capture_default_str();
  separability->add_option("--split", sep_split, "Only recordings of this split (manifest field or metadata `split`)");
  separability->add_option("--out", sep_out, "Also write the report as markdown here");
  separability->add_flag("--motion-features", sep_opt.motion_features,
                         "Also the planned-motion features (plan_speed, plan_work, plan_cos, deviation_work) against "
                         "each recording's reference run (metadata `reference`, a file of the folder)");

  StatsCliOptions stats_opt;
  std::string stats_split, stats_out;
  auto* stats = app.add_subcommand("stats", "Free-air residuals and contact-event force statistics of recordings");
  stats->add_option("--recordings", stats_opt.recordings, "Folder: the files of its manifest.json, else every *.csv")
      ->required();
  stats->add_option("--merge-gap", stats_opt.merge_gap,
                    "Bridge gaps of event 0 shorter than this between runs of one event id [samples]")
      ->capture_default_str();
  stats->add_option("--split", stats_split, "Only recordings of this split (manifest field or metadata `split`)");
  stats->add_option("--out", stats_out, "Also write the tables as markdown here");

  CLI11_PARSE(app, argc, argv);
  try {
    if (features->parsed()) return runFeatures(fo, std::cerr);
    if (changepoints->parsed()) return runChangepoints(co, std::cout, std::cerr);
    if (detect->parsed()) {
      for (const auto& f : free_air) dopt.free_air.emplace_back(f);
      if (!model.empty()) dopt.model = model;
      if (!reference.empty()) dopt.reference = reference;
      if (!flags_out.empty()) dopt.flags_out = flags_out;
      if (contacts_opt->count() > 0) dopt.contacts = contacts;
      return runDetect(dopt, std::cout, std::cerr);
    }
    if (inspect->parsed()) return runInspect(inspect_model, std::cout);
    if (demo->parsed()) return runDemo(demo_opt, std::cout);
    if (separability->parsed()) {
      if (!sep_classes.empty()) sep_opt.class_pairs = sep_classes;
      if (!sep_split.empty()) sep_opt.split = sep_split;
      if (!sep_out.empty()) sep_opt.out = sep_out;
      return runSeparability(sep_opt, std::cout, std::cerr);
    }
    if (stats->parsed()) {
      if (!stats_split.empty()) stats_opt.split = stats_split;
      if (!stats_out.empty()) stats_opt.out = stats_out;
      return runStats(stats_opt, std::cout, std::cerr);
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
