#include "cep/io/dataset_directory.hpp"

#include <algorithm>
#include <map>
#include <nlohmann/json.hpp>

#include "cep/core/error.hpp"
#include "cep/core/json_unique.hpp"
#include "cep/core/name_rule.hpp"
#include "cep/io/atomic_file.hpp"

namespace cep::io {
namespace {

using nlohmann::json;

/// file name -> split (nullopt: named without a split) from the manifest at `path`.
std::map<std::string, std::optional<Split>> readManifest(const std::filesystem::path& path) {
  const std::string where = path.string();
  json j;
  try {
    j = parseJsonUniqueKeys(readFile(path));
  } catch (const JsonDuplicateKey& e) {
    std::string at;
    for (const JsonStep& s : e.path()) at += s.in_array ? "[" + std::to_string(s.index) + "]" : "." + quoteExcerpt(s.key);
    throw Error(where + ": duplicate key " + at);
  } catch (const json::exception& e) {
    throw Error(where + ": not valid JSON: " + quoteExcerpt(e.what(), 200));
  }
  const json* list = nullptr;
  if (j.is_array()) list = &j;
  else if (j.is_object() && j.contains("recordings") && j["recordings"].is_array()) list = &j["recordings"];
  else throw Error(where + ": expected an array of recordings or an object with a \"recordings\" array");
  std::map<std::string, std::optional<Split>> out;
  for (std::size_t i = 0; i < list->size(); ++i) {
    const json& e = (*list)[i];
    const std::string at = where + ": recordings[" + std::to_string(i) + "]";
    std::string file;
    std::optional<Split> split;
    if (e.is_string()) {
      file = e.get<std::string>();
    } else if (e.is_object() && e.contains("file") && e["file"].is_string()) {
      file = e["file"].get<std::string>();
      if (e.contains("split")) {
        const auto s = e["split"].is_string() ? parseSplit(e["split"].get<std::string>()) : std::nullopt;
        if (!s) throw Error(at + ": split " + quoteExcerpt(e["split"].dump()) + " is not \"train\", \"test\" or \"\"");
        split = *s;
      }
    } else {
      throw Error(at + " has no string \"file\"");
    }
    if (!std::filesystem::is_regular_file(path.parent_path() / file)) {
      throw Error(at + ": " + (path.parent_path() / file).string() + " does not exist");
    }
    out[file] = split;
  }
  return out;
}

}  // namespace

DatasetDirectory listDatasetDirectory(const std::filesystem::path& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) throw Error(dir.string() + " is not a directory");
  DatasetDirectory out;
  out.dir = dir;
  const std::filesystem::path manifest = dir / "manifest.json";
  std::map<std::string, std::optional<Split>> splits;
  if (std::filesystem::exists(manifest)) {
    splits = readManifest(manifest);
    out.has_manifest = true;
  }
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (!e.is_regular_file() || e.path().extension() != ".csv") continue;
    DirectoryEntry entry{e.path(), e.path().filename().string(), e.path().stem().string(), std::nullopt};
    if (const auto it = splits.find(entry.file); it != splits.end()) entry.manifest_split = it->second;
    out.recordings.push_back(std::move(entry));
  }
  std::sort(out.recordings.begin(), out.recordings.end(),
            [](const DirectoryEntry& a, const DirectoryEntry& b) { return a.file < b.file; });
  if (out.recordings.empty()) throw Error("no .csv recordings in " + dir.string());
  return out;
}

Split splitOf(const DirectoryEntry& entry, const Recording& recording) {
  return entry.manifest_split ? *entry.manifest_split : recording.split();
}

}  // namespace cep::io
