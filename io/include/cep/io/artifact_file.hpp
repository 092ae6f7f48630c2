#pragma once
/// @file
/// Model artifact files: cep::serializeArtifact / parseArtifact on a path.

#include <filesystem>

#include "cep/core/model_artifact.hpp"

namespace cep::io {

/// Writes the artifact to `path` atomically (writeFileAtomically). Throws ModelError for an
/// inconsistent artifact, Error with the OS reason when the file cannot be written.
void saveArtifactFile(const ModelArtifact& artifact, const std::filesystem::path& path);

/// Reads and parses an artifact file. Throws ModelError naming the file and the problem, or
/// Error with the OS reason when it cannot be read.
ModelArtifact loadArtifactFile(const std::filesystem::path& path);

}  // namespace cep::io
