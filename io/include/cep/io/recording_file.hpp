#pragma once
/// @file
/// Recording CSV files (SPEC §3): cep::parseRecordingCsv / formatRecordingCsv on a path.

#include <filesystem>

#include "cep/core/recording.hpp"

namespace cep::io {

/// Reads and parses the recording CSV at `path`. All or nothing: either the whole file is valid
/// and is returned, or RecordingError(path, line, reason) is thrown (line 0 when the file cannot
/// be opened or read; the reason then carries the OS error).
Recording readRecordingFile(const std::filesystem::path& path);

/// Writes `r` as CSV to `path` atomically (writeFileAtomically). Throws InvalidArgument, before
/// anything is written, for a recording that would not read back (see writeRecordingCsv), and
/// Error with the OS reason when the file cannot be written or renamed.
void writeRecordingFile(const Recording& r, const std::filesystem::path& path);

}  // namespace cep::io
