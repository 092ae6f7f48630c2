#include "cep/io/artifact_file.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "cep/core/error.hpp"
#include "cep/io/atomic_file.hpp"
#include "support/test_model.hpp"

namespace cep {
namespace {

namespace fs = std::filesystem;

fs::path freshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("cep_artifact_file_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(ArtifactFile, SaveIsAtomicAndLoadReadsItBack) {
  const ModelArtifact artifact = test::trainedTestArtifact(DetectionMethod::kTbm);
  const fs::path dir = freshDir("roundtrip");
  const fs::path path = dir / "m.cepmodel";
  io::saveArtifactFile(artifact, path);
  EXPECT_FALSE(fs::exists(path.string() + ".tmp"));
  EXPECT_TRUE(io::loadArtifactFile(path) == artifact);
  // The file holds exactly the serialised bytes.
  EXPECT_EQ(io::readFile(path), serializeArtifact(artifact));
  fs::remove_all(dir);
}

TEST(ArtifactFile, MissingFileGivesTheOsReason) {
  const fs::path dir = freshDir("missing");
  try {
    (void)io::loadArtifactFile(dir / "absent.cepmodel");
    FAIL() << "loaded a missing file";
  } catch (const io::FileReadError& e) {
    EXPECT_EQ(e.reason(), "No such file or directory");
    EXPECT_NE(std::string(e.what()).find("absent.cepmodel"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

TEST(ArtifactFile, CorruptFileIsAModelErrorNamingTheFile) {
  const ModelArtifact artifact = test::trainedTestArtifact(DetectionMethod::kTbm);
  const fs::path dir = freshDir("corrupt");
  const fs::path path = dir / "m.cepmodel";
  std::string bytes = serializeArtifact(artifact);
  bytes[bytes.size() / 2] ^= 0x01;  // one flipped bit in the payload: the checksum catches it
  std::ofstream(path, std::ios::binary) << bytes;
  try {
    (void)io::loadArtifactFile(path);
    FAIL() << "loaded a corrupt artifact";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

TEST(AtomicFile, FailedWriteKeepsTheOldFileAndRemovesTmp) {
  const fs::path dir = freshDir("atomic");
  const fs::path target = dir / "occupied";
  fs::create_directories(target / "child");  // renaming a file over a non-empty directory fails
  EXPECT_THROW(io::writeFileAtomically(target, "bytes", "test"), Error);
  EXPECT_FALSE(fs::exists(target.string() + ".tmp"));
  EXPECT_TRUE(fs::is_directory(target / "child"));
  const fs::path file = dir / "f.txt";
  io::writeFileAtomically(file, "first", "test");
  io::writeFileAtomically(file, "second", "test");
  EXPECT_EQ(io::readFile(file), "second");
  EXPECT_THROW(io::readFile(dir), io::FileReadError);  // a directory
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cep
