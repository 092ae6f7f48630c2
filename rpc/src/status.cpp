#include "cep/rpc/status.hpp"

#include <spdlog/spdlog.h>

#include <exception>
#include <iterator>
#include <string_view>

#include "cep/registry/registry.hpp"

namespace cep::rpc {

std::string_view statusCodeName(grpc::StatusCode code) noexcept {
  static constexpr std::string_view kNames[] = {
      "OK",           "CANCELLED",  "UNKNOWN",      "INVALID_ARGUMENT", "DEADLINE_EXCEEDED", "NOT_FOUND",
      "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED", "FAILED_PRECONDITION", "ABORTED",
      "OUT_OF_RANGE", "UNIMPLEMENTED", "INTERNAL", "UNAVAILABLE", "DATA_LOSS", "UNAUTHENTICATED"};
  const auto i = static_cast<std::size_t>(code);
  return i < std::size(kNames) ? kNames[i] : "UNKNOWN";
}

grpc::Status status(grpc::StatusCode code, const std::string& message) {
  return {code, message.rfind("cep: ", 0) == 0 ? message : "cep: " + message};
}

grpc::Status currentErrorStatus(std::string_view rpc) noexcept {
  using grpc::StatusCode;
  try {
    throw;
  } catch (const registry::AbandonedError& e) {
    return status(StatusCode::DEADLINE_EXCEEDED, e.what());  // the client has given up; it sees its own status
  } catch (const registry::NotFoundError& e) {
    return status(StatusCode::NOT_FOUND, e.what());
  } catch (const registry::AlreadyExistsError& e) {
    return status(StatusCode::ALREADY_EXISTS, e.what());
  } catch (const registry::ConflictError& e) {
    return status(StatusCode::FAILED_PRECONDITION, e.what());
  } catch (const registry::DataCorruptionError& e) {
    spdlog::error("{}: {}", rpc, e.what());
    return status(StatusCode::DATA_LOSS, e.what());
  } catch (const registry::StorageError& e) {
    switch (e.cause()) {
      case registry::StorageError::Cause::kBusy:
        return status(StatusCode::UNAVAILABLE, e.what());  // another writer holds the lock: retry later
      case registry::StorageError::Cause::kFull:
        spdlog::error("{}: {}", rpc, e.what());
        return status(StatusCode::RESOURCE_EXHAUSTED, e.what());
      case registry::StorageError::Cause::kFailure:
        break;
    }
    spdlog::error("{}: {}", rpc, e.what());
    return status(StatusCode::INTERNAL, e.what());
  } catch (const UnauthenticatedError& e) {
    return status(StatusCode::UNAUTHENTICATED, e.what());  // Authenticator::identify logged it with the peer
  } catch (const PermissionDeniedError& e) {
    spdlog::warn("{}: {}", rpc, e.what());
    return status(StatusCode::PERMISSION_DENIED, e.what());
  } catch (const RecordingError& e) {
    return status(StatusCode::INVALID_ARGUMENT, e.what());
  } catch (const InvalidArgument& e) {
    return status(StatusCode::INVALID_ARGUMENT, e.what());
  } catch (const std::exception& e) {
    spdlog::error("{}: {}", rpc, e.what());
    return status(StatusCode::INTERNAL, e.what());
  } catch (...) {
    spdlog::error("{}: unknown exception", rpc);
    return status(StatusCode::INTERNAL, std::string(rpc) + ": unknown error");
  }
}

}  // namespace cep::rpc
