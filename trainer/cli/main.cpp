// cep-trainer — turns labelled recordings into published, versioned models (batch jobs and
// the gRPC trainer service), and administers the model registry.
#include <CLI/CLI.hpp>

#include <exception>
#include <functional>
#include <iostream>
#include <memory>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "cep/core/error.hpp"
#include "cep/io/atomic_file.hpp"
#include "cep/rpc/auth.hpp"
#include "cep/trainer/trainer_service.hpp"
#include "commands.hpp"

namespace {

using namespace cep::trainer;
using namespace cep::trainer::cli;

/// `train`'s options. Each sets one TrainingSpec field when it is given, on top of the --spec
/// file (or the defaults), so the command line overrides the file field by field.
class SpecOptions {
 public:
  explicit SpecOptions(CLI::App* cmd) : cmd_(cmd) {}

  /// An option with a value (shown with its default); `apply(spec, value)` sets the field.
  template <class T, class Apply>
  CLI::Option* add(const std::string& name, T default_value, const std::string& help, Apply apply) {
    auto value = std::make_shared<T>(std::move(default_value));
    CLI::Option* opt = cmd_->add_option(name, *value, help)->capture_default_str();
    overrides_.push_back([opt, value, apply](TrainingSpec& s) {
      if (opt->count() != 0) apply(s, *value);
    });
    return opt;
  }
  /// A flag that sets a boolean field to true.
  void flag(const std::string& name, const std::string& help, std::function<void(TrainingSpec&)> apply) {
    CLI::Option* opt = cmd_->add_flag(name, help);
    overrides_.push_back([opt, apply](TrainingSpec& s) {
      if (opt->count() != 0) apply(s);
    });
  }
  /// `base` with every given option applied.
  TrainingSpec applyTo(TrainingSpec base) const {
    for (const auto& o : overrides_) o(base);
    return base;
  }

 private:
  CLI::App* cmd_;
  std::vector<std::function<void(TrainingSpec&)>> overrides_;
};

/// Window, detector and labelling options of `train`.
void addLabellingOptions(SpecOptions& o, const TrainingSpec& d) {
  o.add("--method", std::string(cep::toString(d.method)), "tbm, dbm or hybrid",
        [](TrainingSpec& s, const std::string& v) { s.method = *cep::parseDetectionMethod(v); })
      ->check(CLI::IsMember({"tbm", "dbm", "hybrid"}));
  o.add("--window", d.features.window, "Window N [samples]", [](TrainingSpec& s, std::size_t v) { s.features.window = v; });
  o.add("--kappa", d.features.lag, "Autocorrelation lag [samples]", [](TrainingSpec& s, std::size_t v) { s.features.lag = v; });
  o.add("--omega-max", d.features.omega_max_hz, "Spectral band upper bound [Hz]",
        [](TrainingSpec& s, double v) { s.features.omega_max_hz = v; });
  o.add("--tbm-k", d.tbm_k, "TBM threshold [free-air sigmas]", [](TrainingSpec& s, double v) { s.tbm_k = v; });
  o.add("--stride", d.stride, "Samples between training windows", [](TrainingSpec& s, std::size_t v) { s.stride = v; });
  o.add("--train-unlabelled-contact", d.train_unlabelled_contact,
        "Train on in-contact windows without a ground-truth label, e.g. a collision after its first 200 ms (true/false)",
        [](TrainingSpec& s, bool v) { s.train_unlabelled_contact = v; });
  o.add("--contact-horizon", d.contact_horizon_s,
        "Task and control windows only from the first S seconds of each contact (0 = the whole event)",
        [](TrainingSpec& s, double v) { s.contact_horizon_s = v; });
  o.add("--label-contact-tails", d.label_contact_tails,
        "Windows just past a contact that still hold it take its label, not none (false = SPEC) (true/false)",
        [](TrainingSpec& s, bool v) { s.label_contact_tails = v; });
  o.add("--motion-features", d.motion_features,
        "DBM/HYBRID: add the planned-motion features (plan_speed, plan_work, plan_cos, deviation_work) to every "
        "window (false = SPEC) (true/false)",
        [](TrainingSpec& s, bool v) { s.motion_features = v; });
  o.add("--motion-weight", d.motion_weight, "With --motion-features: their normalised range is [0, W] instead of [0, 1]",
        [](TrainingSpec& s, double v) { s.motion_weight = v; });
  o.add("--dbm-threshold-factor", d.dbm_threshold_factor,
        "DBM online threshold as a multiple of the mean distance at the training changepoints (1 = SPEC)",
        [](TrainingSpec& s, double v) { s.dbm_threshold_factor = v; });
  o.add("--dbm-repeatability-scales", d.dbm_repeatability_scales,
        "DBM scales of tau_ext and w from the run-to-run repeatability (each contact recording against its "
        "reference) instead of the free-air spread (SPEC) (true/false)",
        [](TrainingSpec& s, bool v) { s.dbm_repeatability_scales = v; });
  o.add("--dbm-relative-tolerance", d.dbm_relative_tolerance,
        "DBM: wrench deviations relative to the reference's own load at the tool, scale s + A |y| (0 = SPEC) [0, 1]",
        [](TrainingSpec& s, double v) { s.dbm_relative_tolerance = v; });
  o.add("--dbm-none-factor", d.dbm_none_factor,
        "DBM none windows from detections at this fraction of the online threshold (0..1]",
        [](TrainingSpec& s, double v) { s.dbm_none_factor = v; });
  o.add("--classifier-input", std::string(cep::toString(d.classifier_input)),
        "DBM/HYBRID classifier windows from the sensors as measured (SPEC), their deviation from the reference run, "
        "or that of tau_ext only",
        [](TrainingSpec& s, const std::string& v) { s.classifier_input = *cep::parseClassifierInput(v); })
      ->check(CLI::IsMember({"sensors", "deviation", "tau_deviation"}));
}

/// Cross-validation, data and publication options of `train`.
void addSelectionOptions(SpecOptions& o, const TrainingSpec& d) {
  o.add("--folds", d.folds, "k of k-fold CV", [](TrainingSpec& s, int v) { s.folds = v; });
  o.add("--log2-c", d.log2_c, "Grid of log2 C (comma-separated)",
        [](TrainingSpec& s, const std::vector<double>& v) { s.log2_c = v; })
      ->delimiter(',');
  o.add("--log2-gamma", d.log2_gamma, "Grid of log2 gamma (comma-separated)",
        [](TrainingSpec& s, const std::vector<double>& v) { s.log2_gamma = v; })
      ->delimiter(',');
  o.add("--select-by", std::string(toString(d.select_by)), "CV that picks (C, gamma): grouped or random",
        [](TrainingSpec& s, const std::string& v) { s.select_by = *parseCvKind(v); })
      ->check(CLI::IsMember({"grouped", "random"}));
  o.flag("--full-grid-both", "Run the whole grid for both CV kinds", [](TrainingSpec& s) { s.full_grid_both = true; });
  o.add("--split", splitName(d.split), "Registry recordings to use: train, test or all",
        [](TrainingSpec& s, const std::string& v) { s.split = v == "all" ? std::nullopt : cep::parseSplit(v); })
      ->check(CLI::IsMember({"train", "test", "all"}));
  o.add("--seed", d.seed, "Seed of folds and sampling", [](TrainingSpec& s, std::uint64_t v) { s.seed = v; });
  o.add("--threads", d.threads, "CV worker threads (0 = all cores)", [](TrainingSpec& s, unsigned v) { s.threads = v; });
  o.flag("--analysis", "Parameter sweep (N, kappa, omega_max) and MRMR/ReliefF rankings",
         [](TrainingSpec& s) { s.analysis = true; });
  o.add("--balance-classes", d.balance_classes, "Weight C by class frequency (true/false)",
        [](TrainingSpec& s, bool v) { s.balance_classes = v; });
  o.add("--auto-activate-margin", 0.0, "Activate if grouped-CV mean recall beats the active model by this (0..1)",
        [](TrainingSpec& s, double v) { s.auto_activate_margin = v; })
      ->default_str("none");
}

struct TrainCommand {
  CLI::App* cmd = nullptr;
  TrainOptions options;
  std::string spec_file;
  std::unique_ptr<SpecOptions> spec;
};

void addTrain(CLI::App& app, TrainCommand& t) {
  t.cmd = app.add_subcommand("train", "Train a model (thesis Alg. 1) and publish it as staged");
  t.cmd->add_option("--recordings", t.options.recordings, "Import this directory first")->check(CLI::ExistingDirectory);
  t.cmd->add_option("--spec", t.spec_file, "Training spec JSON (options given here override it)")->check(CLI::ExistingFile);
  t.spec = std::make_unique<SpecOptions>(t.cmd);
  const TrainingSpec defaults;
  addLabellingOptions(*t.spec, defaults);
  addSelectionOptions(*t.spec, defaults);
  t.cmd->add_option("--segments", t.options.segments, "Reviewed segments CSV (from `segments`, corrected)")
      ->check(CLI::ExistingFile);
  t.cmd->add_option("--min-grouped-recall", t.options.run.min_grouped_recall,
                    "Quality gate: a model whose grouped-CV mean recall is below this stays staged, held [0, 1]")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  t.cmd->add_flag("--activate", t.options.activate, "Activate the new model right away (audited; not a held one)");
  t.cmd->add_flag("--quiet", t.options.quiet, "No progress output");
}

int runTrainCommand(TrainCommand& t, const std::string& registry) {
  t.options.registry = registry;
  const TrainingSpec base = t.spec_file.empty() ? TrainingSpec{} : parseTrainingSpec(cep::io::readFile(t.spec_file));
  t.options.spec = t.spec->applyTo(base);
  return runTrain(t.options, std::cout);
}

/// The event filter's options of `evaluate` (VerdictFilterConfig); unset ones keep its defaults.
struct FilterOptions {
  double time_constant_s = -1.0;
  std::string mode;
  bool collisions = false;
  double decision_delay_s = -1.0;
  double impact_window_s = -1.0;

  std::optional<cep::VerdictFilterConfig> config() const {
    if (time_constant_s < 0.0 && !collisions && decision_delay_s < 0.0 && impact_window_s <= 0.0 && mode.empty()) {
      return std::nullopt;
    }
    cep::VerdictFilterConfig filter;
    if (mode == "vote") filter.mode = cep::VerdictFilterMode::kVote;
    if (time_constant_s >= 0.0) filter.time_constant_s = time_constant_s;
    filter.collision_immediate = !collisions;
    if (decision_delay_s >= 0.0) filter.decision_delay_s = decision_delay_s;
    if (impact_window_s > 0.0) filter.impact_window_s = impact_window_s;
    return filter;
  }
};

struct EvaluateCommand {
  CLI::App* cmd = nullptr;
  EvaluateOptions options;
  std::string split = "test", recordings, json, dump, task;
  long long hold = -1;
  FilterOptions filter;
};

void addEvaluateFilter(CLI::App* e, FilterOptions& f) {
  e->add_option("--filter-time-constant", f.time_constant_s,
                "Event filter time constant [s] (0 = each window's own verdict; default: the pipeline's)")
      ->check(CLI::NonNegativeNumber);
  e->add_option("--filter-mode", f.mode,
                "Event filter: evidence (leaky sum of log-probabilities, the default) or vote (the class most windows "
                "named)")
      ->check(CLI::IsMember({"evidence", "vote"}));
  e->add_flag("--filter-collisions", f.collisions,
              "Let the event filter weigh collision verdicts too (default: a collision window stops at once)");
  e->add_option("--impact-window", f.impact_window_s,
                "Event filter: a collision window stops at once only this long after an event starts [s], later "
                "ones go through the evidence (default: always at once)")
      ->check(CLI::PositiveNumber);
  e->add_option("--decision-delay", f.decision_delay_s,
                "Event filter: hold back task/control verdicts this long after an event starts [s]")
      ->check(CLI::NonNegativeNumber);
}

void addEvaluate(CLI::App& app, EvaluateCommand& c) {
  auto* e = c.cmd = app.add_subcommand("evaluate", "Replay held-out recordings through a model (SPEC §7 metrics)");
  e->add_option("version", c.options.version, "Model version (0 = the active model)")->capture_default_str();
  e->add_option("--split", c.split, "Recordings to replay: test, train or all")
      ->check(CLI::IsMember({"test", "train", "all"}))
      ->capture_default_str();
  e->add_option("--recordings", c.recordings,
                "Replay this directory instead of the registry's recordings (manifest.json, else each recording's "
                "`split` metadata, gives the split)")
      ->check(CLI::ExistingDirectory);
  e->add_option("--recording", c.options.names, "Replay exactly this recording (repeatable; any split)");
  e->add_option("--task", c.task, "Replay only the recordings of this task (metadata `task`)");
  e->add_option("--decision-horizon", c.options.decision_horizon_s,
                "The verdict in force this long after an event's onset is read as the decision [s]")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  e->add_option("--json", c.json, "Also write the figures as JSON here");
  e->add_option("--dump", c.dump,
                "Write per-frame CSVs (time, detection, verdicts, probabilities, reaction, truth) per recording into "
                "this directory");
  e->add_option("--hold", c.hold, "Online hold of the detector flags [frames] (default: the model's merge_gap - 1)")
      ->check(CLI::NonNegativeNumber);
  addEvaluateFilter(e, c.filter);
}

int runEvaluateCommand(EvaluateCommand& c, const std::string& registry) {
  EvaluateOptions& o = c.options;
  o.registry = registry;
  o.split = c.split == "all" ? std::nullopt : cep::parseSplit(c.split);
  if (!c.recordings.empty()) o.recordings = c.recordings;
  if (!c.task.empty()) o.task = c.task;
  if (!c.json.empty()) o.json_out = c.json;
  if (!c.dump.empty()) o.dump_dir = c.dump;
  if (c.hold >= 0) o.hold_frames = static_cast<std::size_t>(c.hold);
  o.filter = c.filter.config();
  return runEvaluate(o, std::cout);
}

/// The registry administration commands and their arguments.
struct AdminCommands {
  CLI::App *models = nullptr, *recordings = nullptr, *jobs = nullptr, *audit = nullptr, *show = nullptr,
           *exp = nullptr, *activate = nullptr, *rollback = nullptr;
  std::int64_t version = 0;
  std::string export_out, reason;
  bool force = false;
  std::optional<std::string> report_out;
};

void addAdmin(CLI::App& app, AdminCommands& a) {
  a.models = app.add_subcommand("models", "List the models in the registry");
  a.recordings = app.add_subcommand("recordings", "List the recordings in the registry");
  a.jobs = app.add_subcommand("jobs", "List training jobs");
  a.audit = app.add_subcommand("audit", "Show the audit log of activations and rollbacks");
  a.show = app.add_subcommand("show", "Show a model's parameters and cross-validation results");
  a.show->add_option("version", a.version, "Model version")->required();
  a.exp = app.add_subcommand("export", "Write a model's artifact (and report) to files");
  a.exp->add_option("version", a.version, "Model version (0 = the active model)")->required();
  a.exp->add_option("--out", a.export_out, "Artifact file (.cepmodel)")->required();
  a.exp->add_option("--report", a.report_out, "HTML report file");
  a.activate = app.add_subcommand("activate", "Make a model the active one (audited)");
  a.activate->add_option("version", a.version, "Model version")->required();
  a.activate->add_option("--reason", a.reason, "Recorded in the audit log");
  a.activate->add_flag("--force", a.force, "Also activate a model the quality gate holds (recorded in the audit log)");
  a.rollback = app.add_subcommand("rollback", "Re-activate the model that was active before the current one");
  a.rollback->add_option("--reason", a.reason, "Recorded in the audit log");
}

/// Runs the admin command that was given; nullopt if none was.
std::optional<int> runAdmin(const AdminCommands& a, const std::string& registry) {
  if (*a.models) return runListModels(registry, std::cout);
  if (*a.recordings) return runListRecordings(registry, std::cout);
  if (*a.jobs) return runListJobs(registry, std::cout);
  if (*a.audit) return runAudit(registry, std::cout);
  if (*a.show) return runShowModel(registry, a.version, std::cout);
  if (*a.exp) {
    return runExport(registry, a.version, a.export_out,
                     a.report_out ? std::optional<std::filesystem::path>(*a.report_out) : std::nullopt, std::cout);
  }
  if (*a.activate) {
    return runActivate(registry, a.version, a.reason.empty() ? "cep-trainer activate" : a.reason, a.force, std::cout);
  }
  if (*a.rollback) return runRollback(registry, a.reason.empty() ? "cep-trainer rollback" : a.reason, std::cout);
  return std::nullopt;
}

/// `serve` and its options.
struct ServeCommand {
  CLI::App* cmd = nullptr;
  TrainerServer::Options options;
  std::string token_file;  ///< "" = none, "default" = the embedded default next to the registry
};

void addServe(CLI::App& app, ServeCommand& s) {
  s.cmd = app.add_subcommand("serve", "Run the gRPC Trainer and Registry services");
  s.cmd->add_option("--listen", s.options.listen, "Address to listen on (host:port; port 0 picks one)")
      ->capture_default_str();
  s.cmd->add_option("--min-grouped-recall", s.options.min_grouped_recall,
                    "Quality gate of the models the jobs publish: below this grouped-CV mean recall a model stays "
                    "staged, held [0, 1]")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  s.cmd->add_option("--token-file", s.token_file,
                    "Bearer tokens the admin calls need ('NAME TOKEN' lines, mode 0600); 'default' = cep.token next "
                    "to the registry, created with a random token if missing (default: none, admin calls open)");
  s.cmd->add_option("--tls-cert", s.options.tls.cert, "Serve TLS with this PEM certificate (chain)");
  s.cmd->add_option("--tls-key", s.options.tls.key, "The PEM private key of --tls-cert");
  s.cmd->add_option("--tls-client-ca", s.options.tls.client_ca,
                    "mTLS: require client certificates signed by this PEM CA (their CN names the caller)");
}

/// Resolves --token-file ("default": creates the file if needed and says where it is), then serves.
int runServeCommand(ServeCommand& s, const std::string& registry) {
  s.options.registry = registry;
  if (s.token_file == "default") {
    const std::filesystem::path path = cep::rpc::defaultTokenFile(registry);
    if (cep::rpc::ensureTokenFile(path)) {
      std::cout << "cep-trainer: created the token file " << path.string() << " with the token '"
                << cep::rpc::kDefaultTokenName << "' (clients send 'authorization: Bearer <token>')" << std::endl;
    }
    s.options.auth.token_file = path;
  } else if (!s.token_file.empty()) {
    s.options.auth.token_file = s.token_file;
  }
  return runServe(s.options);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cep-trainer — train contact type classifiers and manage the model registry"};
  app.require_subcommand(1);
  app.fallthrough();  // `cep-trainer serve --registry P` as well as `cep-trainer --registry P serve`
  std::string registry = "var/cep.db";
  app.add_option("--registry", registry, "Registry database (SQLite file)")->capture_default_str();

  ImportOptions import_options;
  auto* import = app.add_subcommand("import", "Import a directory of CSV recordings into the registry");
  import->add_option("--recordings", import_options.recordings, "Directory of .csv recordings (manifest.json gives the split)")
      ->required()
      ->check(CLI::ExistingDirectory);
  import
      ->add_option_function<std::string>(
          "--split", [&import_options](const std::string& v) { import_options.split = cep::parseSplit(v); },
          "Assign this split to every recording (train or test)")
      ->check(CLI::IsMember({"train", "test"}));
  TrainCommand train;
  addTrain(app, train);
  SegmentsOptions segments_options;
  auto* segments = app.add_subcommand("segments", "Export TBM-detected segments for review (thesis' labelling step)");
  segments->add_option("--recordings", segments_options.recordings, "Directory of .csv recordings")
      ->required()
      ->check(CLI::ExistingDirectory);
  segments->add_option("--out", segments_options.out, "Segments CSV to write")->required();
  segments->add_option("--tbm-k", segments_options.tbm_k, "TBM threshold [free-air sigmas]")->capture_default_str();
  segments->add_option("--merge-gap", segments_options.merge_gap, "Bridge gaps shorter than this [samples]")
      ->capture_default_str();
  EvaluateCommand evaluate;
  addEvaluate(app, evaluate);
  AdminCommands admin;
  addAdmin(app, admin);
  ServeCommand serve;
  addServe(app, serve);

  CLI11_PARSE(app, argc, argv);
  // Logs go to stderr; stdout carries results (and `serve`'s "listening on" line).
  spdlog::set_default_logger(spdlog::stderr_color_mt("cep-trainer"));
  try {
    if (*import) {
      import_options.registry = registry;
      return runImport(import_options, std::cout);
    }
    if (*train.cmd) return runTrainCommand(train, registry);
    if (*segments) return runSegments(segments_options, std::cout);
    if (*evaluate.cmd) return runEvaluateCommand(evaluate, registry);
    if (const auto rc = runAdmin(admin, registry)) return *rc;
    if (*serve.cmd) return runServeCommand(serve, registry);
  } catch (const std::exception& e) {
    std::cerr << e.what() << '\n';
    return 2;
  }
  return 0;
}
