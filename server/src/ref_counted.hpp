#pragma once
/// @file
/// Lifetime of the server's reactors. gRPC may run a reaction (even OnDone) inline on the
/// thread that starts an operation, so the server never starts one while holding a lock a
/// reaction takes, and whoever iterates reactors (shutdown, Watch fan-out) holds a reference
/// instead of a lock while it calls them. The reference gRPC holds is dropped in OnDone.

#include <atomic>

namespace cep::server {

class RefCounted {
 public:
  void ref() noexcept { refs_.fetch_add(1, std::memory_order_relaxed); }
  void unref() noexcept {
    if (refs_.fetch_sub(1, std::memory_order_acq_rel) == 1) destroy();
  }

 protected:
  RefCounted() = default;
  virtual ~RefCounted() = default;
  /// `delete this` of the most derived class (deleting through this base makes GCC 12 warn
  /// about the base's offset inside a class with several bases).
  virtual void destroy() noexcept = 0;

 private:
  std::atomic<int> refs_{1};
};

}  // namespace cep::server
