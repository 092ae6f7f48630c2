#pragma once
/// @file
/// What the classifier server serves: immutable model versions and task references, shared by
/// every session that uses them, and the seam through which sessions learn of a new version.

#include <cstdint>
#include <memory>
#include <string>

#include "cep/core/contact_event_pipeline.hpp"
#include "cep/core/recording.hpp"

namespace cep::server {

/// One model version, compiled. Immutable; held by shared_ptr so a hot swap never frees a
/// model a session still runs.
struct ServedModel {
  std::int64_t version = 0;
  std::shared_ptr<const PipelineModel> model;
};

/// A task's reference run (DBM/HYBRID align each frame with it). Immutable.
struct TaskReference {
  std::string task;
  std::int64_t recording_id = 0;
  std::string name;  ///< the recording's name
  std::shared_ptr<const Recording> recording;
};

/// Where a session that follows the active model finds it (the ModelStore; a fake in tests).
class ModelSource {
 public:
  virtual ~ModelSource() = default;
  /// Changes whenever the active model changes. Cheap (one atomic load): sessions call it
  /// once per frame.
  virtual std::uint64_t generation() const noexcept = 0;
  /// The active model now; null when none is active.
  virtual std::shared_ptr<const ServedModel> active() const = 0;
};

}  // namespace cep::server
