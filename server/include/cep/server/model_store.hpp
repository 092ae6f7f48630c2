#pragma once
/// @file
/// The classifier server's models: the active version from the registry, compiled once and
/// shared by every session; pinned versions on request; task references. A poll thread
/// notices an activation or rollback made by any process on the registry file and compiles
/// the new version off the frame path (TF Serving's availability-preserving swap: the old
/// version serves until the new one is ready, and keeps serving if it fails to load).

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "cep/registry/registry.hpp"
#include "cep/server/served_model.hpp"

namespace cep::server {

/// What the store tells its host (health, logs, Watch). Called on the poll thread (or in start()).
struct ModelStoreEvent {
  enum class Kind : std::uint8_t {
    kActivated,   ///< `version` is active and loaded
    kNoActive,    ///< the registry has no active model
    kLoadFailed,  ///< `version` is active in the registry but cannot be served (`error`); the previous one keeps serving
  };
  Kind kind = Kind::kNoActive;
  std::int64_t version = 0;
  std::int64_t previous_version = 0;  ///< the version served before (0 = none)
  std::string error;
};

class ModelStore final : public ModelSource {
 public:
  struct Options {
    std::filesystem::path registry = "var/cep.db";
    int poll_ms = 200;  ///< [ms] how often the registry's active model is checked, >= 1
    registry::RegistryOptions registry_options{};
  };
  using Listener = std::function<void(const ModelStoreEvent&)>;

  /// Throws InvalidArgument for poll_ms < 1.
  explicit ModelStore(Options options, Listener listener = {});
  ~ModelStore() override;
  ModelStore(const ModelStore&) = delete;
  ModelStore& operator=(const ModelStore&) = delete;

  /// Opens the registry, loads the active model (if any; a failure is reported, not thrown)
  /// and starts polling. Throws RegistryError when the registry cannot be opened.
  void start();
  /// Stops polling (idempotent).
  void stop();

  std::uint64_t generation() const noexcept override { return generation_.load(std::memory_order_acquire); }
  std::shared_ptr<const ServedModel> active() const override;

  /// A version by number (a pinned stream), loaded from the registry on first use and cached
  /// while any session holds it. Throws registry::NotFoundError for an unknown version,
  /// ModelError or registry::DataCorruptionError when its artifact cannot be loaded. Does I/O.
  std::shared_ptr<const ServedModel> version(std::int64_t version);
  /// The reference run of `task`, loaded on first use and cached; null when the task has no
  /// reference. Throws registry::NotFoundError when no recording or reference names the task.
  /// Does I/O.
  std::shared_ptr<const TaskReference> reference(const std::string& task);

 private:
  void pollLoop();
  void check();
  std::shared_ptr<const ServedModel> load(std::int64_t version);

  Options options_;
  Listener listener_;
  std::unique_ptr<registry::Registry> registry_;

  mutable std::mutex mu_;  // active_, versions_, references_ (never held during I/O by the frame path)
  std::shared_ptr<const ServedModel> active_;
  std::atomic<std::uint64_t> generation_{0};
  std::int64_t registry_active_ = 0;  // the version the registry names active (poll thread)
  bool checked_ = false;             // check() ran once
  std::map<std::int64_t, std::weak_ptr<const ServedModel>> versions_;
  std::map<std::string, std::shared_ptr<const TaskReference>> references_;

  std::mutex stop_mu_;
  std::condition_variable stop_cv_;
  bool stopping_ = false;
  std::thread poller_;
};

}  // namespace cep::server
