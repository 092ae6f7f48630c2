// cep-load — the load generator of the classifier server: K simulated robots stream recorded
// frames to a cep.v1.Monitor service at a fixed rate; the frame → verdict latency is measured
// at the client and written as JSON (docs/performance.md, "Load generator").
#include <sched.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <exception>
#include <fstream>
#include <iterator>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/io/dataset_directory.hpp"
#include "cep/io/recording_file.hpp"
#include "latency_stats.hpp"
#include "load_run.hpp"

namespace {

using cep::load::LoadOptions;
using cep::load::LoadResult;
using nlohmann::json;

constexpr const char* kThreadsHelp =
    "Threads: 3 whatever K: a pacer that sleeps until each batch is due and starts its write, a\n"
    "completion thread that takes every stream's completions from one gRPC completion queue\n"
    "(stamping each verdict's arrival, starting the next read or write), and the main thread\n"
    "(progress, deadlines); gRPC adds a few of its own. Asynchronous calls, so a stream the\n"
    "server delays never blocks another. Each robot has its own TCP connection. --cpus pins the\n"
    "whole process, gRPC's threads included.";

struct CliOptions {
  LoadOptions load;
  std::string recordings = CEP_SAMPLES_DIR;
  std::string token_file;
  std::string cpus;
  std::string json_out;
};

/// "1", "0,1", "0-3": the CPU numbers; throws InvalidArgument quoting the list otherwise.
std::vector<int> parseCpuList(const std::string& list) {
  std::vector<int> cpus;
  std::stringstream in(list);
  std::string part;
  const auto bad = [&] { return cep::InvalidArgument("--cpus '" + list + "' is not a CPU list such as 1 or 0,1 or 0-1"); };
  while (std::getline(in, part, ',')) {
    std::size_t end_first = 0, end_last = 0;
    try {
      const auto dash = part.find('-');
      const int first = std::stoi(part.substr(0, dash), &end_first);
      const int last = dash == std::string::npos ? first : std::stoi(part.substr(dash + 1), &end_last);
      if (end_first != (dash == std::string::npos ? part.size() : dash) || first < 0 || last < first || last >= CPU_SETSIZE) {
        throw bad();
      }
      for (int c = first; c <= last; ++c) cpus.push_back(c);
    } catch (const std::logic_error&) {
      throw bad();
    }
  }
  if (cpus.empty()) throw bad();
  return cpus;
}

/// Pins this process (and every thread it starts afterwards, gRPC's included) to `cpus`.
void pinTo(const std::vector<int>& cpus, const std::string& list) {
  cpu_set_t set;
  CPU_ZERO(&set);
  for (const int c : cpus) CPU_SET(c, &set);
  if (::sched_setaffinity(0, sizeof set, &set) != 0) {
    throw cep::Error("--cpus '" + list + "': sched_setaffinity failed: " + std::strerror(errno));
  }
}

std::string readToken(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw cep::Error("--token-file '" + path + "' cannot be read");
  std::string token((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto first = token.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) throw cep::Error("--token-file '" + path + "' is empty");
  return token.substr(first, token.find_last_not_of(" \t\r\n") - first + 1);
}

/// The first min(robots, n) recordings of `dir` (robot i replays recording i mod that count).
std::vector<cep::load::ReplaySource> loadSources(const std::string& dir, std::size_t robots) {
  const cep::io::DatasetDirectory listing = cep::io::listDatasetDirectory(dir);
  std::vector<cep::load::ReplaySource> sources;
  for (std::size_t i = 0; i < listing.recordings.size() && i < robots; ++i) {
    const auto& entry = listing.recordings[i];
    sources.push_back(cep::load::makeReplaySource(cep::io::readRecordingFile(entry.path), entry.file));
  }
  return sources;
}

json robotJson(cep::load::RobotResult& r) {
  json j = {{"robot_id", r.robot_id},
            {"recording", r.recording},
            {"frames_sent", r.frames_sent},
            {"verdicts", r.verdicts},
            {"late_frames", r.late_frames},
            {"verdict_errors", r.verdict_errors},
            {"sequence_errors", r.sequence_errors},
            {"server_dropped_before", r.server_dropped_before},
            {"model_switches", r.model_switches},
            {"closed", r.closed},
            {"status", r.status}};
  std::vector<std::int64_t> copy = r.latency_ns;
  const auto s = cep::load::summarize(copy);
  j["p50_us"] = s.p50_us;
  j["p99_us"] = s.p99_us;
  j["max_us"] = s.max_us;
  return j;
}

json reportJson(const CliOptions& cli, const std::vector<int>& cpus, LoadResult& result) {
  const LoadOptions& o = cli.load;
  std::uint64_t sent = 0, verdicts = 0, late = 0, verdict_errors = 0, sequence_errors = 0, server_dropped = 0;
  std::uint64_t stream_errors = 0, switches = 0;
  std::vector<std::int64_t> all;
  json robots = json::array();
  for (auto& r : result.robots) {
    sent += r.frames_sent;
    verdicts += r.verdicts;
    late += r.late_frames;
    verdict_errors += r.verdict_errors;
    sequence_errors += r.sequence_errors;
    server_dropped += r.server_dropped_before;
    switches += r.model_switches;
    stream_errors += r.status_ok ? 0 : 1;
    all.insert(all.end(), r.latency_ns.begin(), r.latency_ns.end());
    robots.push_back(robotJson(r));
  }
  const auto s = cep::load::summarize(all);
  const std::uint64_t without_verdict = sent > verdicts ? sent - verdicts : 0;
  json j = {{"server", o.server}, {"robots", o.robots}, {"rate_hz", o.rate_hz},
            {"stream_rate_hz", o.stream_rate_hz > 0.0 ? o.stream_rate_hz : o.rate_hz},
            {"seconds", o.seconds}, {"batch", o.batch}, {"phase_groups", std::min(o.phase_groups, o.robots)}, {"task", o.task}, {"recordings", cli.recordings},
            {"frames_sent", sent}, {"verdicts", verdicts}, {"dropped", without_verdict + server_dropped},
            {"frames_without_verdict", without_verdict}, {"server_dropped_before", server_dropped},
            {"late_frames", late}, {"errors", verdict_errors + sequence_errors + stream_errors},
            {"verdict_errors", verdict_errors}, {"sequence_errors", sequence_errors},
            {"stream_errors", stream_errors}, {"model_switches", switches},
            {"p50_us", s.p50_us}, {"p99_us", s.p99_us}, {"p999_us", s.p999_us}, {"max_us", s.max_us},
            {"mean_us", s.mean_us}, {"wall_s", result.wall_s}, {"cancelled_at_deadline", result.cancelled_at_deadline},
            {"client_cpu_s", result.client_cpu_s}, {"client_threads", result.client_threads},
            {"process_threads_max", result.process_threads_max}};
  j["server_pid"] = o.server_pid > 0 ? json(o.server_pid) : json(nullptr);
  j["server_cpu_s"] = result.server_cpu_s ? json(*result.server_cpu_s) : json(nullptr);
  j["server_cpu_us_per_frame"] =
      result.server_cpu_s && sent > 0 ? json(*result.server_cpu_s * 1e6 / static_cast<double>(sent)) : json(nullptr);
  j["client_cpu_us_per_frame"] = sent > 0 ? json(result.client_cpu_s * 1e6 / static_cast<double>(sent)) : json(nullptr);
  j["pinned_cpus"] = cpus.empty() ? json(nullptr) : json(cpus);
  j["per_robot"] = std::move(robots);
  return j;
}

void addOptions(CLI::App& app, CliOptions& c) {
  LoadOptions& o = c.load;
  app.add_option("--server", o.server, "HOST:PORT of the Monitor service (cep-server or cep-echo-server)")->required();
  app.add_option("--robots", o.robots, "K: simulated robots, one stream each (load-0 .. load-K-1)")
      ->check(CLI::Range(1, 256))->capture_default_str();
  app.add_option("--rate-hz", o.rate_hz, "R: frames per second per robot [Hz]")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--stream-rate-hz", o.stream_rate_hz,
                 "Sample rate declared in open and used for frame times [Hz] (default: --rate-hz; e.g. 500 for a "
                 "500 Hz model paced at 1 kHz)")->check(CLI::PositiveNumber);
  app.add_option("--seconds", o.seconds, "S: sending time [s]")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--recordings", c.recordings, "Folder of recording CSVs (SPEC §3) to replay, looping")
      ->check(CLI::ExistingDirectory)->capture_default_str();
  app.add_option("--batch", o.batch, "B: frames per FrameBatch message")->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--phase-groups", o.phase_groups,
                 "G: the robots send at G instants spread over each frame period (robot r at (r mod G) / (G R))")
      ->check(CLI::Range(1, 256))->capture_default_str();
  app.add_option("--task", o.task, "Task name sent in open ('' = none)");
  app.add_option("--token-file", c.token_file, "File holding a bearer token for the server")->check(CLI::ExistingFile);
  app.add_option("--server-pid", o.server_pid, "PID of the server: its CPU time over the run goes to the JSON");
  app.add_option("--cpus", c.cpus, "Pin the load generator to these CPUs (sched_setaffinity), e.g. 1 or 0-1");
  app.add_option("--drain-s", o.drain_s, "After the last send, wait this long for the last verdicts [s]")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--open-timeout-s", o.open_timeout_s, "Time to open every stream [s]")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--json", c.json_out, "Write the results here (JSON)")->required();
  app.footer(kThreadsHelp);
}

void printSummary(const json& j) {
  std::cerr << "cep-load: " << j["robots"] << " robots x " << j["rate_hz"] << " Hz x " << j["seconds"] << " s: sent "
            << j["frames_sent"] << ", verdicts " << j["verdicts"] << ", dropped " << j["dropped"] << ", late "
            << j["late_frames"] << ", errors " << j["errors"] << "; latency p50 " << j["p50_us"] << " us, p99 "
            << j["p99_us"] << " us, p99.9 " << j["p999_us"] << " us, max " << j["max_us"] << " us" << std::endl;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cep-load: K simulated robots stream recordings to a cep.v1.Monitor server; frame -> verdict latency"};
  CliOptions cli;
  addOptions(app, cli);
  CLI11_PARSE(app, argc, argv);
  try {
    std::vector<int> cpus;
    if (!cli.cpus.empty()) {
      cpus = parseCpuList(cli.cpus);
      pinTo(cpus, cli.cpus);  // before gRPC starts any thread, so that they inherit the mask
    }
    if (!cli.token_file.empty()) cli.load.token = readToken(cli.token_file);
    const auto sources = loadSources(cli.recordings, cli.load.robots);
    LoadResult result = cep::load::runLoad(cli.load, sources, std::cerr);
    const json report = reportJson(cli, cpus, result);
    std::ofstream out(cli.json_out);
    out << report.dump(2) << "\n";
    if (!out.flush()) throw cep::Error("cannot write --json '" + cli.json_out + "'");
    printSummary(report);
    if (report["stream_errors"].get<std::uint64_t>() > 0) {
      for (const auto& r : result.robots) {
        if (!r.status_ok) std::cerr << "cep-load: server " << cli.load.server << ": stream " << r.robot_id << " ended with " << r.status << "\n";
      }
      return 2;
    }
  } catch (const std::exception& e) {
    std::cerr << "cep-load: " << cep::reason(e) << std::endl;
    return 1;
  }
  return 0;
}
