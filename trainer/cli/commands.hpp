#pragma once
// The subcommands of `cep-trainer` (batch training and registry administration).

#include <cstdint>
#include <filesystem>
#include <optional>
#include <ostream>
#include <string>

#include <vector>

#include "cep/analysis/evaluation.hpp"
#include "cep/core/contact_event_pipeline.hpp"
#include "cep/core/recording_kind.hpp"
#include "cep/registry/registry.hpp"
#include "cep/trainer/training_job.hpp"

namespace cep::trainer::cli {

/// `v` as a percentage with `digits` decimals ("97.40 %").
std::string percent(double v, int digits = 2);

/// Opens a registry that must already exist (commands that only read or administer it should
/// not create an empty database at a mistyped path). Throws Error naming the path.
registry::Registry openExistingRegistry(const std::filesystem::path& path);

/// `import`: store a directory of CSV recordings (split from manifest.json when present).
struct ImportOptions {
  std::filesystem::path recordings;
  std::filesystem::path registry = "var/cep.db";
  /// This split for all; nullopt = the manifest's, else the recording's `split` metadata, else none.
  std::optional<Split> split;
};
int runImport(const ImportOptions& o, std::ostream& out);

/// `train`: import (optional), run a training job in this process, print the summary.
struct TrainOptions {
  std::optional<std::filesystem::path> recordings;
  std::filesystem::path registry = "var/cep.db";
  std::optional<std::filesystem::path> segments;   ///< reviewed segments CSV (TBM review step)
  TrainingSpec spec;
  RunOptions run;                                  ///< the quality floor of the published model
  bool activate = false;                           ///< activate the new model (not a held one)
  bool quiet = false;
};
int runTrain(const TrainOptions& o, std::ostream& out);

/// `segments`: the TBM review step's export (detected segments to correct by hand).
struct SegmentsOptions {
  std::filesystem::path recordings;
  std::filesystem::path out;
  double tbm_k = 8.0;
  std::size_t merge_gap = 50;
};
int runSegments(const SegmentsOptions& o, std::ostream& out);

/// `evaluate`: replay held-out recordings through a registry model (SPEC §7 metrics).
struct EvaluateOptions {
  std::filesystem::path registry = "var/cep.db";
  std::int64_t version = 0;                        ///< 0 = the active model
  /// Recordings of this split (kTrain also takes those of no split, as training does); nullopt = all.
  std::optional<Split> split = Split::kTest;
  std::optional<std::filesystem::path> recordings; ///< a directory instead of the registry's recordings
  std::vector<std::string> names;                  ///< exactly these recordings (any split), if given
  std::optional<std::string> task;                 ///< only recordings of this task (metadata `task`)
  /// [s] after onset: the verdict in force then is scored against the single-threshold rules.
  double decision_horizon_s = analysis::kDefaultDecisionHorizonS;
  std::optional<std::filesystem::path> json_out;   ///< write the figures as JSON here
  /// Write one CSV per replayed recording here: t, detected, verdict, frame_verdict, the four
  /// class probabilities, reaction, label, event.
  std::optional<std::filesystem::path> dump_dir;
  /// Online hold of the detector flags [frames]; nullopt = the model's merge_gap − 1.
  std::optional<std::size_t> hold_frames;
  std::optional<VerdictFilterConfig> filter;
};
int runEvaluate(const EvaluateOptions& o, std::ostream& out);

/// Registry administration.
int runListModels(const std::filesystem::path& registry, std::ostream& out);
int runListRecordings(const std::filesystem::path& registry, std::ostream& out);
int runListJobs(const std::filesystem::path& registry, std::ostream& out);
int runShowModel(const std::filesystem::path& registry, std::int64_t version, std::ostream& out);
int runExport(const std::filesystem::path& registry, std::int64_t version, const std::filesystem::path& artifact,
              const std::optional<std::filesystem::path>& report, std::ostream& out);
/// Activates `version`; `force` also activates a model held by the quality gate (audited).
int runActivate(const std::filesystem::path& registry, std::int64_t version, const std::string& reason, bool force,
                std::ostream& out);
int runRollback(const std::filesystem::path& registry, const std::string& reason, std::ostream& out);
int runAudit(const std::filesystem::path& registry, std::ostream& out);

}  // namespace cep::trainer::cli
