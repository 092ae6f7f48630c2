// cep-robotd — the robot-side daemon: streams a robot's frames to cep-server, applies each
// verdict's reaction, and stops the robot when the server goes quiet (docs/robotd.md).
#include <CLI/CLI.hpp>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "cep/core/error.hpp"
#include "cep/io/recording_file.hpp"
#include "cep/robotd/replay_robot.hpp"
#include "cep/robotd/robot_daemon.hpp"
#include "cep/rpc/auth.hpp"
#include "cep/sim/scenario.hpp"
#include "cep/sim/twin.hpp"
#include "twin_session.hpp"

namespace {

namespace rd = cep::robotd;

std::atomic<bool> g_stop{false};
extern "C" void onSignal(int) { g_stop.store(true); }

struct RunOptions {
  std::string twin, replay, json_out, record_out, token_file = "default", token_name, view = "auto";
  double deadline_ms = 20.0;
  bool no_reconnect = false;
  bool task_given = false;
  rd::DaemonOptions daemon;
};

std::string line(const rd::DaemonStatus& s) {
  char buf[256];
  const std::string progress = s.progress ? std::to_string(static_cast<int>(*s.progress * 100.0 + 0.5)) + " %" : "-";
  std::snprintf(buf, sizeof(buf), "t %7.2f s | %-9s | %-15s | %-9s | policy %-10s | model %lld | latency %5.2f ms | task %s",
                s.robot_t, std::string(rd::toString(s.link)).c_str(), std::string(cep::toString(s.label)).c_str(),
                std::string(cep::toString(s.reaction)).c_str(), std::string(cep::toString(s.policy)).c_str(),
                static_cast<long long>(s.model_version), s.last_latency_us / 1000.0, progress.c_str());
  return buf;
}

// The terminal view: one line updated in place on a TTY, a plain line per second (and per
// change of link, label or reaction) otherwise. Runs on its own thread; the daemon never waits for it.
class View {
 public:
  View(const rd::RobotDaemon& daemon, const std::string& mode) : daemon_(daemon) {
    tty_ = mode == "line" || (mode == "auto" && isatty(STDERR_FILENO));
    quiet_ = mode == "none";
    if (!quiet_) thread_ = std::thread([this] { loop(); });
  }
  ~View() {
    done_.store(true);
    if (thread_.joinable()) thread_.join();
    if (tty_) std::cerr << "\n";
  }

 private:
  void loop() {
    auto last_plain = std::chrono::steady_clock::now();
    rd::DaemonStatus previous;
    while (!done_.load()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      const rd::DaemonStatus s = daemon_.status();
      if (s.note != previous.note && !s.note.empty()) std::cerr << (tty_ ? "\r\033[K" : "") << "robotd: " << s.note << "\n";
      if (tty_) {
        std::cerr << "\r\033[K" << line(s) << std::flush;
      } else {
        const auto now = std::chrono::steady_clock::now();
        if (now - last_plain >= std::chrono::seconds(1) || s.link != previous.link || s.label != previous.label ||
            s.reaction != previous.reaction) {
          std::cerr << line(s) << "\n";
          last_plain = now;
        }
      }
      previous = s;
    }
  }
  const rd::RobotDaemon& daemon_;
  bool tty_ = false, quiet_ = false;
  std::atomic<bool> done_{false};
  std::thread thread_;
};

nlohmann::json summaryJson(const rd::DaemonSummary& s, const std::string& source) {
  nlohmann::json j;
  j["source"] = source;
  j["mode"] = s.mode;
  j["completed"] = s.completed;
  j["progress"] = s.progress ? nlohmann::json(*s.progress) : nlohmann::json(nullptr);
  j["stopped_by"] = s.stopped_by;
  j["robot_time_s"] = s.robot_time_s;
  j["wall_s"] = s.wall_s;
  j["frames"] = s.frames;
  j["sent"] = s.sent;
  j["not_sent"] = s.not_sent;
  j["verdicts"] = s.verdicts;
  j["verdict_errors"] = s.verdict_errors;
  j["links_opened"] = s.links_opened;
  j["resumes"] = s.resumes;
  j["latency_p50_us"] = rd::percentile(s.latency_us, 50);
  j["latency_p99_us"] = rd::percentile(s.latency_us, 99);
  j["latency_max_us"] = rd::percentile(s.latency_us, 100);
  j["model_versions"] = s.model_versions;
  auto& stops = j["fail_safe_stops"] = nlohmann::json::array();
  for (const auto& f : s.fail_safe_stops) stops.push_back({{"robot_t", f.robot_t}, {"wall_s", f.wall_s}, {"unix_ms", f.unix_ms}, {"reason", f.reason}});
  auto& reactions = j["reactions"] = nlohmann::json::array();
  for (const auto& r : s.reactions) {
    reactions.push_back({{"robot_t", r.robot_t}, {"reaction", cep::toString(r.reaction)}, {"label", cep::toString(r.label)},
                         {"fail_safe", r.fail_safe}});
  }
  return j;
}

void printSummary(const rd::DaemonSummary& s, std::ostream& out) {
  char buf[512];
  std::snprintf(buf, sizeof(buf),
                "%s run: %s after %.2f s robot time (%.2f s wall), task progress %s; %llu frames, %llu sent, %llu not sent, %llu verdicts; "
                "frame -> verdict p50 %.2f ms, p99 %.2f ms, max %.2f ms; %zu fail-safe stops, %llu links opened\n",
                s.mode.c_str(), s.completed ? "the robot finished its run" : ("ended: " + s.stopped_by).c_str(),
                s.robot_time_s, s.wall_s,
                s.progress ? (std::to_string(static_cast<int>(*s.progress * 100.0 + 0.5)) + " %").c_str() : "unknown",
                static_cast<unsigned long long>(s.frames), static_cast<unsigned long long>(s.sent),
                static_cast<unsigned long long>(s.not_sent), static_cast<unsigned long long>(s.verdicts),
                rd::percentile(s.latency_us, 50) / 1000.0, rd::percentile(s.latency_us, 99) / 1000.0,
                rd::percentile(s.latency_us, 100) / 1000.0, s.fail_safe_stops.size(),
                static_cast<unsigned long long>(s.links_opened));
  out << buf;
  for (const auto& f : s.fail_safe_stops) {
    std::snprintf(buf, sizeof(buf), "  fail-safe stop at t = %.3f s: %s\n", f.robot_t, f.reason.c_str());
    out << buf;
  }
}

int runCommand(RunOptions& o) {
  if (o.twin.empty() == o.replay.empty()) throw cep::InvalidArgument("run: give exactly one of --twin SCENARIO.json or --replay R.csv");
  o.daemon.deadline = std::chrono::microseconds(static_cast<long long>(o.deadline_ms * 1000.0));
  o.daemon.reconnect = !o.no_reconnect;
  const std::filesystem::path token_path =
      o.token_file == "default" ? cep::rpc::defaultTokenFile("var/cep.db") : std::filesystem::path(o.token_file);
  if (o.token_file != "none" && (o.token_file != "default" || std::filesystem::exists(token_path))) {
    o.daemon.link.token = cep::rpc::readClientToken(token_path, o.token_name);
  }

  std::unique_ptr<cep::RobotInterface> robot;
  std::unique_ptr<cep::robotd::cli::TwinSession> twin;
  std::string source;
  if (!o.twin.empty()) {
    twin = std::make_unique<cep::robotd::cli::TwinSession>(cep::sim::loadScenario(o.twin));
    source = "twin " + o.twin;
    if (!o.task_given) o.daemon.task = twin->task();
  } else {
    robot = std::make_unique<rd::ReplayRobot>(cep::io::readRecordingFile(o.replay));
    source = "replay " + o.replay;
  }
  cep::RobotInterface& r = twin ? static_cast<cep::RobotInterface&>(*twin) : *robot;
  rd::RobotDaemon daemon(r, o.daemon);
  std::thread watcher([&] {
    while (!g_stop.load()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    daemon.requestStop();
  });
  rd::DaemonSummary summary;
  try {
    View view(daemon, o.view);
    summary = daemon.run();
  } catch (...) {
    g_stop.store(true);
    watcher.join();
    throw;
  }
  g_stop.store(true);
  watcher.join();
  std::cout << source << ": ";
  printSummary(summary, std::cout);
  nlohmann::json j = summaryJson(summary, source);
  if (twin) {
    twin->printContacts(summary, std::cout);
    j["contacts"] = twin->contactsJson(summary);
    if (!o.record_out.empty()) cep::io::writeRecordingFile(twin->recording(), o.record_out);
  }
  if (!o.json_out.empty()) {
    std::ofstream f(o.json_out, std::ios::trunc);
    f << j.dump(2) << "\n";
    if (!f) throw cep::Error("cannot write " + o.json_out);
  }
  return summary.completed || summary.stopped_by == "stop requested" ? 0 : 3;
}

void addRun(CLI::App& app, RunOptions& o) {
  CLI::App* run = app.add_subcommand("run", "Stream a robot to cep-server and apply its reactions");
  run->add_option("--twin", o.twin, "Run this scenario on the MuJoCo twin in closed loop");
  run->add_option("--replay", o.replay, "Replay this recording (CSV) as the robot");
  run->add_option("--server", o.daemon.link.server, "cep-server's gRPC address")->capture_default_str();
  run->add_option("--robot-id", o.daemon.robot_id, "The robot's name")->capture_default_str();
  run->add_option("--task", o.daemon.task, "The task sent in open (default for --twin: the scenario's; '' = none)")
      ->each([&o](const std::string&) { o.task_given = true; });
  run->add_option("--model-version", o.daemon.model_version, "Pin this model version (0 = follow the active one)");
  run->add_option("--deadline-ms", o.deadline_ms, "A frame's verdict must arrive within this, or the robot stops [ms]")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  run->add_flag("--lockstep", o.daemon.lockstep, "Each frame waits for its verdict (the twin; deadlines in robot time)");
  run->add_option("--speed", o.daemon.speed, "Pace at this multiple of the robot's rate")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  run->add_flag("--no-reconnect", o.no_reconnect, "End the run at the first fail-safe stop instead of reconnecting");
  run->add_option("--token-file", o.token_file,
                  "Token file for a server that requires stream tokens: 'default' = var/cep.token if it exists, 'none', or a path")
      ->capture_default_str();
  run->add_option("--token-name", o.token_name, "Which token of the file ('' = the first)");
  run->add_option("--tls-ca", o.daemon.link.tls.ca, "CA certificate (PEM) of a TLS server");
  run->add_option("--json", o.json_out, "Write the run's summary as JSON here");
  run->add_option("--record", o.record_out, "Write the twin's recording (frames and ground truth) here");
  run->add_option("--view", o.view, "Terminal view: auto, line, log, none")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "line", "log", "none"}));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cep-robotd — the robot-side daemon of CEP: frames to cep-server, reactions to the robot"};
  app.require_subcommand(1);
  RunOptions run;
  addRun(app, run);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "cep-robotd: " << e.what() << "\n";
    return 2;
  }
  spdlog::set_pattern("%Y-%m-%d %H:%M:%S.%e %^%l%$ %v");
  signal(SIGINT, onSignal);
  signal(SIGTERM, onSignal);
  try {
    return runCommand(run);
  } catch (const std::exception& e) {
    std::cerr << "cep-robotd: " << e.what() << "\n";
    return 1;
  }
}
