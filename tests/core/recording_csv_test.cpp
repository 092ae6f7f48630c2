#include "cep/core/recording_csv.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "support/test_data.hpp"

namespace cep {
namespace {

namespace fs = std::filesystem;

constexpr const char* kSource = "mem.csv";

Recording parse(const std::string& text) {
  std::istringstream in(text);
  return parseRecordingCsv(in, kSource);
}

std::string toCsv(const Recording& r) {
  std::ostringstream out;
  writeRecordingCsv(r, out);
  return out.str();
}

/// Asserts that parsing `text` throws RecordingError at `line` whose message contains
/// "mem.csv:<line>:" and every phrase in `phrases`.
void expectRejected(const std::string& text, std::size_t line, const std::vector<std::string>& phrases) {
  try {
    (void)parse(text);
    ADD_FAILURE() << "accepted:\n" << text;
  } catch (const RecordingError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(e.line(), line) << msg;
    EXPECT_EQ(e.source(), kSource);
    EXPECT_NE(msg.find(std::string(kSource) + ":" + std::to_string(line) + ":"), std::string::npos) << msg;
    for (const auto& p : phrases) EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
  }
}

std::vector<std::string> splitLines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

std::vector<std::string> splitCells(const std::string& line) {
  std::vector<std::string> cells;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    cells.push_back(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return cells;
}

/// Two seconds at 500 Hz with two contacts, ground truth, and some unlabelled samples.
Recording fullRecording() {
  Recording r = test::syntheticRecording(
      2.0, 500.0, 42,
      {{0.4, 0.3, 12.0, 0.05, ContactClass::kTaskContact}, {1.2, 0.4, 30.0, 0.01, ContactClass::kCollision}});
  for (std::size_t i = 0; i < r.frames.size(); ++i) {
    if (r.events[i] == 2 && r.frames[i].t > 1.4) r.labels[i] = std::nullopt;  // collision tail: unlabelled
  }
  r.setMeta("kind", "mixed");
  r.setMeta("contacts", "2");
  // Values whose decimal form is awkward must survive exactly.
  r.frames[3].tau_ext[0] = 0.1;
  r.frames[4].tau_ext[0] = 1.0 / 3.0;
  r.frames[5].tau_ext[0] = 5e-324;  // smallest subnormal
  r.frames[6].tau_ext[0] = -1.7976931348623157e308;
  r.frames[7].tau_ext[0] = 123456789012345678.0;
  r.frames[8].w[5] = -2.2250738585072014e-308;
  return r;
}

using test::sixJointRecording;


// ---------------------------------------------------------------- round trips

TEST(RecordingCsv, RoundTripAllChannelsWithGroundTruthIsExact) {
  const Recording r = fullRecording();
  const Recording back = parse(toCsv(r));
  EXPECT_EQ(back, r);
  EXPECT_EQ(back.channels, ChannelSet::all());
  ASSERT_EQ(back.frames.size(), 1000u);
  // Bit-exact, not just ==, for the awkward values (== would accept -0 for 0).
  for (std::size_t i = 3; i <= 8; ++i) {
    EXPECT_EQ(std::bit_cast<std::uint64_t>(back.frames[i].tau_ext[0]),
              std::bit_cast<std::uint64_t>(r.frames[i].tau_ext[0]));
  }
  EXPECT_EQ(back.frames[5].tau_ext[0], 5e-324);
  EXPECT_EQ(std::count(back.labels.begin(), back.labels.end(), std::nullopt),
            std::count(r.labels.begin(), r.labels.end(), std::nullopt));
  EXPECT_GT(std::count(back.labels.begin(), back.labels.end(), std::nullopt), 0);
}

TEST(RecordingCsv, RoundTripAllChannelsWithoutGroundTruth) {
  Recording r = test::syntheticRecording(1.0, 500.0, 9);
  ASSERT_TRUE(r.labels.empty());
  const std::string csv = toCsv(r);
  EXPECT_EQ(csv.find("label"), std::string::npos);
  EXPECT_EQ(parse(csv), r);
}

TEST(RecordingCsv, RoundTripSubsetChannels) {
  const Recording r = sixJointRecording();
  const std::string csv = toCsv(r);
  const auto lines = splitLines(csv);
  ASSERT_GE(lines.size(), 3u);
  EXPECT_EQ(lines[2], "t,tau1,tau2,tau3,tau4,tau5,tau6,q1,q2,q3,q4,q5,q6");
  const Recording back = parse(csv);
  EXPECT_EQ(back, r);
  EXPECT_EQ(back.channels, r.channels);
  EXPECT_DOUBLE_EQ(back.sampleRateHz(), 200.0);
}

TEST(RecordingCsv, RoundTripSubsetChannelsWithGroundTruth) {
  Recording r = sixJointRecording();
  r.events.assign(r.frames.size(), 0);
  r.contact_force.assign(r.frames.size(), 0.0);
  r.events[10] = 7;
  r.contact_force[10] = 3.25;
  const std::string csv = toCsv(r);
  EXPECT_EQ(splitLines(csv)[2], "t,tau1,tau2,tau3,tau4,tau5,tau6,q1,q2,q3,q4,q5,q6,event,contact_force");
  EXPECT_EQ(parse(csv), r);
}

TEST(RecordingCsv, WriterUsesCanonicalHeaderAndMetadataLines) {
  Recording r;
  r.metadata = {{"robot", "synthetic-7dof"}, {"reference", ""}};
  r.channels = ChannelSet::all();
  Frame f;
  f.t = 0.002;
  r.frames = {f};
  r.labels = {std::nullopt};
  r.events = {0};
  r.contact_force = {0.0};
  const auto lines = splitLines(toCsv(r));
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0], "# robot: synthetic-7dof");
  EXPECT_EQ(lines[1], "# reference:");
  EXPECT_EQ(lines[2],
            "t,px,py,pz,qw,qx,qy,qz,tau1,tau2,tau3,tau4,tau5,tau6,tau7,fx,fy,fz,mx,my,mz,"
            "q1,q2,q3,q4,q5,q6,q7,label,event,contact_force");
  EXPECT_EQ(lines[3], "0.002,0,0,0,1,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,,0,0");
}

TEST(RecordingCsv, ShuffledColumnsReadIdentically) {
  const Recording r = fullRecording();
  const auto lines = splitLines(toCsv(r));
  std::size_t header = 0;
  while (lines[header].front() == '#') ++header;
  const std::size_t ncols = splitCells(lines[header]).size();
  ASSERT_EQ(ncols, 31u);
  std::mt19937 rng(5);
  for (int trial = 0; trial < 3; ++trial) {
    std::vector<std::size_t> perm(ncols);
    std::iota(perm.begin(), perm.end(), 0);
    std::shuffle(perm.begin(), perm.end(), rng);
    std::string text;
    for (std::size_t i = 0; i < lines.size(); ++i) {
      if (i < header) {
        text += lines[i] + "\n";
        continue;
      }
      const auto cells = splitCells(lines[i]);
      for (std::size_t k = 0; k < ncols; ++k) text += (k ? "," : "") + cells[perm[k]];
      text += "\n";
    }
    EXPECT_EQ(parse(text), r) << "permutation trial " << trial;
  }
}

TEST(RecordingCsv, AbsentChannelsHoldZeroAndIdentityQuaternion) {
  const Recording r = parse("fz,t\n-3.5,0\n-4,0.01\n");
  EXPECT_FALSE(r.channels.position);
  EXPECT_FALSE(r.channels.orientation);
  EXPECT_EQ(r.channels.tau.count(), 0u);
  EXPECT_EQ(r.channels.wrench.count(), 1u);
  EXPECT_TRUE(r.channels.wrench[2]);
  ASSERT_EQ(r.frames.size(), 2u);
  Frame expected;
  expected.t = 0.01;
  expected.w[2] = -4.0;
  EXPECT_EQ(r.frames[1], expected);
  EXPECT_EQ(r.frames[1].o, (std::array<double, 4>{1.0, 0.0, 0.0, 0.0}));
  EXPECT_TRUE(r.labels.empty());
  EXPECT_TRUE(r.events.empty());
  EXPECT_TRUE(r.contact_force.empty());
  EXPECT_TRUE(r.metadata.empty());
}

TEST(RecordingCsv, ReadsMetadataInOrderTrimmed) {
  const Recording r = parse(
      "#robot:lwr4\n"
      "#   task :  painting, fast  \n"
      "\n"
      "# sample_rate_hz: 250\n"
      "# note: a: b\n"
      "# empty:\n"
      "t\n0\n");
  const std::vector<std::pair<std::string, std::string>> expected = {
      {"robot", "lwr4"}, {"task", "painting, fast"}, {"sample_rate_hz", "250"}, {"note", "a: b"}, {"empty", ""}};
  EXPECT_EQ(r.metadata, expected);
  EXPECT_DOUBLE_EQ(r.sampleRateHz(), 250.0);
}

TEST(RecordingCsv, AcceptsCrlfWhitespaceBomAndMissingFinalNewline) {
  const Recording a = parse("t,tau1,label,event,contact_force\n0,1.5,collision,2,12\n0.002,-2,,0,0\n");
  const Recording b = parse(
      "\xEF\xBB\xBF t , tau1 ,label, event ,contact_force\r\n"
      " 0 ,\t1.5, collision ,+2, 12 \r\n"
      "2e-3,-2.0,  ,0,0.0");
  EXPECT_EQ(a, b);
  ASSERT_EQ(a.labels.size(), 2u);
  EXPECT_EQ(a.labels[0], ContactClass::kCollision);
  EXPECT_EQ(a.labels[1], std::nullopt);
  EXPECT_EQ(a.events, (std::vector<int>{2, 0}));
  EXPECT_EQ(a.contact_force, (std::vector<double>{12.0, 0.0}));
}

TEST(RecordingCsv, ReadsEveryLabelName) {
  const Recording r = parse("t,label\n0,none\n1,task_contact\n2,control_contact\n3,collision\n4,\n");
  const std::vector<std::optional<ContactClass>> expected = {ContactClass::kNone, ContactClass::kTaskContact,
                                                              ContactClass::kControlContact,
                                                              ContactClass::kCollision, std::nullopt};
  EXPECT_EQ(r.labels, expected);
}

TEST(RecordingCsv, AcceptsQuaternionJustInsideTolerance) {
  const Recording r = parse("t,qw,qx,qy,qz\n0,1.0009,0,0,0\n0.1,0,0,-0.9991,0\n");
  EXPECT_EQ(r.frames[1].o[2], -0.9991);
  EXPECT_TRUE(r.channels.orientation);
}

TEST(RecordingCsv, ReadsThirtyThousandRowsExactly) {
  const Recording r = test::syntheticRecording(60.0, 500.0, 17);
  ASSERT_EQ(r.frames.size(), 30000u);
  EXPECT_EQ(parse(toCsv(r)), r);
}

// ---------------------------------------------------------------- rejections

TEST(RecordingCsvReject, EmptyFile) {
  expectRejected("", 0, {"file is empty"});
  expectRejected("\xEF\xBB\xBF", 0, {"file is empty"});
}

TEST(RecordingCsvReject, MissingHeader) {
  expectRejected("# robot: x\n# task: y\n", 0, {"missing header row"});
  expectRejected("\n\n", 0, {"missing header row"});
  expectRejected("# robot: x\n0,1.5,2\n0.1,1,2\n", 2, {"missing header row", "holds numbers"});
}

TEST(RecordingCsvReject, MissingTimeColumn) {
  expectRejected("tau1,tau2\n1,2\n", 1, {"missing time column 't'"});
}

TEST(RecordingCsvReject, UnknownColumnListsValidOnes) {
  expectRejected("t,tau1,torque8\n0,1,2\n", 1,
                 {"unknown column 'torque8'", "column 3", "valid columns: t, px, py, pz, qw",
                  "q7, label, event, contact_force"});
  expectRejected("T\n0\n", 1, {"unknown column 'T'"});
}

TEST(RecordingCsvReject, DuplicateColumn) {
  expectRejected("t,fx,fy,fx\n0,1,2,3\n", 1, {"duplicate column 'fx'", "columns 2 and 4"});
}

TEST(RecordingCsvReject, EmptyColumnName) {
  expectRejected("t,,fx\n0,1,2\n", 1, {"empty column name", "column 2"});
}

TEST(RecordingCsvReject, RaggedRowSaysExpectedAndFound) {
  expectRejected("t,tau1,tau2\n0,1,2\n0.1,1\n", 3, {"ragged row", "expected 3 cells", "found 2"});
  expectRejected("t,tau1,tau2\n0,1,2\n0.1,1,2,3,4\n", 3, {"ragged row", "expected 3 cells", "found 5"});
  expectRejected("t,tau1\n0,1,\n", 2, {"ragged row", "found 3"});
  // A shifted row is reported as ragged, not by its first odd cell.
  expectRejected("t,tau1,tau2\n0,,1,2\n", 2, {"ragged row", "expected 3 cells", "found 4"});
}

TEST(RecordingCsvReject, EmptyCellNamesColumn) {
  expectRejected("t,tau1,fz\n0,1,2\n0.1,,2\n", 3, {"empty cell in column 'tau1'"});
  expectRejected("t,fz\n,2\n", 2, {"empty cell in column 't'"});
  expectRejected("t,fz\n0,  \t\n", 2, {"empty cell in column 'fz'"});
}

TEST(RecordingCsvReject, NonNumericCellNamesColumn) {
  for (const char* bad : {"abc", "1.5.2", "1 2", "0x10", "--1", "+-1", "1e", "12N", "\"3\""}) {
    expectRejected(std::string("t,mz\n0,1\n0.1,") + bad + "\n", 3,
                   {"column 'mz': '" + std::string(bad) + "' is not a number"});
  }
}

TEST(RecordingCsvReject, NaNAndInfinity) {
  expectRejected("t,q3\n0,nan\n", 2, {"column 'q3' is NaN"});
  expectRejected("t,q3\n0,1\n0.1,-NaN\n", 3, {"column 'q3' is NaN"});
  expectRejected("t,q3\n0,inf\n", 2, {"column 'q3' is infinite"});
  expectRejected("t,q3\n0,-Infinity\n", 2, {"column 'q3' is infinite"});
  expectRejected("t,q3\n0,1e400\n", 2, {"column 'q3'", "out of the range of a double"});
  expectRejected("t,q3\ninf,1\n", 2, {"column 't' is infinite"});
}

TEST(RecordingCsvReject, NonIncreasingTimeGivesBothTimes) {
  expectRejected("t,tau1\n0,1\n0.1,1\n0.1,1\n", 4,
                 {"time does not increase", "t = 0.1 s follows t = 0.1 s on line 3"});
  expectRejected("# a: b\nt\n0.5\n0.25\n", 4, {"time does not increase", "t = 0.25 s follows t = 0.5 s on line 3"});
}

TEST(RecordingCsvReject, PartialPositionGroup) {
  expectRejected("t,px,py\n0,1,2\n", 1, {"partial position group", "has px, py", "lacks pz"});
  expectRejected("t,pz\n0,1\n", 1, {"partial position group", "lacks px, py", "px py pz must be all"});
}

TEST(RecordingCsvReject, PartialOrientationGroup) {
  expectRejected("t,qw,qx,qy\n0,1,0,0\n", 1, {"partial orientation group", "lacks qz", "qw qx qy qz must be all"});
}

TEST(RecordingCsvReject, QuaternionNotUnitNorm) {
  expectRejected("t,qw,qx,qy,qz\n0,1,0,0,0\n0.1,1.01,0,0,0\n", 3, {"not unit norm", "norm 1.01", "1e-3"});
  expectRejected("t,qz,qy,qx,qw\n0,0,0,0,0\n", 2, {"not unit norm", "norm 0"});
  expectRejected("t,qw,qx,qy,qz\n0,0,0.6,0.8,0.06\n", 2, {"not unit norm", "norm 1.0017"});  // 1.8e-3 off
}

TEST(RecordingCsvReject, UnknownLabelListsValidOnes) {
  expectRejected("t,label\n0,none\n0.1,hit\n", 3,
                 {"unknown label 'hit'", "none, task_contact, control_contact, collision", "empty for unlabelled"});
  expectRejected("t,label\n0,Collision\n", 2, {"unknown label 'Collision'"});
}

TEST(RecordingCsvReject, InvalidEventId) {
  expectRejected("t,event\n0,1.5\n", 2, {"column 'event'", "'1.5' is not a non-negative integer"});
  expectRejected("t,event\n0,2e1\n", 2, {"'2e1' is not a non-negative integer"});
  expectRejected("t,event\n0,0\n0.1,-1\n", 3, {"event id -1 is negative"});
  expectRejected("t,event\n0,99999999999\n", 2, {"'99999999999' is not a non-negative integer"});
  expectRejected("t,event\n0,\n", 2, {"empty cell in column 'event'"});
}

TEST(RecordingCsvReject, NegativeOrNonFiniteContactForce) {
  expectRejected("t,contact_force\n0,-0.5\n", 2, {"column 'contact_force'", "-0.5 N is negative"});
  expectRejected("t,contact_force\n0,nan\n", 2, {"column 'contact_force' is NaN"});
}

TEST(RecordingCsvReject, MalformedMetadataLine) {
  expectRejected("# robot lwr\nt\n0\n", 1, {"malformed metadata line", "'# key: value'"});
  expectRejected("# a: 1\n#: value\nt\n0\n", 2, {"malformed metadata line", "empty key"});
  expectRejected("# my key: v\nt\n0\n", 1, {"malformed metadata line", "key 'my key'"});
}

TEST(RecordingCsvReject, DuplicateMetadataKey) {
  expectRejected("# seed: 1\n# robot: x\n# seed: 2\nt\n0\n", 3, {"duplicate metadata key 'seed'", "line 1"});
}

TEST(RecordingCsvReject, NonPositiveSampleRate) {
  for (const char* bad : {"0", "-500", "fast", "500 Hz", "nan", "inf", ""}) {
    expectRejected(std::string("# robot: x\n# sample_rate_hz: ") + bad + "\nt\n0\n", 2,
                   {"metadata sample_rate_hz '" + std::string(bad) + "' is not a positive number"});
  }
}

TEST(RecordingCsvReject, KindOrSplitOutsideSpec) {
  expectRejected("# robot: x\n# kind: free-air\nt\n0\n", 2,
                 {"metadata kind 'free-air'", "free_air, task_contact, control_contact, collision, mixed"});
  expectRejected("# kind: none\nt\n0\n", 1, {"metadata kind 'none'"});
  expectRejected("# split: validation\nt\n0\n", 1, {"metadata split 'validation'", "train or test"});
  for (const char* kind : {"free_air", "task_contact", "control_contact", "collision", "mixed"}) {
    EXPECT_EQ(toString(*parse(std::string("# kind: ") + kind + "\nt\n0\n").kind()), kind);
  }
  EXPECT_EQ(parse("# split: test\nt\n0\n").split(), Split::kTest);
  EXPECT_EQ(parse("t\n0\n").split(), Split::kUnassigned);
  EXPECT_FALSE(parse("t\n0\n").kind().has_value());
}

TEST(RecordingCsvReject, NoDataRows) {
  expectRejected("# robot: x\nt,tau1\n", 2, {"no data rows"});
  expectRejected("t,tau1", 1, {"no data rows"});
}

TEST(RecordingCsvReject, BlankLineAfterHeader) {
  expectRejected("t\n0\n\n0.1\n", 3, {"blank line after the header"});
  expectRejected("t\n0\n0.1\n\n", 4, {"blank line after the header"});  // two newlines at the end
  expectRejected("t\n0\n   \n", 3, {"blank line after the header"});
  expectRejected("t\r\n0\r\n\r\n0.1\r\n", 3, {"blank line after the header"});
  expectRejected("t\n\n0\n", 2, {"blank line after the header"});
}

TEST(RecordingCsvReject, HashLineAfterHeader) {
  expectRejected("t\n0\n# late: 1\n0.1\n", 3, {"'#' line after the header"});
}

TEST(RecordingCsvReject, ErrorOnLastRowImportsNothing) {
  std::string text = "t,tau1\n";
  for (int i = 0; i < 1000; ++i) text += std::to_string(i) + ",1\n";
  text += "1000,oops\n";
  expectRejected(text, 1002, {"'oops' is not a number"});
}

// ---------------------------------------------------------------- writer

TEST(RecordingCsvWriter, FailedStreamThrows) {
  std::ostringstream out;
  out.setstate(std::ios::badbit);
  EXPECT_THROW(writeRecordingCsv(sixJointRecording(), out), Error);
}

/// Message of the InvalidArgument that writing `r` throws, or "".
std::string writeError(const Recording& r) {
  std::ostringstream out;
  try {
    writeRecordingCsv(r, out);
  } catch (const InvalidArgument& e) {
    EXPECT_TRUE(out.str().empty()) << "wrote before validating";
    return e.what();
  }
  return "";
}

TEST(RecordingCsvWriter, RejectsGroundTruthOfWrongSize) {
  Recording r = sixJointRecording();
  const std::size_t n = r.frames.size();
  r.labels.assign(3, ContactClass::kNone);
  EXPECT_NE(writeError(r).find("labels has 3 entries, expected 0 or " + std::to_string(n)), std::string::npos);
  r.labels.clear();
  r.events.assign(n + 1, 0);
  EXPECT_NE(writeError(r).find("events has " + std::to_string(n + 1) + " entries"), std::string::npos);
  r.events.clear();
  r.contact_force.assign(1, 0.0);
  EXPECT_NE(writeError(r).find("contact_force has 1 entries"), std::string::npos);
}

TEST(RecordingCsvWriter, RejectsWhatTheReaderWouldReject) {
  const Recording good = sixJointRecording();
  Recording r;
  EXPECT_NE(writeError(r).find("no frames"), std::string::npos);

  r = good;
  r.frames[4].tau_ext[2] = std::numeric_limits<double>::quiet_NaN();
  std::string msg = writeError(r);
  EXPECT_NE(msg.find("frame 4"), std::string::npos) << msg;
  EXPECT_NE(msg.find("tau3"), std::string::npos) << msg;

  r = good;
  r.frames[4].w[0] = std::numeric_limits<double>::quiet_NaN();  // absent channel: not written, fine
  EXPECT_EQ(writeError(r), "");

  r = good;
  r.frames[7].t = r.frames[6].t;
  EXPECT_NE(writeError(r).find("frame 7: time"), std::string::npos);

  r = fullRecording();
  r.frames[2].o = {0.9, 0.0, 0.0, 0.0};
  EXPECT_NE(writeError(r).find("norm 0.9"), std::string::npos);

  r = fullRecording();
  r.events[5] = -2;
  EXPECT_NE(writeError(r).find("event id -2 is negative"), std::string::npos);

  r = fullRecording();
  r.contact_force[5] = -1.0;
  EXPECT_NE(writeError(r).find("contact_force -1"), std::string::npos);
  r.contact_force[5] = std::numeric_limits<double>::infinity();
  EXPECT_NE(writeError(r).find("contact_force inf"), std::string::npos);
}

TEST(RecordingCsvWriter, RejectsMetadataThatWouldNotReadBack) {
  const Recording good = sixJointRecording();
  for (const char* key : {"", "a:b", "a b", "a,b", "a\nb"}) {
    Recording r = good;
    r.metadata.emplace_back(key, "v");
    EXPECT_NE(writeError(r).find("metadata key"), std::string::npos) << key;
  }
  for (const char* value : {" padded", "padded ", "two\nlines", "cr\r"}) {
    Recording r = good;
    r.metadata.emplace_back("note", value);
    EXPECT_NE(writeError(r).find("metadata value of 'note'"), std::string::npos) << value;
  }
  Recording r = good;
  r.metadata.emplace_back("robot", "again");
  EXPECT_NE(writeError(r).find("duplicate metadata key 'robot'"), std::string::npos);
  r = good;
  r.setMeta("sample_rate_hz", "-1");
  EXPECT_NE(writeError(r).find("sample_rate_hz '-1'"), std::string::npos);
  r = good;
  r.setMeta("kind", "free air");
  EXPECT_NE(writeError(r).find("metadata kind 'free air'"), std::string::npos);
  r = good;
  r.setMeta("split", "dev");
  EXPECT_NE(writeError(r).find("metadata split 'dev'"), std::string::npos);
  r = good;
  r.metadata.emplace_back("note", "a: b, c");  // colons and commas in values are fine
  EXPECT_EQ(parse(toCsv(r)), r);
}

// ---------------------------------------------------------------- bundled samples

TEST(RecordingCsvSamples, EveryBundledSampleReadsAndIsConsistent) {
  const fs::path dir = fs::path(CEP_SOURCE_DIR) / "data" / "samples";
  std::map<std::string, Recording> samples;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".csv") continue;
    SCOPED_TRACE(entry.path().string());
    std::ifstream in(entry.path(), std::ios::binary);
    ASSERT_NO_THROW(samples[entry.path().filename().string()] = parseRecordingCsv(in, entry.path().string()));
  }
  for (const char* name : {"free_air_1.csv", "free_air_2.csv", "task_contact.csv", "control_contact.csv",
                           "collision.csv"}) {
    ASSERT_TRUE(samples.count(name)) << "missing bundled sample " << name;
  }
  for (const auto& [name, r] : samples) {
    SCOPED_TRACE(name);
    EXPECT_EQ(r.channels, ChannelSet::all());
    EXPECT_DOUBLE_EQ(r.sampleRateHz(), 500.0);
    EXPECT_GE(r.frames.size(), 5000u);
    ASSERT_EQ(r.labels.size(), r.frames.size());
    ASSERT_EQ(r.events.size(), r.frames.size());
    ASSERT_EQ(r.contact_force.size(), r.frames.size());
    for (const char* key : {"robot", "task", "kind", "contacts", "reference", "seed"}) {
      EXPECT_TRUE(r.meta(key).has_value()) << key;
    }
    const std::string kind = r.meta("kind").value_or("");
    const auto kind_class = parseContactClass(kind);
    ASSERT_TRUE(kind == "free_air" || (kind_class && *kind_class != ContactClass::kNone)) << kind;
    EXPECT_TRUE(samples.count(r.meta("reference").value_or(""))) << "reference not bundled";

    const std::set<int> ids(r.events.begin(), r.events.end());
    const std::size_t events = ids.size() - (ids.count(0) ? 1 : 0);
    EXPECT_EQ(std::to_string(events), r.meta("contacts").value_or("?"));
    std::map<int, double> onset;  // first time the true force exceeds 1 N, per event (SPEC §7)
    for (std::size_t i = 0; i < r.frames.size(); ++i) {
      const double t = r.frames[i].t;
      if (r.events[i] == 0) {
        EXPECT_EQ(r.labels[i], ContactClass::kNone) << "t=" << t;
        EXPECT_EQ(r.contact_force[i], 0.0) << "t=" << t;
        continue;
      }
      if (r.contact_force[i] > 1.0 && !onset.count(r.events[i])) onset[r.events[i]] = t;
      if (kind_class == ContactClass::kCollision) {
        // Only the initial impact is labelled (first 200 ms after onset); the rest is unlabelled.
        if (r.labels[i]) {
          EXPECT_EQ(r.labels[i], ContactClass::kCollision) << "t=" << t;
          if (onset.count(r.events[i])) {
            EXPECT_LT(t - onset[r.events[i]], 0.2 + 1e-9) << "t=" << t;
          }
        } else {
          ASSERT_TRUE(onset.count(r.events[i])) << "unlabelled before the onset, t=" << t;
          EXPECT_GE(t - onset[r.events[i]], 0.2 - 1e-9) << "t=" << t;
        }
      } else {
        EXPECT_EQ(r.labels[i], kind_class) << "t=" << t;
      }
    }
    EXPECT_EQ(onset.size(), events) << "every event must exceed 1 N";
  }
  // The contact recordings follow free_air_1's motion on the same time grid (DBM reference).
  const Recording& ref = samples.at("free_air_1.csv");
  for (const char* name : {"task_contact.csv", "control_contact.csv", "collision.csv"}) {
    const Recording& r = samples.at(name);
    ASSERT_EQ(r.frames.size(), ref.frames.size()) << name;
    double max_dq = 0.0;
    for (std::size_t i = 0; i < r.frames.size(); ++i) {
      ASSERT_EQ(r.frames[i].t, ref.frames[i].t) << name;
      if (r.events[i] != 0) continue;
      for (std::size_t j = 0; j < kJointCount; ++j) {
        max_dq = std::max(max_dq, std::abs(r.frames[i].q[j] - ref.frames[i].q[j]));
      }
    }
    EXPECT_LT(max_dq, 0.01) << name << ": outside contacts q must track free_air_1";
  }
}

}  // namespace
}  // namespace cep
