// cep-server: the classifier server (docs/server.md).
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <iostream>

#include "cep/rpc/auth.hpp"
#include "cep/server/classifier_server.hpp"

int main(int argc, char** argv) {
  cep::server::ClassifierServer::Options o;
  CLI::App app{"cep-server: classifies every frame of every robot stream with the registry's active model "
               "(cep.v1.Monitor over gRPC; Prometheus metrics over HTTP)"};
  app.add_option("--registry", o.registry, "Registry file (created if missing)")->capture_default_str();
  app.add_option("--listen", o.listen, "gRPC address HOST:PORT (port 0: any free port)")->capture_default_str();
  app.add_option("--http", o.http, "HTTP address of /metrics HOST:PORT ('' = none)")->capture_default_str();
  app.add_option("--poll-ms", o.poll_ms, "How often the registry's active model is checked [ms]")
      ->capture_default_str()
      ->check(CLI::Range(1, 60000));
  app.add_option("--max-sessions", o.max_sessions, "Live robot streams at once")->capture_default_str();
  app.add_option("--max-batch-frames", o.max_batch_frames, "Frames per FrameBatch")->capture_default_str();
  app.add_option("--max-queued-responses", o.max_queued_responses,
                 "Responses buffered for a client that does not read before its stream ends")
      ->capture_default_str();
  app.add_option("--stalled-stream-ms", o.stalled_stream_ms,
                 "A stream ended for not reading its verdicts is cancelled after this long [ms]")
      ->capture_default_str();
  app.add_option("--shutdown-grace-ms", o.shutdown_grace_ms, "Drain time on SIGTERM [ms]")->capture_default_str();
  app.add_flag("--trainer", o.trainer, "Also serve cep.v1.Trainer (uploads and training jobs run in this process)");
  app.add_option("--min-grouped-recall", o.min_grouped_recall,
                 "Quality gate of the models --trainer jobs publish: grouped-CV mean recall in [0, 1]")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  std::string token_file = "default";
  app.add_option("--token-file", token_file,
                 "Token file of the admin calls: 'default' = cep.token beside the registry, created on first "
                 "start (mode 0600); 'none' = no tokens (admin calls open, loopback only)")
      ->capture_default_str();
  app.add_flag("--require-stream-token", o.auth.require_token_for_streams,
               "Stream, Watch and ListSessions need a token too");
  app.add_option("--tls-cert", o.tls.cert, "Server certificate (PEM); with --tls-key: TLS on the gRPC port");
  app.add_option("--tls-key", o.tls.key, "Server private key (PEM)");
  app.add_option("--tls-client-ca", o.tls.client_ca, "CA (PEM) that signs client certificates: mutual TLS");
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, off")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::from_str(log_level));
  try {
    if (token_file == "default") {
      const auto path = cep::rpc::defaultTokenFile(o.registry);
      if (cep::rpc::ensureTokenFile(path)) {
        std::cout << "cep-server: created the token file " << path.string()
                  << " (mode 0600): admin calls send its token (authorization: Bearer)" << std::endl;
      }
      o.auth.token_file = path;
    } else if (token_file != "none") {
      o.auth.token_file = token_file;
    }
  } catch (const std::exception& e) {
    spdlog::error("cep-server: {}", e.what());
    return 1;
  }
  return cep::server::runServer(o);
}
