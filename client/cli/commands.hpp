#pragma once
/// @file
/// The subcommands of the offline CLI `cep`. Each run function reads its inputs, calls
/// cep::core, writes its outputs and returns the process exit code; errors are thrown as
/// cep::Error and reported by main().

#include <cstddef>
#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "cep/core/recording_kind.hpp"

namespace cep::cli {

struct FeaturesOptions {
  std::filesystem::path recording;
  std::filesystem::path out;
  std::size_t window = 85;
  std::size_t lag = 10;
  double omega_max_hz = 110.0;
};
/// `cep features`: one CSV row `t,<features>` per sample with a full window.
int runFeatures(const FeaturesOptions& o, std::ostream& log);

struct ChangepointsOptions {
  std::filesystem::path series;
  std::size_t count = 0;
  std::size_t min_length = 10;
};
/// `cep changepoints`: prints the changepoint indices, one per line, ascending.
int runChangepoints(const ChangepointsOptions& o, std::ostream& out, std::ostream& log);

struct DetectOptions {
  std::filesystem::path recording;
  std::optional<std::filesystem::path> model;       ///< detector(s) from a model artifact
  std::vector<std::filesystem::path> free_air;      ///< or fit a TBM on these
  std::optional<std::filesystem::path> reference;   ///< DBM reference run
  std::string method = "auto";                      ///< auto|tbm|dbm
  double k = 8.0;
  std::size_t merge_gap = 50;
  std::optional<std::size_t> contacts;              ///< DBM offline labelling with K = 2*contacts changepoints
  std::optional<std::filesystem::path> flags_out;   ///< per-sample flags CSV
  bool terms = false;  ///< DBM: the flags CSV also holds the distance's term per dimension (d_px, ...)
};
/// `cep detect`: contact events of a recording (CSV on stdout: event,begin,end,t_begin,t_end,duration_s).
int runDetect(const DetectOptions& o, std::ostream& out, std::ostream& log);

/// `cep inspect`: what is in a model artifact.
int runInspect(const std::filesystem::path& model, std::ostream& out);

struct DemoOptions {
  std::filesystem::path samples;
  std::filesystem::path out;
};
/// `cep demo`: the end-to-end demonstration on the bundled samples.
int runDemo(const DemoOptions& o, std::ostream& out);

struct SeparabilityCliOptions {
  std::filesystem::path recordings;                 ///< folder of *.csv (io::listDatasetDirectory)
  std::vector<std::string> class_pairs = {"task_contact,control_contact"};  ///< "a,b" per comparison
  std::size_t top = 10;                             ///< rules listed per comparison
  std::size_t merge_gap = 0;                        ///< [samples] bridge same-id event gaps shorter than this
  std::optional<Split> split;                       ///< only recordings of this split (manifest or metadata `split`)
  std::optional<std::filesystem::path> out;         ///< also write the report as markdown here
  /// Also summarise the planned-motion features against each recording's reference run (its
  /// metadata `reference`, a file of the folder)
  bool motion_features = false;
};
/// `cep separability`: best single-threshold rules between two contact classes over the true
/// contact events of a folder of recordings, in-sample and leave-one-recording-out (markdown on
/// `out`, progress on `log`).
int runSeparability(const SeparabilityCliOptions& o, std::ostream& out, std::ostream& log);

struct StatsCliOptions {
  std::filesystem::path recordings;                 ///< folder of *.csv (io::listDatasetDirectory)
  std::optional<Split> split;                       ///< only recordings of this split (manifest or metadata `split`)
  std::size_t merge_gap = 0;                        ///< [samples] bridge same-id event gaps shorter than this
  std::optional<std::filesystem::path> out;         ///< also write the tables as markdown here
};
/// `cep stats`: free-air residual levels and contact-event force statistics per class
/// (markdown tables on `out`, progress on `log`).
int runStats(const StatsCliOptions& o, std::ostream& out, std::ostream& log);

}  // namespace cep::cli
