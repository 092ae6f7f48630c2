#pragma once
/// @file
/// The robot-side daemon: reads frames from a robot (cep::RobotInterface), streams them to
/// cep-server, applies each verdict's reaction to the robot, and stops the robot when the
/// server goes quiet (the fail-safe watchdog). docs/robotd.md describes it.
///
/// Threads: the caller's thread is the control loop (the robot's cycle: read a frame, hand it
/// to the sender, apply the newest verdict, check the watchdog; it never waits on the network
/// except in lock-step mode, and then at most the deadline). A sender thread owns the link:
/// it connects (with exponential backoff), writes frames, and replaces a failed link. The
/// link's reader thread posts verdicts into a mailbox the control loop reads.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "cep/core/robot_interface.hpp"
#include "cep/robotd/monitor_link.hpp"

namespace cep::robotd {

/// How the daemon runs.
struct DaemonOptions {
  LinkOptions link;
  std::string robot_id = "robot-1";
  std::string task;                                  ///< sent in open ("" = none)
  std::int64_t model_version = 0;                    ///< > 0: pin this model version
  std::chrono::microseconds deadline{20000};         ///< a frame's verdict must arrive within this, > 0
  /// Each frame waits for its verdict before the next is read (the twin: deadlines and
  /// latencies then count in robot time as one cycle); false: paced, verdicts applied as they come.
  bool lockstep = false;
  /// The daemon sleeps to the robot's rate (a twin or a replay, whose readFrame() does not
  /// wait); false for a real robot, whose readFrame() waits for its next cycle.
  bool pace = true;
  /// With pace: frames are read at speed × the robot's rate (a replay at a multiple of real
  /// time; frame times and the declared rate stay the robot's). > 0.
  double speed = 1.0;
  std::size_t max_queued_frames = 64;               ///< frames waiting for the sender; more are counted, not queued
  std::chrono::milliseconds backoff_initial{100};    ///< first reconnect delay
  std::chrono::milliseconds backoff_max{2000};       ///< reconnect delays double up to this
  bool reconnect = true;                             ///< reconnect after a fail-safe stop (else the run ends)
};

/// The daemon's view of its link.
enum class LinkState : std::uint8_t {
  kConnecting,  ///< no stream yet (start)
  kMonitored,   ///< the stream is up; verdicts are applied
  kFailSafe,    ///< the stream broke or went quiet: the robot is held, the sender reconnects
};
std::string_view toString(LinkState s) noexcept;

/// A protective stop the daemon commanded on its own.
struct FailSafeStop {
  double robot_t = 0.0;       ///< [s] robot time of the cycle that stopped
  double wall_s = 0.0;        ///< [s] since the run started
  std::int64_t unix_ms = 0;   ///< [ms] wall clock (system_clock), to line it up with other processes
  std::string reason;
};

/// A change of the reaction applied to the robot.
struct AppliedReaction {
  double robot_t = 0.0;       ///< [s]
  Reaction reaction = Reaction::kContinue;
  ContactClass label = ContactClass::kNone;
  bool fail_safe = false;     ///< the daemon's own stop, not a verdict's
};

/// What the terminal view shows; a snapshot the control loop refreshes every cycle.
struct DaemonStatus {
  LinkState link = LinkState::kConnecting;
  double robot_t = 0.0;
  std::optional<double> progress;                 ///< task progress in [0, 1] when the robot knows it
  ContactClass label = ContactClass::kNone;
  Reaction reaction = Reaction::kContinue;
  PolicyState policy = PolicyState::kNominal;
  std::int64_t model_version = 0;
  std::uint32_t last_latency_us = 0;              ///< frame sent → its verdict arrived [µs]
  std::uint64_t frames = 0;
  std::uint64_t not_sent = 0;
  std::string note;                               ///< the last fail-safe reason or link event
};

/// The run's outcome.
struct DaemonSummary {
  std::string mode;                 ///< "paced" or "lock-step"
  bool completed = false;           ///< the robot finished its run (running() became false)
  std::optional<double> progress;   ///< the robot's task progress at the end, if it knows it
  std::string stopped_by;           ///< why the run ended otherwise ("" when completed)
  double robot_time_s = 0.0;
  double wall_s = 0.0;
  std::uint64_t frames = 0;         ///< read from the robot
  std::uint64_t sent = 0;           ///< handed to a live link
  std::uint64_t not_sent = 0;       ///< read while no link could take them (counted, not buffered)
  std::uint64_t verdicts = 0;       ///< received from the server (all links)
  std::uint64_t verdict_errors = 0; ///< verdicts with an error text
  std::uint64_t links_opened = 0;
  std::uint64_t resumes = 0;        ///< operator resumes the server reported
  std::vector<double> latency_us;   ///< frame sent → verdict arrived, per applied verdict [µs]
  std::vector<FailSafeStop> fail_safe_stops;
  std::vector<AppliedReaction> reactions;
  std::vector<std::int64_t> model_versions;  ///< the versions whose verdicts were applied, in order of first use
};

/// Nearest-rank percentile p in [0, 100] of `values` (0 when empty).
double percentile(std::vector<double> values, double p);

class RobotDaemon {
 public:
  /// Throws InvalidArgument for a deadline ≤ 0, an empty robot id or a robot without channels.
  RobotDaemon(RobotInterface& robot, DaemonOptions options);
  ~RobotDaemon();
  RobotDaemon(const RobotDaemon&) = delete;
  RobotDaemon& operator=(const RobotDaemon&) = delete;

  /// Connects (throws LinkError when the first open fails: nothing has moved), then runs the
  /// control loop until the robot finishes, requestStop() is called, or (reconnect off) the
  /// link is lost. The robot is commanded to stop before run() returns unless it completed.
  DaemonSummary run();
  /// Ends run() at the next cycle (any thread, also a signal handler's flag watcher).
  void requestStop() noexcept { stop_requested_.store(true); }
  /// A copy of the current status (any thread).
  DaemonStatus status() const;

 private:
  struct Shared;       // what the control loop, the sender and the link's reader share
  class Sender;        // the sender thread: connects, writes frames, replaces a failed link
  class ControlLoop;   // the caller's thread: the robot's cycle
  RobotInterface& robot_;
  DaemonOptions options_;
  std::atomic<bool> stop_requested_{false};
  std::unique_ptr<Shared> shared_;
};

}  // namespace cep::robotd
