#include "cep/io/artifact_file.hpp"

#include <string>

#include "cep/io/atomic_file.hpp"

namespace cep::io {

void saveArtifactFile(const ModelArtifact& artifact, const std::filesystem::path& path) {
  writeFileAtomically(path, serializeArtifact(artifact), "model artifact");
}

ModelArtifact loadArtifactFile(const std::filesystem::path& path) {
  return parseArtifact(readFile(path), path.string());
}

}  // namespace cep::io
