#pragma once
/// @file
/// The twin's datasets: the thesis' paper collection (SPEC §8) and the unseen
/// painting experiment, generated deterministically from a seed, run in parallel and written as
/// recording CSVs plus a manifest.json with the train/test split.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <ostream>
#include <string>
#include <vector>

#include "cep/core/recording_kind.hpp"
#include "cep/sim/scenario.hpp"

namespace cep::sim {

/// Which dataset to generate.
enum class DatasetKind : std::uint8_t {
  kPaper,     ///< the thesis collection: free-air motions, collisions, control, task and mixed contacts
  kPainting,  ///< the unseen painting task: 20 task, 20 control, 20 collision trials and the reference
};

/// Generation options.
struct DatasetOptions {
  std::uint64_t seed = 2026;    ///< seeds every randomised choice and every recording's seed
  unsigned threads = 0;         ///< worker threads of buildDataset; 0 = std::thread::hardware_concurrency
  double duration_scale = 1.0;  ///< in (0, 1]: < 1 truncates every recording (for tests)
  std::size_t limit = 0;  ///< 0 = all; else only the first `limit` recordings of each group (plus their references)
};

/// One recording of a dataset as the manifest lists it.
struct DatasetEntry {
  std::string file;       ///< CSV file name relative to the dataset directory
  RecordingKind kind = RecordingKind::kFreeAir;  ///< metadata `kind` of the recording
  std::string task;       ///< the task (motion) the recording performs
  Split split = Split::kUnassigned;  ///< kTrain or kTest
  std::string reference;  ///< name of its reference recording ("" for free-air runs and references)
  std::size_t contacts;   ///< intended number of contact events
  std::uint64_t seed;     ///< the scenario's seed
  std::string role;       ///< kReferenceRole for a run other recordings name as their reference, else ""
};

/// What buildDataset wrote.
struct DatasetManifest {
  std::string name;                      ///< "paper" or "painting"
  std::vector<DatasetEntry> recordings;  ///< in generation order
};

/// A planned recording: its scenario, split, group and intended number of contact events.
/// A run that other recordings name as their reference has scenario.role = kReferenceRole.
struct DatasetRecording {
  Scenario scenario;     ///< validated scenario (validateScenario passes)
  std::string group;     ///< motion type used for the split, e.g. "collision", "task_contact/press"
  Split split = Split::kUnassigned;  ///< kTrain or kTest (half/half within every group)
  std::size_t contacts = 0;  ///< intended contact events (planned contact episodes, merged when they overlap)
};

/// Name of a dataset kind: "paper" or "painting".
std::string datasetName(DatasetKind kind);

/// The planned recordings of a dataset, generated deterministically from options.seed
/// (randomised per recording: interaction timing, body, point, direction, rise, peak, dummy part
/// and pose, impact speed, press points and depths, boxes). Honours duration_scale and limit.
/// Throws cep::InvalidArgument for a duration_scale outside (0, 1] and if a generated scenario
/// fails validateScenario (a bug). Thread-safe.
std::vector<DatasetRecording> datasetPlan(DatasetKind kind, const DatasetOptions& options);

/// The scenarios of datasetPlan, in the same order. Throws as datasetPlan. Thread-safe.
std::vector<Scenario> datasetScenarios(DatasetKind kind, const DatasetOptions& options);

/// Runs every planned scenario open loop, in parallel across recordings on options.threads
/// threads (MuJoCo model compilation is serialised by a mutex), writes <out>/<name>.csv for each
/// (atomically) and <out>/manifest.json (name, seed, counts per kind and split, recordings).
/// Prints one line per finished recording to `progress` (i/N name, events, wall time). Returns
/// the manifest. Throws cep::Error on failure (no half-written CSV is left). Not reentrant on the
/// same `out` directory.
DatasetManifest buildDataset(DatasetKind kind, const std::filesystem::path& out, const DatasetOptions& options,
                             std::ostream& progress);

}  // namespace cep::sim
