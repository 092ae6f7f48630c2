#pragma once
/// @file
/// One run of the load generator: K robots, each its own cep.v1.Monitor/Stream over its own
/// connection, replaying recordings at a fixed rate against an absolute schedule, measuring
/// frame → verdict latency at the client.
///
/// Threads: three, whatever K. The robots' calls use gRPC's asynchronous API on one completion
/// queue: a pacer thread sleeps until each batch is due and starts its write; a completion
/// thread drains the queue (writes done, verdicts arrived: it stamps their arrival) and starts
/// the next read or the next write; the calling thread opens the streams, prints progress and
/// enforces the deadlines. One thread per stream would cost a context switch per frame per
/// thread, which on a 2-core machine is most of a core at K = 8; with one completion thread the
/// work of many streams shares each wake-up. A stream the server delays never blocks the others:
/// no call waits for another (each has at most one write and one read outstanding).

#include <cstddef>
#include <cstdint>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "replay_source.hpp"

namespace cep::load {

/// The server cannot be reached, a stream cannot be opened, or the server did not answer `open`
/// in time. The message names the server address, the robot, the gRPC status code and message.
class LoadError : public Error {
 public:
  using Error::Error;
};

/// What to run.
struct LoadOptions {
  std::string server;             ///< HOST:PORT of the Monitor service
  std::size_t robots = 1;         ///< K, streams load-0 .. load-(K-1)
  double rate_hz = 1000.0;        ///< [Hz] frames per second per robot (the pacing)
  double stream_rate_hz = 0.0;    ///< [Hz] sample rate declared in `open` and used for t; 0 = rate_hz
  double seconds = 10.0;          ///< [s] sending time; frames due before it are sent
  std::size_t batch = 1;          ///< frames per FrameBatch
  std::size_t phase_groups = 8;   ///< the robots' distinct send instants per frame period (PacingSchedule)
  std::string task;               ///< OpenStream.task
  std::string token;              ///< bearer token sent as `authorization` metadata; empty = none
  double open_timeout_s = 10.0;   ///< [s] to connect and get `opened` on every stream
  double drain_s = 2.0;           ///< [s] after the last send to wait for the last verdicts
  int server_pid = 0;             ///< > 0: measure this process's CPU time (/proc/PID/stat) over the run
};

/// What one robot's stream did.
struct RobotResult {
  std::string robot_id;
  std::string recording;              ///< the source it replayed
  std::uint64_t frames_sent = 0;
  std::uint64_t verdicts = 0;
  std::uint64_t late_frames = 0;      ///< frames of batches sent one frame period or more after due
  std::uint64_t verdict_errors = 0;   ///< verdicts with a non-empty error
  std::uint64_t sequence_errors = 0;  ///< verdicts whose seq is not the frame's, batches of the wrong size
  std::uint64_t server_dropped_before = 0;  ///< sum of Verdict.dropped_before
  std::uint64_t model_switches = 0;
  bool closed = false;                ///< the server answered `close` with `closed`
  bool status_ok = false;             ///< the stream ended with OK
  std::string status;                 ///< "OK" or "CODE: message" of the stream's end
  std::vector<std::int64_t> latency_ns;  ///< [ns] one per verdict received, in frame order
};

/// What the run did.
struct LoadResult {
  std::vector<RobotResult> robots;
  double wall_s = 0.0;                    ///< [s] first due send to the end of the drain
  double client_cpu_s = 0.0;              ///< [s] this process's user + system CPU over the run
  std::optional<double> server_cpu_s;     ///< [s] the server's, with LoadOptions::server_pid
  std::size_t client_threads = 0;         ///< threads the load generator runs (3: main, pacer, completions)
  std::size_t process_threads_max = 0;    ///< most threads of this process seen (gRPC's own included)
  bool cancelled_at_deadline = false;     ///< some stream was still open at the drain deadline
};

/// Runs the load: opens every stream (all must succeed within open_timeout_s), paces the
/// frames, closes each stream after its last frame, waits up to drain_s for the last verdicts,
/// then cancels what is left. Prints progress to `progress` once per second. `sources` are
/// assigned round-robin (robot i replays sources[i % n]), looping with seq and t increasing.
/// Throws LoadError when a stream cannot be opened, InvalidArgument for bad options.
LoadResult runLoad(const LoadOptions& options, const std::vector<ReplaySource>& sources, std::ostream& progress);

/// "UNAVAILABLE", "INVALID_ARGUMENT", ... for a gRPC status code number.
std::string statusCodeName(int code);

/// [s] user + system CPU time of process `pid` from /proc/PID/stat; nullopt when unreadable.
std::optional<double> processCpuSeconds(int pid);

}  // namespace cep::load
