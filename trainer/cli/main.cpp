// cep-trainer — turns labelled recordings into published, versioned models (batch jobs and
// the gRPC trainer service), and administers the model registry.
#include <CLI/CLI.hpp>

#include <exception>
#include <iostream>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "cep/core/error.hpp"
#include "cep/trainer/trainer_service.hpp"
#include "commands.hpp"

int main(int argc, char** argv) {
  using namespace cep::trainer;
  using namespace cep::trainer::cli;
  CLI::App app{"cep-trainer — train contact type classifiers and manage the model registry"};
  app.require_subcommand(1);
  app.fallthrough();  // `cep-trainer serve --registry P` as well as `cep-trainer --registry P serve`
  std::string registry = "var/cep.db";
  app.add_option("--registry", registry, "Registry database (SQLite file)")->capture_default_str();

  ImportOptions io;
  auto* import = app.add_subcommand("import", "Import a directory of CSV recordings into the registry");
  import->add_option("--recordings", io.recordings, "Directory of .csv recordings (manifest.json gives the split)")
      ->required()
      ->check(CLI::ExistingDirectory);
  import->add_option("--split", io.split, "Assign this split to every recording (train or test)")
      ->check(CLI::IsMember({"train", "test"}));

  TrainOptions to;
  std::string method = "tbm", select_by = "grouped";
  std::vector<double> log2_c = to.spec.log2_c, log2_gamma = to.spec.log2_gamma;
  std::optional<double> margin;
  std::string spec_file;
  auto* train = app.add_subcommand("train", "Train a model (thesis Alg. 1) and publish it as staged");
  train->add_option("--recordings", to.recordings, "Import this directory first")->check(CLI::ExistingDirectory);
  train->add_option("--spec", spec_file, "Training spec JSON (options given here override it)")
      ->check(CLI::ExistingFile);
  auto* method_opt = train->add_option("--method", method, "tbm, dbm or hybrid")->check(CLI::IsMember({"tbm", "dbm", "hybrid"}))->capture_default_str();
  auto* window_opt = train->add_option("--window", to.spec.features.window, "Window N [samples]")->capture_default_str();
  auto* kappa_opt = train->add_option("--kappa", to.spec.features.lag, "Autocorrelation lag [samples]")->capture_default_str();
  auto* omega_opt = train->add_option("--omega-max", to.spec.features.omega_max_hz, "Spectral band upper bound [Hz]")->capture_default_str();
  auto* k_opt = train->add_option("--tbm-k", to.spec.tbm_k, "TBM threshold [free-air sigmas]")->capture_default_str();
  auto* stride_opt = train->add_option("--stride", to.spec.stride, "Samples between training windows")->capture_default_str();
  auto* folds_opt = train->add_option("--folds", to.spec.folds, "k of k-fold CV")->capture_default_str();
  auto* c_opt = train->add_option("--log2-c", log2_c, "Grid of log2 C (comma-separated)")->delimiter(',');
  auto* g_opt = train->add_option("--log2-gamma", log2_gamma, "Grid of log2 gamma (comma-separated)")->delimiter(',');
  auto* sel_opt = train->add_option("--select-by", select_by, "CV that picks (C, gamma): grouped or random")
                      ->check(CLI::IsMember({"grouped", "random"}))
                      ->capture_default_str();
  auto* both_opt = train->add_flag("--full-grid-both", to.spec.full_grid_both, "Run the whole grid for both CV kinds");
  auto* split_opt = train->add_option("--split", to.spec.split, "Registry recordings to use: train, test or all")->capture_default_str();
  auto* seed_opt = train->add_option("--seed", to.spec.seed, "Seed of folds and sampling")->capture_default_str();
  auto* threads_opt = train->add_option("--threads", to.spec.threads, "CV worker threads (0 = all cores)")->capture_default_str();
  auto* analysis_opt = train->add_flag("--analysis", to.spec.analysis, "Parameter sweep (N, kappa, omega_max) and MRMR/ReliefF rankings");
  auto* balance_opt = train->add_option("--balance-classes", to.spec.balance_classes, "Weight C by class frequency (true/false)")->capture_default_str();
  auto* unlabelled_opt =
      train->add_option("--train-unlabelled-contact", to.spec.train_unlabelled_contact,
                        "Train on in-contact windows without a ground-truth label, e.g. a collision after its first 200 ms (true/false)")
          ->capture_default_str();
  auto* horizon_opt =
      train->add_option("--contact-horizon", to.spec.contact_horizon_s,
                        "Task and control windows only from the first S seconds of each contact (0 = the whole event)")
          ->capture_default_str();
  auto* tails_opt =
      train
          ->add_option("--label-contact-tails", to.spec.label_contact_tails,
                       "Windows just past a contact that still hold it take its label, not none (false = SPEC) "
                       "(true/false)")
          ->capture_default_str();
  auto* motion_opt =
      train
          ->add_option("--motion-features", to.spec.motion_features,
                       "DBM/HYBRID: add the planned-motion features (plan_speed, plan_work, plan_cos, deviation_work) to every window "
                       "(false = SPEC) (true/false)")
          ->capture_default_str();
  auto* motion_weight_opt =
      train
          ->add_option("--motion-weight", to.spec.motion_weight,
                       "With --motion-features: their normalised range is [0, W] instead of [0, 1]")
          ->capture_default_str();
  auto* dbm_factor_opt =
      train->add_option("--dbm-threshold-factor", to.spec.dbm_threshold_factor,
                        "DBM online threshold as a multiple of the mean distance at the training changepoints (1 = SPEC)")
          ->capture_default_str();
  auto* rep_scales_opt =
      train
          ->add_option("--dbm-repeatability-scales", to.spec.dbm_repeatability_scales,
                       "DBM scales of tau_ext and w from the run-to-run repeatability (each contact recording "
                       "against its reference) instead of the free-air spread (SPEC) (true/false)")
          ->capture_default_str();
  auto* rel_tol_opt =
      train
          ->add_option("--dbm-relative-tolerance", to.spec.dbm_relative_tolerance,
                       "DBM: wrench deviations relative to the reference's own load at the tool, scale s + A |y| "
                       "(0 = SPEC) [0, 1]")
          ->capture_default_str();
  auto* none_factor_opt =
      train->add_option("--dbm-none-factor", to.spec.dbm_none_factor,
                        "DBM none windows from detections at this fraction of the online threshold (0..1]")
          ->capture_default_str();
  std::string classifier_input = "sensors";
  auto* input_opt = train
                        ->add_option("--classifier-input", classifier_input,
                                     "DBM/HYBRID classifier windows from the sensors as measured (SPEC), their "
                                     "deviation from the reference run, or that of tau_ext only")
                        ->check(CLI::IsMember({"sensors", "deviation", "tau_deviation"}))
                        ->capture_default_str();
  auto* margin_opt = train->add_option("--auto-activate-margin", margin,
                                       "Activate if grouped-CV mean recall beats the active model by this (0..1)");
  train->add_option("--segments", to.segments, "Reviewed segments CSV (from `segments`, corrected)")->check(CLI::ExistingFile);
  train->add_flag("--activate", to.activate, "Activate the new model right away (audited)");
  train->add_flag("--quiet", to.quiet, "No progress output");

  SegmentsOptions so;
  auto* segments = app.add_subcommand("segments", "Export TBM-detected segments for review (thesis' labelling step)");
  segments->add_option("--recordings", so.recordings, "Directory of .csv recordings")->required()->check(CLI::ExistingDirectory);
  segments->add_option("--out", so.out, "Segments CSV to write")->required();
  segments->add_option("--tbm-k", so.tbm_k, "TBM threshold [free-air sigmas]")->capture_default_str();
  segments->add_option("--merge-gap", so.merge_gap, "Bridge gaps shorter than this [samples]")->capture_default_str();

  auto* models = app.add_subcommand("models", "List the models in the registry");
  auto* recordings = app.add_subcommand("recordings", "List the recordings in the registry");
  auto* jobs = app.add_subcommand("jobs", "List training jobs");
  auto* audit = app.add_subcommand("audit", "Show the audit log of activations and rollbacks");
  std::int64_t version = 0;
  auto* show = app.add_subcommand("show", "Show a model's parameters and cross-validation results");
  show->add_option("version", version, "Model version")->required();
  std::string export_out;
  std::optional<std::string> report_out;
  auto* exp = app.add_subcommand("export", "Write a model's artifact (and report) to files");
  exp->add_option("version", version, "Model version (0 = the active model)")->required();
  exp->add_option("--out", export_out, "Artifact file (.cepmodel)")->required();
  exp->add_option("--report", report_out, "HTML report file");
  EvaluateOptions eo;
  std::string eval_recordings, eval_json, eval_dump;
  long long eval_hold = -1;
  double eval_filter = -1.0;
  bool eval_filter_collisions = false;
  double eval_delay = -1.0;
  double eval_impact = -1.0;
  std::string eval_filter_mode;
  auto* evaluate = app.add_subcommand("evaluate", "Replay held-out recordings through a model (SPEC §7 metrics)");
  evaluate->add_option("version", eo.version, "Model version (0 = the active model)")->capture_default_str();
  evaluate->add_option("--split", eo.split, "Registry recordings to replay: test, train or all")->capture_default_str();
  evaluate->add_option("--recordings", eval_recordings, "Replay this directory instead (manifest.json gives the split)")
      ->check(CLI::ExistingDirectory);
  evaluate->add_option("--json", eval_json, "Also write the figures as JSON here");
  evaluate->add_option("--dump", eval_dump,
                       "Write per-frame CSVs (time, detection, verdicts, probabilities, reaction, truth) per recording into this directory");
  evaluate->add_option("--hold", eval_hold, "Online hold of the detector flags [frames] (default: the model's merge_gap - 1)")
      ->check(CLI::NonNegativeNumber);
  evaluate->add_option("--filter", eval_filter, "Event filter time constant [s] (0 = each window's own verdict; default: the pipeline's)")
      ->check(CLI::NonNegativeNumber);
  evaluate->add_option("--filter-mode", eval_filter_mode,
                       "Event filter: evidence (leaky sum of log-probabilities, the default) or vote (the class most windows named)")
      ->check(CLI::IsMember({"evidence", "vote"}));
  evaluate->add_flag("--filter-collisions", eval_filter_collisions,
                     "Let the event filter weigh collision verdicts too (default: a collision window stops at once)");
  evaluate
      ->add_option("--impact-window", eval_impact,
                   "Event filter: a collision window stops at once only this long after an event starts [s], "
                   "later ones go through the evidence (default: always at once)")
      ->check(CLI::PositiveNumber);
  evaluate->add_option("--decision-delay", eval_delay, "Event filter: hold back task/control verdicts this long after an event starts [s]")
      ->check(CLI::NonNegativeNumber);
  std::string reason;
  auto* activate = app.add_subcommand("activate", "Make a model the active one (audited)");
  activate->add_option("version", version, "Model version")->required();
  activate->add_option("--reason", reason, "Recorded in the audit log");
  auto* rollback = app.add_subcommand("rollback", "Re-activate the model that was active before the current one");
  rollback->add_option("--reason", reason, "Recorded in the audit log");

  TrainerServer::Options serve_opt;
  auto* serve = app.add_subcommand("serve", "Run the gRPC Trainer and Registry services");
  serve->add_option("--listen", serve_opt.listen, "Address to listen on (host:port; port 0 picks one)")->capture_default_str();

  CLI11_PARSE(app, argc, argv);
  // Logs go to stderr; stdout carries results (and `serve`'s "listening on" line).
  spdlog::set_default_logger(spdlog::stderr_color_mt("cep-trainer"));
  try {
    if (*import) {
      io.registry = registry;
      return runImport(io, std::cout);
    }
    if (*train) {
      to.registry = registry;
      if (!spec_file.empty()) {
        const TrainingSpec file_spec = parseTrainingSpec(readFile(spec_file));
        // Options given on the command line override the file.
        TrainingSpec merged = file_spec;
        if (method_opt->count()) merged.method = *cep::parseDetectionMethod(method);
        if (window_opt->count()) merged.features.window = to.spec.features.window;
        if (kappa_opt->count()) merged.features.lag = to.spec.features.lag;
        if (omega_opt->count()) merged.features.omega_max_hz = to.spec.features.omega_max_hz;
        if (k_opt->count()) merged.tbm_k = to.spec.tbm_k;
        if (stride_opt->count()) merged.stride = to.spec.stride;
        if (folds_opt->count()) merged.folds = to.spec.folds;
        if (c_opt->count()) merged.log2_c = log2_c;
        if (g_opt->count()) merged.log2_gamma = log2_gamma;
        if (sel_opt->count()) merged.select_by = *parseCvKind(select_by);
        if (both_opt->count()) merged.full_grid_both = true;
        if (split_opt->count()) merged.split = to.spec.split;
        if (seed_opt->count()) merged.seed = to.spec.seed;
        if (threads_opt->count()) merged.threads = to.spec.threads;
        if (analysis_opt->count()) merged.analysis = true;
        if (balance_opt->count()) merged.balance_classes = to.spec.balance_classes;
        if (unlabelled_opt->count()) merged.train_unlabelled_contact = to.spec.train_unlabelled_contact;
        if (horizon_opt->count()) merged.contact_horizon_s = to.spec.contact_horizon_s;
        if (tails_opt->count()) merged.label_contact_tails = to.spec.label_contact_tails;
        if (motion_opt->count()) merged.motion_features = to.spec.motion_features;
        if (motion_weight_opt->count()) merged.motion_weight = to.spec.motion_weight;
        if (dbm_factor_opt->count()) merged.dbm_threshold_factor = to.spec.dbm_threshold_factor;
        if (none_factor_opt->count()) merged.dbm_none_factor = to.spec.dbm_none_factor;
        if (rep_scales_opt->count()) merged.dbm_repeatability_scales = to.spec.dbm_repeatability_scales;
        if (rel_tol_opt->count()) merged.dbm_relative_tolerance = to.spec.dbm_relative_tolerance;
        if (input_opt->count()) merged.classifier_input = *cep::parseClassifierInput(classifier_input);
        if (margin_opt->count()) merged.auto_activate_margin = margin;
        to.spec = merged;
      } else {
        to.spec.method = *cep::parseDetectionMethod(method);
        to.spec.log2_c = log2_c;
        to.spec.log2_gamma = log2_gamma;
        to.spec.select_by = *parseCvKind(select_by);
        to.spec.auto_activate_margin = margin;
        to.spec.classifier_input = *cep::parseClassifierInput(classifier_input);
      }
      if (to.spec.split == "all") to.spec.split = "";
      return runTrain(to, std::cout);
    }
    if (*segments) return runSegments(so, std::cout);
    if (*models) return runListModels(registry, std::cout);
    if (*recordings) return runListRecordings(registry, std::cout);
    if (*jobs) return runListJobs(registry, std::cout);
    if (*audit) return runAudit(registry, std::cout);
    if (*show) return runShowModel(registry, version, std::cout);
    if (*exp) {
      return runExport(registry, version, export_out,
                       report_out ? std::optional<std::filesystem::path>(*report_out) : std::nullopt, std::cout);
    }
    if (*evaluate) {
      eo.registry = registry;
      if (eo.split == "all") eo.split = "";
      if (!eval_recordings.empty()) eo.recordings = eval_recordings;
      if (!eval_json.empty()) eo.json_out = eval_json;
      if (!eval_dump.empty()) eo.dump_dir = eval_dump;
      if (eval_hold >= 0) eo.hold_frames = static_cast<std::size_t>(eval_hold);
      if (eval_filter >= 0.0 || eval_filter_collisions || eval_delay >= 0.0 || eval_impact > 0.0 ||
          !eval_filter_mode.empty()) {
        cep::VerdictFilterConfig filter;
        if (eval_filter_mode == "vote") filter.mode = cep::VerdictFilterMode::kVote;
        if (eval_filter >= 0.0) filter.time_constant_s = eval_filter;
        filter.collision_immediate = !eval_filter_collisions;
        if (eval_delay >= 0.0) filter.decision_delay_s = eval_delay;
        if (eval_impact > 0.0) filter.impact_window_s = eval_impact;
        eo.filter = filter;
      }
      return runEvaluate(eo, std::cout);
    }
    if (*activate) return runActivate(registry, version, reason.empty() ? "cep-trainer activate" : reason, std::cout);
    if (*rollback) return runRollback(registry, reason.empty() ? "cep-trainer rollback" : reason, std::cout);
    if (*serve) {
      serve_opt.registry = registry;
      return runServe(serve_opt);
    }
  } catch (const std::exception& e) {
    std::cerr << e.what() << '\n';
    return 2;
  }
  return 0;
}
