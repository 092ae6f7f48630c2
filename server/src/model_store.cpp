#include "cep/server/model_store.hpp"

#include <chrono>
#include <exception>
#include <utility>

#include "cep/core/error.hpp"
#include "cep/core/model_artifact.hpp"

namespace cep::server {

ModelStore::ModelStore(Options options, Listener listener)
    : options_(std::move(options)), listener_(std::move(listener)) {
  if (options_.poll_ms < 1) {
    throw InvalidArgument("model store: poll_ms must be >= 1, not " + std::to_string(options_.poll_ms));
  }
}

ModelStore::~ModelStore() { stop(); }

void ModelStore::start() {
  registry_ = std::make_unique<registry::Registry>(options_.registry, options_.registry_options);
  check();
  poller_ = std::thread([this] { pollLoop(); });
}

void ModelStore::stop() {
  {
    const std::lock_guard lock(stop_mu_);
    stopping_ = true;
  }
  stop_cv_.notify_all();
  if (poller_.joinable()) poller_.join();
}

std::shared_ptr<const ServedModel> ModelStore::active() const {
  const std::lock_guard lock(mu_);
  return active_;
}

void ModelStore::pollLoop() {
  for (;;) {
    {
      std::unique_lock lock(stop_mu_);
      if (stop_cv_.wait_for(lock, std::chrono::milliseconds(options_.poll_ms), [&] { return stopping_; })) return;
    }
    check();
  }
}

std::shared_ptr<const ServedModel> ModelStore::load(std::int64_t version) {
  {
    const std::lock_guard lock(mu_);
    if (auto it = versions_.find(version); it != versions_.end()) {
      if (auto cached = it->second.lock()) return cached;
    }
  }
  if (!registry_->model(version)) throw registry::NotFoundError("no model version " + std::to_string(version));
  const std::string bytes = registry_->modelArtifact(version);
  auto served = std::make_shared<ServedModel>();
  served->version = version;
  try {
    served->model = std::make_shared<const PipelineModel>(parseArtifact(bytes, "model version " + std::to_string(version)));
  } catch (const ModelError& e) {
    throw ModelError("model version " + std::to_string(version) + " cannot be served: " + reason(e));
  }
  const std::lock_guard lock(mu_);
  versions_[version] = served;
  return served;
}

void ModelStore::check() {
  ModelStoreEvent event;
  try {
    const auto active = registry_->activeModel();
    const std::int64_t version = active ? active->version : 0;
    if (checked_ && version == registry_active_) return;
    checked_ = true;
    registry_active_ = version;
    const std::shared_ptr<const ServedModel> before = this->active();
    event.previous_version = before ? before->version : 0;
    event.version = version;
    if (version == 0) {
      event.kind = ModelStoreEvent::Kind::kNoActive;
      {
        const std::lock_guard lock(mu_);
        active_.reset();
      }
      generation_.fetch_add(1, std::memory_order_acq_rel);
    } else {
      std::shared_ptr<const ServedModel> next = load(version);
      {
        const std::lock_guard lock(mu_);
        active_ = std::move(next);
      }
      generation_.fetch_add(1, std::memory_order_acq_rel);
      event.kind = ModelStoreEvent::Kind::kActivated;
    }
  } catch (const registry::StorageError& e) {
    // Busy or failing storage: try again at the next poll.
    registry_active_ = event.previous_version;
    event.kind = ModelStoreEvent::Kind::kLoadFailed;
    event.error = e.what();
  } catch (const std::exception& e) {
    // A version that cannot be loaded is not retried until the registry names another one.
    event.kind = ModelStoreEvent::Kind::kLoadFailed;
    event.error = e.what();
  }
  if (listener_) listener_(event);
}

std::shared_ptr<const ServedModel> ModelStore::version(std::int64_t version) { return load(version); }

std::shared_ptr<const TaskReference> ModelStore::reference(const std::string& task) {
  {
    const std::lock_guard lock(mu_);
    if (auto it = references_.find(task); it != references_.end()) return it->second;
  }
  const std::optional<std::int64_t> id = registry_->taskReference(task);
  std::shared_ptr<TaskReference> ref;
  if (id) {
    ref = std::make_shared<TaskReference>();
    ref->task = task;
    ref->recording_id = *id;
    ref->name = registry_->recording(*id).value().name;
    ref->recording = std::make_shared<const Recording>(registry_->loadRecording(*id));
  } else {
    bool known = false;
    for (const auto& r : registry_->listRecordings()) known = known || r.task == task;
    if (!known) {
      throw registry::NotFoundError("unknown task '" + task +
                                    "': no recording in the registry names it and it has no reference run");
    }
  }
  const std::lock_guard lock(mu_);
  references_[task] = ref;
  return ref;
}

}  // namespace cep::server
