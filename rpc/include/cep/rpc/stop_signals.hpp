#pragma once
/// @file
/// How a CEP server process waits for SIGINT or SIGTERM: the signals are blocked before the
/// server starts, so every thread gRPC (and HTTP, the model store, the job worker) starts
/// inherits the mask and no handler ever runs inside them; the main thread then takes the
/// signal synchronously (sigwait) and drains.

#include <signal.h>

#include <string_view>

namespace cep::rpc {

/// Blocks SIGINT and SIGTERM in the calling thread for its lifetime (and in the threads it
/// starts meanwhile); restores the previous mask on destruction. Create it before the server.
class StopSignals {
 public:
  StopSignals() noexcept;
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

  /// Waits for SIGINT or SIGTERM and returns its name ("SIGINT", "SIGTERM").
  std::string_view wait() const noexcept;

 private:
  sigset_t signals_{};
  sigset_t previous_{};
};

}  // namespace cep::rpc
