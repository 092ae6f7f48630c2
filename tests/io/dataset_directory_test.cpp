#include "cep/io/dataset_directory.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "cep/core/error.hpp"

namespace cep {
namespace {

namespace fs = std::filesystem;

class DatasetDirectoryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("cep_dataset_dir_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  void write(const std::string& name, const std::string& text) { std::ofstream(dir_ / name) << text; }
  std::string errorOf() {
    try {
      (void)io::listDatasetDirectory(dir_);
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
};

TEST_F(DatasetDirectoryTest, ListsEveryCsvInNameOrderWithTheManifestSplit) {
  write("b.csv", "t\n0\n");
  write("a.csv", "t\n0\n");
  write("extra.csv", "t\n0\n");  // not in the manifest: listed without a manifest split
  write("notes.txt", "not a recording");
  write("manifest.json", R"({"recordings": [{"file": "a.csv", "split": "train"}, {"file": "b.csv", "split": "test"}]})");
  const io::DatasetDirectory d = io::listDatasetDirectory(dir_);
  EXPECT_TRUE(d.has_manifest);
  ASSERT_EQ(d.recordings.size(), 3u);
  EXPECT_EQ(d.recordings[0].file, "a.csv");
  EXPECT_EQ(d.recordings[0].name, "a");
  EXPECT_EQ(d.recordings[0].manifest_split, Split::kTrain);
  EXPECT_EQ(d.recordings[1].manifest_split, Split::kTest);
  EXPECT_EQ(d.recordings[2].name, "extra");
  EXPECT_FALSE(d.recordings[2].manifest_split);
  // Without a manifest split, the recording's own metadata decides.
  Recording r;
  r.setMeta("split", "test");
  EXPECT_EQ(io::splitOf(d.recordings[2], r), Split::kTest);
  EXPECT_EQ(io::splitOf(d.recordings[2], Recording{}), Split::kUnassigned);
  EXPECT_EQ(io::splitOf(d.recordings[0], r), Split::kTrain);  // the manifest wins
}

TEST_F(DatasetDirectoryTest, AcceptsAPlainArrayManifestAndNoManifest) {
  write("a.csv", "t\n0\n");
  EXPECT_FALSE(io::listDatasetDirectory(dir_).has_manifest);
  write("manifest.json", R"(["a.csv"])");
  const io::DatasetDirectory d = io::listDatasetDirectory(dir_);
  EXPECT_TRUE(d.has_manifest);
  EXPECT_FALSE(d.recordings.at(0).manifest_split);
}

TEST_F(DatasetDirectoryTest, RefusesWhatItCannotRead) {
  EXPECT_NE(errorOf().find("no .csv recordings in"), std::string::npos);
  write("a.csv", "t\n0\n");
  write("manifest.json", "{not json");
  EXPECT_NE(errorOf().find("manifest.json: not valid JSON"), std::string::npos) << errorOf();
  write("manifest.json", R"({"recordings": [{"file": "gone.csv"}]})");
  EXPECT_NE(errorOf().find("recordings[0]: " + (dir_ / "gone.csv").string() + " does not exist"), std::string::npos)
      << errorOf();
  write("manifest.json", R"({"recordings": [{"file": "a.csv", "split": "validation"}]})");
  EXPECT_NE(errorOf().find("split \"validation\" is not"), std::string::npos) << errorOf();
  write("manifest.json", R"({"recordings": [], "recordings": []})");
  EXPECT_NE(errorOf().find("manifest.json: duplicate key .recordings"), std::string::npos) << errorOf();
  write("manifest.json", R"({"files": []})");
  EXPECT_NE(errorOf().find("expected an array of recordings"), std::string::npos) << errorOf();
  EXPECT_THROW(io::listDatasetDirectory(dir_ / "a.csv"), Error);  // not a directory
}

}  // namespace
}  // namespace cep
