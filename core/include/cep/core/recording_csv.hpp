#pragma once
/// @file
/// Strict reader and writer of the recording CSV format (SPEC §3).
///
/// Layout of a file:
///   optional metadata lines `# key: value` (keys unique; blank lines among them are skipped),
///   one header row naming the columns, then one row per sample (no blank lines, no `#` lines).
/// Columns are mapped by name, may be any subset (besides the mandatory `t`) and in any order:
///   t, px py pz, qw qx qy qz, tau1..tau7, fx fy fz mx my mz, q1..q7, label, event, contact_force.
/// The position (px py pz) and orientation (qw qx qy qz) groups are all-or-none.
/// The recording's channel set is the set of signal columns present; absent channels hold 0
/// (the orientation defaults to the identity quaternion). Ground truth:
///   `label`  class name of SPEC §1 (none, task_contact, control_contact, collision) or empty = unlabelled;
///   `event`  non-negative integer contact event id, 0 = none;
///   `contact_force` true contact force magnitude [N], >= 0.
/// Cells are trimmed of spaces and tabs; CRLF line ends and a UTF-8 byte-order mark are accepted.
/// Every function here is reentrant (no shared state); concurrent calls on different streams are safe.
/// Files are read and written (atomically) at the edges, by cep::io (io/include/cep/io/recording_file.hpp).

#include <iosfwd>
#include <string>
#include <string_view>

#include "cep/core/recording.hpp"

namespace cep {

/// Parses a recording CSV from `in`; `source_name` names it in error messages. Throws
/// RecordingError(source_name, line, reason) for: empty input, missing header, missing `t`,
/// unknown or duplicate column, ragged row, empty or non-numeric cell, NaN/Inf, non-increasing
/// time, partial p or o group, non-unit quaternion (|1 - norm| > 1e-3), unknown label, invalid
/// event id, negative contact_force, malformed or duplicate metadata, non-positive metadata
/// sample_rate_hz, blank line after the header (a single newline at the end is fine), no data rows.
Recording parseRecordingCsv(std::istream& in, const std::string& source_name);
/// As above, from the whole text of a recording (a file's or a registry blob's bytes).
Recording parseRecordingCsv(std::string_view text, const std::string& source_name);

/// Writes `r` as CSV: metadata lines, header (t, r.channels.columnNames(), then label, event,
/// contact_force for the non-empty ground-truth vectors), one row per frame. Numbers are written
/// in the shortest form that reads back to the identical double, so write→read is exact.
/// Throws InvalidArgument (before writing anything) if `r` would not read back: ground-truth
/// sizes not 0 or frames.size(), no frames, non-finite or non-unit present channels, time not
/// strictly increasing, negative event id, negative or non-finite contact_force, a metadata key
/// that is empty, duplicated or contains ':', ',' or whitespace, a value with a line break or
/// surrounding whitespace, a non-positive sample_rate_hz. Throws Error if the stream fails.
void writeRecordingCsv(const Recording& r, std::ostream& out);
/// The bytes writeRecordingCsv() writes, as a string (throws as it does).
std::string formatRecordingCsv(const Recording& r);

}  // namespace cep
