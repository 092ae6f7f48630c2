#pragma once
/// @file
/// One robot's stream to the classifier server (cep.v1.Monitor/Stream), as the robot daemon
/// uses it: open, send frames, receive verdicts on a thread of its own, resume, close. The
/// public types carry no generated code.

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "cep/core/contact_class.hpp"
#include "cep/core/error.hpp"
#include "cep/core/frame.hpp"
#include "cep/core/reaction_policy.hpp"
#include "cep/rpc/tls.hpp"

namespace cep::robotd {

/// The link could not be opened or broke: the message names the server, the gRPC status and
/// the server's text.
class LinkError : public Error {
 public:
  using Error::Error;
};

/// Where and how to connect.
struct LinkOptions {
  std::string server = "127.0.0.1:50051";         ///< HOST:PORT of cep-server
  std::string token;                              ///< bearer token ("" = none)
  rpc::ClientTlsOptions tls;                      ///< empty = plaintext
  std::chrono::milliseconds open_timeout{3000};  ///< connect + open → opened
};

/// What the daemon opens a stream with (cep.v1.OpenStream).
struct StreamSpec {
  std::string robot_id;
  std::string task;                 ///< "" = none (DBM and HYBRID need one)
  ChannelSet channels;              ///< the robot's channels; frames are sent in their canonical column order
  double sample_rate_hz = 0.0;      ///< [Hz]
  std::int64_t model_version = 0;   ///< > 0: pin; 0: follow the active model
  bool start_stopped = false;       ///< the session's policy starts Stopped (after a fail-safe stop)
  std::string start_stopped_reason; ///< why, for the server's log
};

/// The server's `opened`.
struct Opened {
  std::string session_id;
  std::int64_t model_version = 0;
  std::string method;                 ///< tbm, dbm, hybrid
  std::uint32_t window_length = 0;    ///< [samples]
  std::uint32_t max_batch_frames = 0;
  std::string reference_name;         ///< the task reference (DBM/HYBRID)
  PolicyState policy_state = PolicyState::kNominal;  ///< the policy's state at open
};

/// One verdict as the daemon applies it.
struct LinkVerdict {
  std::uint64_t seq = 0;
  double t = 0.0;                          ///< [s] the frame's time
  ContactClass label = ContactClass::kNone;
  bool detected = false;
  ReactionCommand command;
  PolicyState policy_state = PolicyState::kNominal;
  std::int64_t model_version = 0;
  std::uint32_t compute_us = 0;            ///< [µs] server time for the frame
  std::string error;                       ///< non-empty: the server rejected the frame
};

/// Called on the link's reader thread; must return quickly and not call back into the link.
struct LinkCallbacks {
  std::function<void(const LinkVerdict&, std::chrono::steady_clock::time_point arrived)> verdict;
  std::function<void(PolicyState before)> resumed;
  std::function<void(std::int64_t from, std::int64_t to)> model_switched;
  /// The stream ended (once): OK after close(), else why (server, status, text).
  std::function<void(bool ok, const std::string& why)> ended;
};

/// A live stream. Construction connects and opens; the reader thread delivers responses to
/// the callbacks until the stream ends. send(), resume() and close() are for one thread at a
/// time (the daemon's sender); cancel() may be called from any thread.
class MonitorLink {
 public:
  /// Connects, sends `open` and waits up to options.open_timeout for `opened`. Throws LinkError
  /// (the server, the gRPC status code and the server's message) when the server is
  /// unreachable, refuses the open or does not answer in time; InvalidArgument for a spec
  /// without channels or rate.
  MonitorLink(const LinkOptions& options, const StreamSpec& spec, LinkCallbacks callbacks);
  /// Cancels the stream if it is still open and joins the reader thread.
  ~MonitorLink();
  MonitorLink(const MonitorLink&) = delete;
  MonitorLink& operator=(const MonitorLink&) = delete;

  const Opened& opened() const noexcept;
  /// Values per frame (the channels' column count).
  std::size_t columns() const noexcept;

  /// Sends frames[i] with sequence number first_seq + i in one message. Blocks while gRPC's
  /// flow control holds the message (a server that stopped reading); false once the stream
  /// is broken or cancelled.
  bool send(std::span<const Frame> frames, std::uint64_t first_seq);
  /// Asks the server to resume the session's policy (an operator's resume). False if broken.
  bool resume(std::string_view reason);
  /// Sends `close`, half-closes and waits up to `wait` for the server to end the stream.
  void close(std::chrono::milliseconds wait = std::chrono::milliseconds(2000));
  /// Cancels the stream now: a blocked send() returns false, the reader thread ends.
  void cancel() noexcept;
  /// The stream has ended or was cancelled.
  bool broken() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cep::robotd
