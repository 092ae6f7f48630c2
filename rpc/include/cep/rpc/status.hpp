#pragma once
/// @file
/// The one place where cep exceptions become gRPC statuses. Handlers of every CEP service call
/// the registry and the core without checking ids first and let their typed errors reach
/// guarded(), which answers with the status code of the error's class and a "cep: ..." message.

#include <grpcpp/support/status.h>

#include <string>
#include <string_view>

#include "cep/core/error.hpp"

namespace cep::rpc {

/// The caller presented no credential, or a wrong one, for a call that needs one
/// (UNAUTHENTICATED). The message never repeats the credential.
class UnauthenticatedError : public Error {
 public:
  using Error::Error;
};

/// The caller is known but may not make this call (PERMISSION_DENIED).
class PermissionDeniedError : public Error {
 public:
  using Error::Error;
};

/// The name of a status code as gRPC spells it ("NOT_FOUND", "UNAVAILABLE", ...), for the
/// messages clients print; "UNKNOWN" for a number gRPC does not define.
std::string_view statusCodeName(grpc::StatusCode code) noexcept;

/// A status with `message` prefixed "cep: " (unless it already is).
grpc::Status status(grpc::StatusCode code, const std::string& message);

/// The status of the exception being handled (call it from a catch block only):
/// registry::AbandonedError -> DEADLINE_EXCEEDED, NotFoundError -> NOT_FOUND,
/// AlreadyExistsError -> ALREADY_EXISTS, ConflictError -> FAILED_PRECONDITION,
/// DataCorruptionError -> DATA_LOSS, StorageError -> UNAVAILABLE (busy), RESOURCE_EXHAUSTED
/// (disk full) or INTERNAL, RecordingError and InvalidArgument -> INVALID_ARGUMENT,
/// UnauthenticatedError -> UNAUTHENTICATED, PermissionDeniedError -> PERMISSION_DENIED, anything
/// else -> INTERNAL. Server-side faults (corruption, storage, unknown) are logged with `rpc`,
/// the name of the call.
grpc::Status currentErrorStatus(std::string_view rpc) noexcept;

/// Runs a handler body returning a grpc::Status; an exception becomes currentErrorStatus(rpc).
template <class Body>
grpc::Status guarded(std::string_view rpc, Body&& body) noexcept {
  try {
    return body();
  } catch (...) {
    return currentErrorStatus(rpc);
  }
}

}  // namespace cep::rpc
