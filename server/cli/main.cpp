// cep-server: the classifier server (docs/server.md).
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <iostream>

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
  app.add_option("--shutdown-grace-ms", o.shutdown_grace_ms, "Drain time on SIGTERM [ms]")->capture_default_str();
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, off")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::from_str(log_level));
  return cep::server::runServer(o);
}
