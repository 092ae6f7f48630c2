#include "cep/io/recording_file.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "support/test_data.hpp"

namespace cep {
namespace {

namespace fs = std::filesystem;

using test::sixJointRecording;

class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() / ("cep_io_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

TEST(RecordingFile, FileThatDoesNotExist) {
  const fs::path missing = fs::temp_directory_path() / ("cep_io_absent_" + std::to_string(::getpid())) / "run.csv";
  try {
    (void)io::readRecordingFile(missing);
    ADD_FAILURE() << "read a file that does not exist";
  } catch (const RecordingError& e) {
    EXPECT_EQ(e.line(), 0u);
    EXPECT_EQ(e.source(), missing.string());
    const std::string msg = e.what();
    EXPECT_NE(msg.find(missing.string() + ":0: cannot open file"), std::string::npos) << msg;
    EXPECT_NE(msg.find("No such file or directory"), std::string::npos) << msg;
  }
}

TEST(RecordingFile, Directory) {
  TempDir dir;
  try {
    (void)io::readRecordingFile(dir.path());
    ADD_FAILURE() << "read a directory";
  } catch (const RecordingError& e) {
    EXPECT_EQ(e.line(), 0u);
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
}

TEST(RecordingFile, FileErrorsNameThePath) {
  TempDir dir;
  const fs::path file = dir.path() / "bad.csv";
  std::ofstream(file) << "t,tau1\n0,1\n0.1,x\n";
  try {
    (void)io::readRecordingFile(file);
    ADD_FAILURE() << "accepted a bad file";
  } catch (const RecordingError& e) {
    EXPECT_EQ(e.source(), file.string());
    EXPECT_EQ(e.line(), 3u);
    EXPECT_NE(std::string(e.what()).find(file.string() + ":3: column 'tau1'"), std::string::npos) << e.what();
  }
}

TEST(RecordingFile, WritesFileAtomicallyAndLeavesNoTmp) {
  TempDir dir;
  const fs::path file = dir.path() / "run.csv";
  const Recording first = sixJointRecording();
  io::writeRecordingFile(first, file);
  EXPECT_FALSE(fs::exists(fs::path(file.string() + ".tmp")));
  EXPECT_EQ(io::readRecordingFile(file), first);

  // Overwriting replaces the whole file.
  const Recording second = test::syntheticRecording(1.0, 500.0, 7);
  io::writeRecordingFile(second, file);
  EXPECT_EQ(io::readRecordingFile(file), second);
  EXPECT_FALSE(fs::exists(fs::path(file.string() + ".tmp")));
  std::vector<fs::path> entries(fs::directory_iterator(dir.path()), fs::directory_iterator{});
  EXPECT_EQ(entries.size(), 1u);
}

TEST(RecordingFile, InvalidRecordingLeavesExistingFileUntouched) {
  TempDir dir;
  const fs::path file = dir.path() / "run.csv";
  const Recording good = sixJointRecording();
  io::writeRecordingFile(good, file);
  Recording bad = good;
  bad.events.assign(3, 0);
  EXPECT_THROW(io::writeRecordingFile(bad, file), InvalidArgument);
  EXPECT_EQ(io::readRecordingFile(file), good);
  EXPECT_FALSE(fs::exists(fs::path(file.string() + ".tmp")));
}

TEST(RecordingFile, UnwritableDirectoryGivesOsReason) {
  const fs::path file = fs::temp_directory_path() / ("cep_io_absent_" + std::to_string(::getpid())) / "run.csv";
  try {
    io::writeRecordingFile(sixJointRecording(), file);
    ADD_FAILURE() << "wrote into a missing directory";
  } catch (const InvalidArgument&) {
    ADD_FAILURE() << "wrong exception type";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("cannot create"), std::string::npos) << msg;
    EXPECT_NE(msg.find("No such file or directory"), std::string::npos) << msg;
  }
}

TEST(RecordingFile, RenameFailureRemovesTmp) {
  TempDir dir;
  const fs::path target = dir.path() / "occupied";
  fs::create_directories(target / "child");  // rename of a file over a non-empty directory fails
  try {
    io::writeRecordingFile(sixJointRecording(), target);
    ADD_FAILURE() << "renamed a file over a non-empty directory";
  } catch (const Error& e) {
    // The data went to target.tmp first and only the final rename failed.
    EXPECT_NE(std::string(e.what()).find("cannot rename '" + target.string() + ".tmp' to '" + target.string()),
              std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(fs::path(target.string() + ".tmp")));
  EXPECT_TRUE(fs::is_directory(target));
}

}  // namespace
}  // namespace cep
