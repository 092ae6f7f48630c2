#pragma once
/// @file
/// A directory of recordings as `cep-sim dataset` writes it (and as people collect them): every
/// `*.csv` file is a recording; an optional `manifest.json` assigns splits. The one reader of
/// such directories for every command that takes `--recordings DIR`.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "cep/core/recording.hpp"
#include "cep/core/recording_kind.hpp"

namespace cep::io {

/// One recording file of a directory.
struct DirectoryEntry {
  std::filesystem::path path;           ///< the file
  std::string file;                     ///< its file name ("collision_01.csv")
  std::string name;                     ///< its stem, the recording's name ("collision_01")
  std::optional<Split> manifest_split;  ///< the split manifest.json gives this file, if it names it
};

/// The recordings of a directory.
struct DatasetDirectory {
  std::filesystem::path dir;
  bool has_manifest = false;            ///< dir/manifest.json exists (and was read)
  std::vector<DirectoryEntry> recordings;  ///< every *.csv, in file-name order
};

/// Lists every `*.csv` in `dir`, in file-name order, each with the split that `dir/manifest.json`
/// gives it. The manifest is an object with a "recordings" array (cep-sim dataset) or an array;
/// an entry is an object with a string "file" (and optionally a "split": train, test or "") or
/// a plain file name. Files the manifest does not name are listed too (without a manifest
/// split). Throws Error naming the problem when `dir` is not a directory, holds no `*.csv`, or
/// the manifest is not such JSON, names a missing file, or gives an unknown split.
DatasetDirectory listDatasetDirectory(const std::filesystem::path& dir);

/// The split of a listed recording: the manifest's, else the recording's metadata `split`.
Split splitOf(const DirectoryEntry& entry, const Recording& recording);

}  // namespace cep::io
