#include "cep/core/recording_csv.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <istream>
#include <limits>
#include <optional>
#include <ostream>
#include <string_view>
#include <utility>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/name_rule.hpp"
#include "cep/core/number_format.hpp"

namespace cep {
namespace {

// Column ids: index into kColumnNames. Signal columns come first in the canonical order of
// ChannelSet::columnNames(), so ids kColP.. map onto Frame fields by arithmetic.
constexpr std::size_t kColT = 0;
constexpr std::size_t kColP = 1;
constexpr std::size_t kColO = kColP + 3;
constexpr std::size_t kColTau = kColO + 4;
constexpr std::size_t kColW = kColTau + kJointCount;
constexpr std::size_t kColQ = kColW + kWrenchDim;
constexpr std::size_t kColLabel = kColQ + kJointCount;
constexpr std::size_t kColEvent = kColLabel + 1;
constexpr std::size_t kColForce = kColEvent + 1;
constexpr std::size_t kColumnCount = kColForce + 1;

constexpr std::array<std::string_view, kColumnCount> kColumnNames = {
    "t",    "px",   "py",   "pz",   "qw",   "qx", "qy", "qz", "tau1", "tau2", "tau3",
    "tau4", "tau5", "tau6", "tau7", "fx",   "fy", "fz", "mx", "my",   "mz",   "q1",
    "q2",   "q3",   "q4",   "q5",   "q6",   "q7", "label", "event", "contact_force"};

constexpr double kQuaternionNormTolerance = 1e-3;

std::optional<std::size_t> columnId(std::string_view name) {
  for (std::size_t i = 0; i < kColumnCount; ++i) {
    if (kColumnNames[i] == name) return i;
  }
  return std::nullopt;
}

std::string validColumnList() {
  std::string out;
  for (std::size_t i = 0; i < kColumnCount; ++i) {
    if (i) out += ", ";
    out += kColumnNames[i];
  }
  return out;
}

std::string validLabelList() {
  std::string out;
  for (ContactClass c : kAllContactClasses) {
    out += toString(c);
    out += ", ";
  }
  return out + "or empty for unlabelled";
}

/// Frame field of a signal column (kColT..kColQ + 6); FrameT is Frame or const Frame.
template <typename FrameT>
auto& frameField(FrameT& f, std::size_t col) {
  if (col == kColT) return f.t;
  if (col < kColO) return f.p[col - kColP];
  if (col < kColTau) return f.o[col - kColO];
  if (col < kColW) return f.tau_ext[col - kColTau];
  if (col < kColQ) return f.w[col - kColW];
  return f.q[col - kColQ];
}

bool isBlank(char c) { return c == ' ' || c == '\t'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && isBlank(s.front())) s.remove_prefix(1);
  while (!s.empty() && isBlank(s.back())) s.remove_suffix(1);
  return s;
}

enum class NumberStatus { kOk, kEmpty, kNotANumber, kOutOfRange, kNaN, kInfinite };

/// Parses a whole (already trimmed) cell as a finite double. A leading '+' is accepted.
NumberStatus parseNumber(std::string_view cell, double& out) {
  if (cell.empty()) return NumberStatus::kEmpty;
  const char* begin = cell.data();
  const char* end = cell.data() + cell.size();
  if (*begin == '+') {
    ++begin;
    if (begin == end || *begin == '+' || *begin == '-') return NumberStatus::kNotANumber;
  }
  auto [ptr, ec] = std::from_chars(begin, end, out, std::chars_format::general);
  if (ec == std::errc::result_out_of_range && ptr == end) return NumberStatus::kOutOfRange;
  if (ec != std::errc() || ptr != end) return NumberStatus::kNotANumber;
  if (std::isnan(out)) return NumberStatus::kNaN;
  if (std::isinf(out)) return NumberStatus::kInfinite;
  return NumberStatus::kOk;
}

/// What is wrong with the value of a metadata key whose values SPEC §3 fixes (kind, split), or "".
std::string metadataValueProblem(std::string_view key, std::string_view value) {
  if (key == "kind" && !parseRecordingKind(value)) {
    return "metadata kind '" + quoteExcerpt(value) +
           "' is not one of free_air, task_contact, control_contact, collision, mixed";
  }
  if (key == "split" && !parseSplit(value)) return "metadata split '" + quoteExcerpt(value) + "' is not train or test";
  return "";
}

class CsvParser {
 public:
  CsvParser(std::string_view text, const std::string& source) : text_(text), source_(source) {}

  Recording parse() {
    if (text_.substr(0, 3) == "\xEF\xBB\xBF") pos_ = 3;  // UTF-8 byte-order mark (spreadsheet exports)
    if (pos_ == text_.size()) fail(0, "file is empty");
    Recording rec;
    std::string_view line;
    if (!readMetadataAndHeaderLine(rec, line)) {
      fail(0, "missing header row: the file has no line naming the columns (only metadata or blank lines)");
    }
    parseHeader(line, rec);
    const std::size_t header_line = line_no_;
    reserveRows(rec);
    while (nextLine(line)) parseRow(line, rec);
    if (rec.frames.empty()) fail(header_line, "no data rows after the header");
    return rec;
  }

 private:
  [[noreturn]] void fail(std::size_t line, const std::string& reason) const {
    throw RecordingError(source_, line, reason);
  }
  [[noreturn]] void fail(const std::string& reason) const { fail(line_no_, reason); }

  /// Next physical line without its line end; false at the end of the text. A final newline
  /// does not open another (empty) line.
  bool nextLine(std::string_view& line) {
    if (pos_ >= text_.size()) return false;
    const std::size_t nl = text_.find('\n', pos_);
    const std::size_t stop = nl == std::string_view::npos ? text_.size() : nl;
    line = text_.substr(pos_, stop - pos_);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos_ = nl == std::string_view::npos ? text_.size() : nl + 1;
    ++line_no_;
    return true;
  }

  /// Consumes metadata and blank lines; leaves the first other line (the header) in `line`.
  bool readMetadataAndHeaderLine(Recording& rec, std::string_view& line) {
    std::vector<std::size_t> meta_lines;
    while (nextLine(line)) {
      const std::string_view trimmed = trim(line);
      if (trimmed.empty()) continue;
      if (trimmed.front() != '#') return true;
      parseMetadata(trimmed.substr(1), rec, meta_lines);
    }
    return false;
  }

  void parseMetadata(std::string_view body, Recording& rec, std::vector<std::size_t>& meta_lines) {
    const std::size_t colon = body.find(':');
    if (colon == std::string_view::npos) {
      fail("malformed metadata line '#" + quoteExcerpt(body) +
           "': a '#' line before the header must read '# key: value'");
    }
    const std::string_view key = trim(body.substr(0, colon));
    const std::string_view value = trim(body.substr(colon + 1));
    if (key.empty()) fail("malformed metadata line: empty key (expected '# key: value')");
    if (std::any_of(key.begin(), key.end(), [](char c) { return isBlank(c) || c == ','; })) {
      fail("malformed metadata line: key '" + quoteExcerpt(key) + "' contains a space, tab or comma");
    }
    for (std::size_t i = 0; i < rec.metadata.size(); ++i) {
      if (rec.metadata[i].first == key) {
        fail("duplicate metadata key '" + quoteExcerpt(key) + "' (first given on line " +
             std::to_string(meta_lines[i]) + ")");
      }
    }
    if (key == "sample_rate_hz") {
      double hz = 0.0;
      if (parseNumber(value, hz) != NumberStatus::kOk || !(hz > 0.0)) {
        fail("metadata sample_rate_hz '" + quoteExcerpt(value) + "' is not a positive number");
      }
    }
    if (const std::string problem = metadataValueProblem(key, value); !problem.empty()) fail(problem);
    rec.metadata.emplace_back(std::string(key), std::string(value));
    meta_lines.push_back(line_no_);
  }

  void parseHeader(std::string_view line, Recording& rec) {
    std::array<std::size_t, kColumnCount> position_of{};  // 1-based position in the header, 0 = absent
    std::size_t position = 0;
    std::size_t start = 0;
    std::vector<std::string_view> names;
    while (true) {
      const std::size_t comma = line.find(',', start);
      names.push_back(trim(line.substr(start, comma == std::string_view::npos ? line.npos : comma - start)));
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    const bool looks_like_data = std::all_of(names.begin(), names.end(), [](std::string_view n) {
      double v = 0.0;
      const NumberStatus s = parseNumber(n, v);
      return s != NumberStatus::kEmpty && s != NumberStatus::kNotANumber;
    });
    if (looks_like_data) {
      fail("missing header row: the first row holds numbers; it must name the columns (t, px, ...)");
    }
    for (std::string_view name : names) {
      ++position;
      if (name.empty()) fail("empty column name in the header (column " + std::to_string(position) + ")");
      const auto id = columnId(name);
      if (!id) {
        fail("unknown column '" + quoteExcerpt(name) + "' in the header (column " + std::to_string(position) +
             "); valid columns: " + validColumnList());
      }
      if (position_of[*id] != 0) {
        fail("duplicate column '" + quoteExcerpt(name) + "' in the header (columns " +
             std::to_string(position_of[*id]) + " and " + std::to_string(position) + ")");
      }
      position_of[*id] = position;
      columns_.push_back(*id);
    }
    if (position_of[kColT] == 0) fail("missing time column 't' in the header");
    requireWholeGroup(position_of, kColP, 3, "position");
    requireWholeGroup(position_of, kColO, 4, "orientation");

    ChannelSet& ch = rec.channels;
    ch.position = position_of[kColP] != 0;
    ch.orientation = position_of[kColO] != 0;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      ch.tau[j] = position_of[kColTau + j] != 0;
      ch.joint[j] = position_of[kColQ + j] != 0;
    }
    for (std::size_t d = 0; d < kWrenchDim; ++d) ch.wrench[d] = position_of[kColW + d] != 0;
    has_label_ = position_of[kColLabel] != 0;
    has_event_ = position_of[kColEvent] != 0;
    has_force_ = position_of[kColForce] != 0;
  }

  void requireWholeGroup(const std::array<std::size_t, kColumnCount>& position_of, std::size_t first,
                         std::size_t count, const char* group) const {
    std::string present;
    std::string absent;
    std::string all;
    for (std::size_t i = first; i < first + count; ++i) {
      std::string& list = position_of[i] != 0 ? present : absent;
      if (!list.empty()) list += ", ";
      list += kColumnNames[i];
      if (!all.empty()) all += " ";
      all += kColumnNames[i];
    }
    if (!present.empty() && !absent.empty()) {
      fail("partial " + std::string(group) + " group: has " + present + " but lacks " + absent + " (" + all +
           " must be all present or all absent)");
    }
  }

  void reserveRows(Recording& rec) const {
    const auto rows = static_cast<std::size_t>(std::count(text_.begin() + static_cast<std::ptrdiff_t>(pos_),
                                                          text_.end(), '\n')) + 1;
    rec.frames.reserve(rows);
    if (has_label_) rec.labels.reserve(rows);
    if (has_event_) rec.events.reserve(rows);
    if (has_force_) rec.contact_force.reserve(rows);
  }

  [[noreturn]] void failNumber(NumberStatus status, std::size_t col, std::string_view cell) const {
    const std::string name(kColumnNames[col]);
    switch (status) {
      case NumberStatus::kEmpty: fail("empty cell in column '" + name + "'");
      case NumberStatus::kNaN: fail("column '" + name + "' is NaN ('" + quoteExcerpt(cell) + "')");
      case NumberStatus::kInfinite: fail("column '" + name + "' is infinite ('" + quoteExcerpt(cell) + "')");
      case NumberStatus::kOutOfRange:
        fail("column '" + name + "': '" + quoteExcerpt(cell) + "' is out of the range of a double");
      case NumberStatus::kNotANumber:
      case NumberStatus::kOk: break;
    }
    fail("column '" + name + "': '" + quoteExcerpt(cell) + "' is not a number");
  }

  double numberCell(std::size_t col, std::string_view cell) const {
    double v = 0.0;
    const NumberStatus status = parseNumber(cell, v);
    if (status != NumberStatus::kOk) failNumber(status, col, cell);
    return v;
  }

  void parseRow(std::string_view line, Recording& rec) {
    const std::string_view trimmed = trim(line);
    if (trimmed.empty()) {
      fail("blank line after the header (rows must follow each other; only a single newline may end the file)");
    }
    if (trimmed.front() == '#') fail("'#' line after the header (metadata lines must precede the header)");

    // Count first, so that a shifted row is reported as ragged rather than by its first odd cell.
    const auto cells = 1 + static_cast<std::size_t>(std::count(line.begin(), line.end(), ','));
    if (cells != columns_.size()) {
      fail("ragged row: expected " + std::to_string(columns_.size()) + " cells (as in the header), found " +
           std::to_string(cells));
    }
    Frame f;
    std::optional<ContactClass> label;
    int event = 0;
    double force = 0.0;
    std::size_t start = 0;
    for (std::size_t k = 0; k < cells; ++k) {
      const std::size_t comma = line.find(',', start);
      const std::string_view cell =
          trim(line.substr(start, comma == std::string_view::npos ? line.npos : comma - start));
      const std::size_t col = columns_[k];
      if (col < kColLabel) {
        frameField(f, col) = numberCell(col, cell);
      } else if (col == kColLabel) {
        if (!cell.empty()) {
          label = parseContactClass(cell);
          if (!label) {
            fail("unknown label '" + quoteExcerpt(cell) + "' in column 'label'; valid labels: " + validLabelList());
          }
        }
      } else if (col == kColEvent) {
        event = eventCell(cell);
      } else {
        force = numberCell(col, cell);
        if (force < 0.0) fail("column 'contact_force': " + quoteExcerpt(cell) + " N is negative (must be >= 0)");
      }
      if (comma != std::string_view::npos) start = comma + 1;
    }
    if (!rec.frames.empty() && !(f.t > rec.frames.back().t)) {
      fail("time does not increase: t = " + toShortest(f.t) + " s follows t = " + toShortest(rec.frames.back().t) +
           " s on line " + std::to_string(prev_row_line_));
    }
    if (rec.channels.orientation) {
      const double norm = std::sqrt(f.o[0] * f.o[0] + f.o[1] * f.o[1] + f.o[2] * f.o[2] + f.o[3] * f.o[3]);
      if (!(std::abs(norm - 1.0) <= kQuaternionNormTolerance)) {
        fail("orientation quaternion (qw qx qy qz) is not unit norm: norm " + toShortest(norm) +
             ", expected 1 within 1e-3");
      }
    }
    rec.frames.push_back(f);
    if (has_label_) rec.labels.push_back(label);
    if (has_event_) rec.events.push_back(event);
    if (has_force_) rec.contact_force.push_back(force);
    prev_row_line_ = line_no_;
  }

  int eventCell(std::string_view cell) const {
    if (cell.empty()) fail("empty cell in column 'event'");
    const char* begin = cell.data();
    const char* end = cell.data() + cell.size();
    if (*begin == '+' && begin + 1 != end && begin[1] != '-' && begin[1] != '+') ++begin;
    long long id = 0;
    auto [ptr, ec] = std::from_chars(begin, end, id);
    if (ec == std::errc() && ptr == end && id < 0) {
      fail("column 'event': event id " + quoteExcerpt(cell) + " is negative (must be a non-negative integer)");
    }
    if (ec != std::errc() || ptr != end || id > std::numeric_limits<int>::max()) {
      fail("column 'event': '" + quoteExcerpt(cell) + "' is not a non-negative integer event id");
    }
    return static_cast<int>(id);
  }

  std::string_view text_;
  const std::string& source_;
  std::size_t pos_ = 0;
  std::size_t line_no_ = 0;
  std::size_t prev_row_line_ = 0;
  std::vector<std::size_t> columns_;  // column id of each header position
  bool has_label_ = false;
  bool has_event_ = false;
  bool has_force_ = false;
};

// ---- writer ----

void validateForWrite(const Recording& r) {
  const std::size_t n = r.frames.size();
  const auto checkSize = [n](std::size_t size, const char* what) {
    if (size != 0 && size != n) {
      throw InvalidArgument("writeRecordingCsv: " + std::string(what) + " has " + std::to_string(size) +
                            " entries, expected 0 or " + std::to_string(n) + " (one per frame)");
    }
  };
  checkSize(r.labels.size(), "labels");
  checkSize(r.events.size(), "events");
  checkSize(r.contact_force.size(), "contact_force");
  if (n == 0) throw InvalidArgument("writeRecordingCsv: the recording has no frames (a CSV needs data rows)");

  for (std::size_t i = 0; i < r.metadata.size(); ++i) {
    const auto& [key, value] = r.metadata[i];
    if (key.empty() || std::any_of(key.begin(), key.end(), [](char c) {
          return c == ':' || c == ',' || c == '\n' || c == '\r' || isBlank(c);
        })) {
      throw InvalidArgument("writeRecordingCsv: metadata key '" + quoteExcerpt(key) +
                            "' is empty or contains ':', ',', a line break or whitespace");
    }
    if (value.find_first_of("\r\n") != std::string::npos || trim(value).size() != value.size()) {
      throw InvalidArgument("writeRecordingCsv: metadata value of '" + quoteExcerpt(key) +
                            "' contains a line break or leading/trailing whitespace");
    }
    for (std::size_t k = 0; k < i; ++k) {
      if (r.metadata[k].first == key) throw InvalidArgument("writeRecordingCsv: duplicate metadata key '" + quoteExcerpt(key) + "'");
    }
    if (key == "sample_rate_hz") {
      double hz = 0.0;
      if (parseNumber(value, hz) != NumberStatus::kOk || !(hz > 0.0)) {
        throw InvalidArgument("writeRecordingCsv: metadata sample_rate_hz '" + quoteExcerpt(value) +
                              "' is not a positive number");
      }
    }
    if (const std::string problem = metadataValueProblem(key, value); !problem.empty()) {
      throw InvalidArgument("writeRecordingCsv: " + problem);
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    const Frame& f = r.frames[i];
    try {
      validateFrame(f, r.channels);
    } catch (const InvalidArgument& e) {
      throw InvalidArgument("writeRecordingCsv: frame " + std::to_string(i) + ": " + reason(e));
    }
    if (i > 0 && !(f.t > r.frames[i - 1].t)) {
      throw InvalidArgument("writeRecordingCsv: frame " + std::to_string(i) + ": time t = " + toShortest(f.t) +
                            " s does not exceed the previous t = " + toShortest(r.frames[i - 1].t) + " s");
    }
    if (!r.events.empty() && r.events[i] < 0) {
      throw InvalidArgument("writeRecordingCsv: frame " + std::to_string(i) + ": event id " +
                            std::to_string(r.events[i]) + " is negative");
    }
    if (!r.contact_force.empty() && !(std::isfinite(r.contact_force[i]) && r.contact_force[i] >= 0.0)) {
      throw InvalidArgument("writeRecordingCsv: frame " + std::to_string(i) + ": contact_force " +
                            toShortest(r.contact_force[i]) + " is not a finite non-negative number");
    }
  }
}

/// Formats the CSV in chunks of about 64 KiB and hands each to `sink(std::string_view)`.
template <typename Sink>
void emitCsv(const Recording& r, Sink&& sink) {
  constexpr std::size_t kChunk = 64 * 1024;
  std::string buf;
  buf.reserve(kChunk + 4096);
  const auto flushIfFull = [&] {
    if (buf.size() >= kChunk) {
      sink(std::string_view(buf));
      buf.clear();
    }
  };
  for (const auto& [key, value] : r.metadata) {
    buf += "# ";
    buf += key;
    buf += ':';
    if (!value.empty()) {
      buf += ' ';
      buf += value;
    }
    buf += '\n';
    flushIfFull();
  }
  // Column ids to write, in canonical order: t, the channels, then the ground truth.
  std::vector<std::size_t> cols{kColT};
  for (const std::string& name : r.channels.columnNames()) cols.push_back(*columnId(name));
  if (!r.labels.empty()) cols.push_back(kColLabel);
  if (!r.events.empty()) cols.push_back(kColEvent);
  if (!r.contact_force.empty()) cols.push_back(kColForce);
  for (std::size_t k = 0; k < cols.size(); ++k) {
    if (k) buf += ',';
    buf += kColumnNames[cols[k]];
  }
  buf += '\n';

  std::array<char, 32> num{};
  const auto appendNumber = [&](double v) { appendShortest(buf, v); };
  for (std::size_t i = 0; i < r.frames.size(); ++i) {
    const Frame& f = r.frames[i];
    for (std::size_t k = 0; k < cols.size(); ++k) {
      if (k) buf += ',';
      const std::size_t col = cols[k];
      if (col < kColLabel) {
        appendNumber(frameField(f, col));
      } else if (col == kColLabel) {
        if (r.labels[i]) buf += toString(*r.labels[i]);
      } else if (col == kColEvent) {
        const auto res = std::to_chars(num.data(), num.data() + num.size(), r.events[i]);
        buf.append(num.data(), res.ptr);
      } else {
        appendNumber(r.contact_force[i]);
      }
    }
    buf += '\n';
    flushIfFull();
  }
  if (!buf.empty()) sink(std::string_view(buf));
}

/// The whole remaining content of `in` (reading through its streambuf in large blocks: much
/// faster than `ostringstream << rdbuf()` for multi-megabyte recordings).
std::string readAll(std::istream& in, std::size_t size_hint) {
  std::string text;
  std::streambuf* sb = in.rdbuf();
  if (sb == nullptr) return text;
  // in_avail() is the whole remaining content for a string stream and the buffered part for a file.
  const std::streamsize avail = sb->in_avail();
  text.reserve(std::max(size_hint, avail > 0 ? static_cast<std::size_t>(avail) : std::size_t{0}));
  std::array<char, 1 << 16> block{};
  while (true) {
    const std::streamsize n = sb->sgetn(block.data(), static_cast<std::streamsize>(block.size()));
    if (n <= 0) break;
    text.append(block.data(), static_cast<std::size_t>(n));
  }
  in.setstate(std::ios::eofbit);
  return text;
}

}  // namespace

Recording parseRecordingCsv(std::istream& in, const std::string& source_name) {
  const std::string text = readAll(in, 0);
  return CsvParser(text, source_name).parse();
}

Recording parseRecordingCsv(std::string_view text, const std::string& source_name) {
  return CsvParser(text, source_name).parse();
}

void writeRecordingCsv(const Recording& r, std::ostream& out) {
  validateForWrite(r);
  emitCsv(r, [&out](std::string_view chunk) {
    out.write(chunk.data(), static_cast<std::streamsize>(chunk.size()));
    if (!out) throw Error("writeRecordingCsv: the output stream failed");
  });
  out.flush();
  if (!out) throw Error("writeRecordingCsv: the output stream failed");
}

std::string formatRecordingCsv(const Recording& r) {
  validateForWrite(r);
  std::string out;
  emitCsv(r, [&out](std::string_view chunk) { out.append(chunk); });
  return out;
}

}  // namespace cep
