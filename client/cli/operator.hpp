#pragma once
// The operator's commands of `cep`, over gRPC against cep-server (or cep-trainer serve):
// models list|activate|rollback, sessions, resume. docs/robotd.md ("The operator's commands").

#include <cstdint>
#include <ostream>
#include <string>

namespace cep::cli {

/// Where and as whom.
struct OperatorOptions {
  std::string server = "127.0.0.1:50051";
  /// Bearer token file: "default" = var/cep.token if it exists (the embedded default), "none",
  /// or a path; the first token in it is sent unless token_name says which.
  std::string token_file = "default";
  std::string token_name;
  std::string tls_ca;     ///< CA (PEM) of a TLS server; "" = plaintext
  double timeout_s = 10;  ///< deadline of each call [s]
};

/// One line per model: version, status, method, creation time, hold reason.
int runModelsList(const OperatorOptions& o, std::ostream& out);
/// Activates `version` (the admin token is needed when the server has a token file).
int runModelsActivate(const OperatorOptions& o, std::int64_t version, const std::string& reason, bool force,
                      std::ostream& out);
/// Rolls back to the model active before the current one.
int runModelsRollback(const OperatorOptions& o, const std::string& reason, std::ostream& out);
/// One line per live session: robot, task, model, frames, rate, policy state, last verdict.
int runSessions(const OperatorOptions& o, std::ostream& out);
/// An operator's resume of `robot` (Monitor.Resume).
int runResume(const OperatorOptions& o, const std::string& robot, const std::string& reason, std::ostream& out);

}  // namespace cep::cli
