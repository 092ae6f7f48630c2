// Tests of cep/rpc/status.hpp: every cep error class becomes its gRPC status code, with the
// "cep: " message, and a handler body that returns normally keeps its status.
#include "cep/rpc/status.hpp"

#include <gtest/gtest.h>

#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/registry/registry.hpp"

namespace cep {
namespace {

using grpc::StatusCode;

struct Case {
  std::function<void()> raise;
  StatusCode code;
};

TEST(Status, CodesAreNamedAsGrpcSpellsThem) {
  EXPECT_EQ(rpc::statusCodeName(grpc::StatusCode::OK), "OK");
  EXPECT_EQ(rpc::statusCodeName(grpc::StatusCode::NOT_FOUND), "NOT_FOUND");
  EXPECT_EQ(rpc::statusCodeName(grpc::StatusCode::FAILED_PRECONDITION), "FAILED_PRECONDITION");
  EXPECT_EQ(rpc::statusCodeName(grpc::StatusCode::UNAVAILABLE), "UNAVAILABLE");
  EXPECT_EQ(rpc::statusCodeName(grpc::StatusCode::UNAUTHENTICATED), "UNAUTHENTICATED");
  EXPECT_EQ(rpc::statusCodeName(static_cast<grpc::StatusCode>(99)), "UNKNOWN");
}

TEST(Status, EachErrorClassHasItsCode) {
  using registry::StorageError;
  const std::vector<Case> cases = {
      {[] { throw registry::AbandonedError("the client gave up"); }, StatusCode::DEADLINE_EXCEEDED},
      {[] { throw registry::NotFoundError("no model version 9"); }, StatusCode::NOT_FOUND},
      {[] { throw registry::AlreadyExistsError("name taken"); }, StatusCode::ALREADY_EXISTS},
      {[] { throw registry::ConflictError("already active"); }, StatusCode::FAILED_PRECONDITION},
      {[] { throw registry::DataCorruptionError("bad sha256"); }, StatusCode::DATA_LOSS},
      {[] { throw StorageError("locked", StorageError::Cause::kBusy); }, StatusCode::UNAVAILABLE},
      {[] { throw StorageError("disk full", StorageError::Cause::kFull); }, StatusCode::RESOURCE_EXHAUSTED},
      {[] { throw StorageError("io", StorageError::Cause::kFailure); }, StatusCode::INTERNAL},
      {[] { throw rpc::UnauthenticatedError("no token"); }, StatusCode::UNAUTHENTICATED},
      {[] { throw rpc::PermissionDeniedError("not an operator"); }, StatusCode::PERMISSION_DENIED},
      {[] { throw RecordingError("r.csv", 3, "not a number"); }, StatusCode::INVALID_ARGUMENT},
      {[] { throw InvalidArgument("poll_ms must be >= 1"); }, StatusCode::INVALID_ARGUMENT},
      {[] { throw std::runtime_error("boom"); }, StatusCode::INTERNAL},
      {[] { throw 42; }, StatusCode::INTERNAL},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const grpc::Status s = rpc::guarded("Test", [&]() -> grpc::Status {
      cases[i].raise();
      return grpc::Status::OK;
    });
    EXPECT_EQ(s.error_code(), cases[i].code) << "case " << i << ": " << s.error_message();
    EXPECT_EQ(s.error_message().rfind("cep: ", 0), 0U) << "case " << i << ": " << s.error_message();
  }
}

TEST(Status, KeepsTheMessageAndItsPrefixOnce) {
  const grpc::Status s = rpc::guarded("Test", []() -> grpc::Status { throw registry::NotFoundError("no job 7"); });
  EXPECT_EQ(s.error_message(), "cep: no job 7");
  EXPECT_EQ(rpc::status(StatusCode::UNAVAILABLE, "shutting down").error_message(), "cep: shutting down");
  EXPECT_EQ(rpc::status(StatusCode::UNAVAILABLE, "cep: shutting down").error_message(), "cep: shutting down");
  const grpc::Status unknown = rpc::guarded("ListJobs", []() -> grpc::Status { throw 1; });
  EXPECT_EQ(unknown.error_message(), "cep: ListJobs: unknown error");
}

TEST(Status, ABodyThatReturnsKeepsItsStatus) {
  EXPECT_TRUE(rpc::guarded("Test", [] { return grpc::Status::OK; }).ok());
  const grpc::Status own = rpc::guarded("Test", [] { return rpc::status(StatusCode::CANCELLED, "client left"); });
  EXPECT_EQ(own.error_code(), StatusCode::CANCELLED);
}

}  // namespace
}  // namespace cep
