// cep — the offline CLI for people who work with recordings.
#include <CLI/CLI.hpp>

#include <exception>
#include <functional>
#include <iostream>

#include "cep/core/error.hpp"
#include "commands.hpp"
#include "operator.hpp"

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

// The operator's commands over gRPC: models list|activate|rollback, sessions, resume.
struct OperatorArgs {
  std::int64_t version = 0;
  std::string reason = "cep CLI";
  std::string robot;
  bool force = false;
};

void addOperatorCommands(CLI::App& app, OperatorOptions& o, OperatorArgs& a, std::vector<Command>& commands) {
  auto& version = a.version;
  auto& reason = a.reason;
  auto& robot = a.robot;
  auto& force = a.force;
  const auto common = [&o](CLI::App* c) {
    c->add_option("--server", o.server, "cep-server's gRPC address")->capture_default_str();
    c->add_option("--token-file", o.token_file, "Token file: 'default' = var/cep.token if it exists, 'none', or a path")
        ->capture_default_str();
    c->add_option("--token-name", o.token_name, "Which token of the file ('' = the first)");
    c->add_option("--tls-ca", o.tls_ca, "CA certificate (PEM) of a TLS server");
    c->add_option("--timeout", o.timeout_s, "Deadline of the call [s]")->capture_default_str()->check(CLI::PositiveNumber);
  };
  auto* models = app.add_subcommand("models", "The registry's models (over gRPC)");
  models->require_subcommand(1);
  auto* list = models->add_subcommand("list", "List the models");
  common(list);
  commands.push_back({list, [&o] { return runModelsList(o, std::cout); }});
  auto* activate = models->add_subcommand("activate", "Activate a model (needs the operator token)");
  common(activate);
  activate->add_option("version", version, "Model version")->required()->check(CLI::PositiveNumber);
  activate->add_option("--reason", reason, "Why, for the audit log")->capture_default_str();
  activate->add_flag("--force", force, "Activate a model the quality gate holds");
  commands.push_back({activate, [&o, &a] { return runModelsActivate(o, a.version, a.reason, a.force, std::cout); }});
  auto* rollback = models->add_subcommand("rollback", "Re-activate the model active before (needs the operator token)");
  common(rollback);
  rollback->add_option("--reason", reason, "Why, for the audit log")->capture_default_str();
  commands.push_back({rollback, [&o, &a] { return runModelsRollback(o, a.reason, std::cout); }});
  auto* sessions = app.add_subcommand("sessions", "The live robot sessions of cep-server");
  common(sessions);
  commands.push_back({sessions, [&o] { return runSessions(o, std::cout); }});
  auto* resume = app.add_subcommand("resume", "An operator's resume of a stopped robot (needs the operator token)");
  common(resume);
  resume->add_option("robot", robot, "The robot's id")->required();
  resume->add_option("--reason", reason, "Why, for the server's log")->capture_default_str();
  commands.push_back({resume, [&o, &a] { return runResume(o, a.robot, a.reason, std::cout); }});
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cep — Contact Event Pipeline: offline tools for recordings and models, and the operator's commands"};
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
  OperatorOptions operator_options;
  OperatorArgs operator_args;
  addOperatorCommands(app, operator_options, operator_args, commands);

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
