#include "cep/io/recording_file.hpp"

#include <string>

#include "cep/core/error.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/io/atomic_file.hpp"

namespace cep::io {

Recording readRecordingFile(const std::filesystem::path& path) {
  std::string text;
  try {
    text = readFile(path);
  } catch (const FileReadError& e) {
    throw RecordingError(path.string(), 0, "cannot open file: " + e.reason());
  }
  return parseRecordingCsv(std::string_view(text), path.string());
}

void writeRecordingFile(const Recording& r, const std::filesystem::path& path) {
  writeFileAtomically(path, formatRecordingCsv(r), "writeRecordingFile");
}

}  // namespace cep::io
