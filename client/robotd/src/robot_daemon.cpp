#include "cep/robotd/robot_daemon.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <thread>

#include "cep/core/error.hpp"
#include "cep/core/name_rule.hpp"
#include "cep/robotd/watchdog.hpp"

namespace cep::robotd {

using Clock = std::chrono::steady_clock;

std::string_view toString(LinkState s) noexcept {
  switch (s) {
    case LinkState::kConnecting: return "connecting";
    case LinkState::kMonitored: return "monitored";
    case LinkState::kFailSafe: return "fail-safe";
  }
  return "unknown";
}

double percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double rank = std::ceil(p / 100.0 * static_cast<double>(values.size()));
  const std::size_t i = rank < 1.0 ? 0 : static_cast<std::size_t>(rank) - 1;
  return values[std::min(i, values.size() - 1)];
}

namespace {

/// Latencies and reaction changes kept per run at most (the counts go on beyond).
constexpr std::size_t kMaxLatencies = std::size_t{1} << 20;
constexpr std::size_t kMaxReactions = 4096;

struct QueuedFrame {
  Frame frame;
  std::uint64_t seq = 0;
  std::uint64_t generation = 0;
};

ReactionCommand stopCommand() {
  ReactionCommand c;
  c.reaction = Reaction::kStop;
  return c;
}

}  // namespace

/// State shared between the control loop, the sender and the link's reader thread; `mu`
/// guards all of it except the status snapshot (`status_mu`).
struct RobotDaemon::Shared {
  std::mutex mu;
  std::condition_variable sender_cv;   // frames queued, a drop or the close
  std::condition_variable control_cv;  // a verdict, a link up or down
  std::vector<QueuedFrame> queue;      // ring of max_queued_frames
  std::size_t queue_head = 0;
  std::size_t queue_count = 0;

  // The live link (the sender's; the control loop may only cancel it).
  std::shared_ptr<MonitorLink> link;
  std::uint64_t generation = 0;  // of the live link, counted from 1
  bool link_up = false;
  Opened opened;
  std::uint64_t links_opened = 0;
  bool first_failed = false;
  std::string first_error;
  std::string last_connect_error;

  bool drop_requested = false;  // control → sender: replace the link of drop_generation
  std::uint64_t drop_generation = 0;
  std::string drop_reason;
  bool close_requested = false;

  // Mailbox from the reader thread.
  bool has_verdict = false;
  LinkVerdict newest;
  Clock::time_point arrived{};
  std::uint64_t verdict_generation = 0;
  std::uint64_t verdicts = 0;
  std::uint64_t verdict_errors = 0;
  std::uint64_t resumes = 0;
  bool ended = false;
  std::uint64_t ended_generation = 0;
  std::string ended_why;

  mutable std::mutex status_mu;
  DaemonStatus status;

  bool push(const Frame& f, std::uint64_t seq, std::uint64_t of_generation) {
    if (queue_count == queue.size()) return false;
    QueuedFrame& q = queue[(queue_head + queue_count) % queue.size()];
    q.frame = f;
    q.seq = seq;
    q.generation = of_generation;
    ++queue_count;
    return true;
  }
  void clearQueue() { queue_head = queue_count = 0; }
};

RobotDaemon::RobotDaemon(RobotInterface& robot, DaemonOptions options)
    : robot_(robot), options_(std::move(options)), shared_(std::make_unique<Shared>()) {
  if (options_.deadline.count() <= 0) throw InvalidArgument("robotd: the verdict deadline must be > 0");
  if (const std::string problem = nameProblem(options_.robot_id); !problem.empty()) {
    throw InvalidArgument("robotd: robot id '" + quoteExcerpt(options_.robot_id) + "': " + problem);
  }
  if (robot_.channels().columnNames().empty()) throw InvalidArgument("robotd: the robot provides no channels");
  if (!(robot_.sampleRateHz() > 0.0)) throw InvalidArgument("robotd: the robot's sample rate must be > 0 Hz");
  if (!(options_.speed > 0.0) || !std::isfinite(options_.speed)) throw InvalidArgument("robotd: speed must be > 0");
  if (options_.max_queued_frames == 0) throw InvalidArgument("robotd: max_queued_frames must be > 0");
  shared_->queue.resize(options_.max_queued_frames);
}

RobotDaemon::~RobotDaemon() = default;

DaemonStatus RobotDaemon::status() const {
  const std::lock_guard lock(shared_->status_mu);
  return shared_->status;
}

// --- The sender --------------------------------------------------------------------------

class RobotDaemon::Sender {
 public:
  Sender(RobotDaemon& d) : d_(d), s_(*d.shared_), backoff_(d.options_.backoff_initial) {
    batch_.reserve(d.options_.max_queued_frames);
  }

  void loop() {
    for (;;) {
      takeDropRequest();
      if (!link_) {
        if (closing()) break;
        if (next_gen_ > 1 && !d_.options_.reconnect) {
          std::unique_lock lock(s_.mu);
          s_.sender_cv.wait(lock, [&] { return s_.close_requested; });
          break;
        }
        if (!connect()) {
          if (failed_first_) return;
          std::unique_lock lock(s_.mu);
          s_.sender_cv.wait_for(lock, backoff_, [&] { return s_.close_requested; });
          backoff_ = std::min(backoff_ * 2, d_.options_.backoff_max);
        }
        continue;
      }
      if (!sendQueued()) break;
    }
    release();
  }

 private:
  bool closing() {
    const std::lock_guard lock(s_.mu);
    return s_.close_requested;
  }

  // The control loop gave up the live link (a fail-safe stop): cancel it so the next pass
  // reconnects. The link is released outside s_.mu (its reader may still call back).
  void takeDropRequest() {
    {
      const std::lock_guard lock(s_.mu);
      if (!(s_.drop_requested && link_ && s_.drop_generation == gen_)) return;
      stop_reason_ = s_.drop_reason;
      s_.drop_requested = false;
      s_.link.reset();
      s_.link_up = false;
    }
    link_->cancel();
    link_.reset();
  }

  LinkCallbacks callbacks(std::uint64_t g) {
    Shared& s = s_;
    LinkCallbacks c;
    c.verdict = [&s, g](const LinkVerdict& v, Clock::time_point at) {
      const std::lock_guard lock(s.mu);
      ++s.verdicts;
      if (!v.error.empty()) ++s.verdict_errors;
      if (g != s.generation) return;
      s.newest = v;
      s.arrived = at;
      s.has_verdict = true;
      s.verdict_generation = g;
      s.control_cv.notify_all();
    };
    c.resumed = [&s](PolicyState) {
      const std::lock_guard lock(s.mu);
      ++s.resumes;
    };
    c.ended = [&s, g](bool, const std::string& why) {
      const std::lock_guard lock(s.mu);
      if (g != s.generation) return;
      s.ended = true;
      s.ended_generation = g;
      s.ended_why = why;
      s.control_cv.notify_all();
    };
    return c;
  }

  // One attempt to open a stream; true when a link is up. After a fail-safe stop the new
  // session starts stopped, so a reconnect never sets the robot moving by itself.
  bool connect() {
    const bool first = next_gen_ == 1;
    const DaemonOptions& o = d_.options_;
    StreamSpec spec;
    spec.robot_id = o.robot_id;
    spec.task = o.task;
    spec.channels = d_.robot_.channels();
    spec.sample_rate_hz = d_.robot_.sampleRateHz();
    spec.model_version = o.model_version;
    spec.start_stopped = !first;
    spec.start_stopped_reason = stop_reason_;
    const std::uint64_t g = next_gen_++;
    try {
      link_ = std::make_shared<MonitorLink>(o.link, spec, callbacks(g));
    } catch (const Error& e) {
      const std::lock_guard lock(s_.mu);
      if (first) {
        s_.first_failed = true;
        s_.first_error = e.what();
        s_.control_cv.notify_all();
        failed_first_ = true;
      } else if (s_.last_connect_error != e.what()) {
        spdlog::warn("robotd: reconnect failed: {}", e.what());
        s_.last_connect_error = e.what();
      }
      return false;
    }
    backoff_ = o.backoff_initial;
    gen_ = g;
    const std::lock_guard lock(s_.mu);
    s_.link = link_;
    s_.generation = g;
    s_.link_up = true;
    s_.opened = link_->opened();
    ++s_.links_opened;
    s_.ended = false;
    s_.has_verdict = false;
    s_.clearQueue();
    s_.control_cv.notify_all();
    return true;
  }

  // Sends the queued frames of this link as one batch of contiguous sequence numbers; false
  // once the run's close is done.
  bool sendQueued() {
    batch_.clear();
    std::uint64_t first_seq = 0;
    bool close = false;
    {
      std::unique_lock lock(s_.mu);
      s_.sender_cv.wait_for(lock, std::chrono::milliseconds(20), [&] {
        return s_.queue_count > 0 || s_.close_requested || (s_.drop_requested && s_.drop_generation == gen_);
      });
      const std::size_t limit = std::max<std::size_t>(1, s_.opened.max_batch_frames);
      while (s_.queue_count > 0 && batch_.size() < limit) {
        const QueuedFrame& q = s_.queue[s_.queue_head];
        s_.queue_head = (s_.queue_head + 1) % s_.queue.size();
        --s_.queue_count;
        if (q.generation != gen_) continue;
        if (batch_.empty()) first_seq = q.seq;
        batch_.push_back(q.frame);
      }
      close = s_.close_requested && s_.queue_count == 0;
    }
    if (!batch_.empty()) link_->send(batch_, first_seq);  // a failure shows as the link's end
    if (close) link_->close();
    return !close;
  }

  // Every link ends here, on this thread, so no reader thread outlives the loop.
  void release() {
    std::shared_ptr<MonitorLink> last;
    {
      const std::lock_guard lock(s_.mu);
      last = std::move(s_.link);
      s_.link_up = false;
    }
    if (link_) link_->cancel();
    if (last) last->cancel();
    link_.reset();
    last.reset();
  }

  RobotDaemon& d_;
  Shared& s_;
  std::shared_ptr<MonitorLink> link_;
  std::uint64_t gen_ = 0;
  std::uint64_t next_gen_ = 1;
  std::chrono::milliseconds backoff_;
  std::vector<Frame> batch_;
  std::string stop_reason_;
  bool failed_first_ = false;
};

// --- The control loop ----------------------------------------------------------------------

class RobotDaemon::ControlLoop {
 public:
  ControlLoop(RobotDaemon& d, DaemonSummary& out)
      : d_(d),
        s_(*d.shared_),
        o_(d.options_),
        out_(out),
        watchdog_(o_.deadline, std::max<std::size_t>(o_.max_queued_frames * 4, 1024)),
        period_(std::chrono::duration_cast<Clock::duration>(
            std::chrono::duration<double>(1.0 / (d.robot_.sampleRateHz() * o_.speed)))),
        wall0_(Clock::now()),
        next_cycle_(wall0_) {
    const std::lock_guard lock(s_.mu);
    link_gen_ = s_.generation;
    note_ = "session " + s_.opened.session_id + ", model " + std::to_string(s_.opened.model_version) + " (" +
            s_.opened.method + ")";
  }

  /// Cycles until the robot finishes, a stop is requested, or (reconnect off) a fail-safe stop.
  void run() {
    while (true) {
      if (d_.stop_requested_.load()) {
        out_.stopped_by = "stop requested";
        break;
      }
      if (!d_.robot_.running()) {
        out_.completed = true;
        break;
      }
      if (state_ == LinkState::kFailSafe && !o_.reconnect) {
        out_.stopped_by = out_.fail_safe_stops.back().reason;
        break;
      }
      cycle();
    }
    out_.frames = frames_;
    out_.sent = sent_;
    out_.not_sent = not_sent_;
    out_.robot_time_s = robot_t_;
    out_.progress = d_.robot_.taskProgress();
  }

 private:
  void cycle() {
    const Frame frame = d_.robot_.readFrame();
    robot_t_ = frame.t;
    ++frames_;
    const auto now = Clock::now();
    {
      std::unique_lock lock(s_.mu);
      followLink(lock);
      send(frame, now);
      if (o_.lockstep && state_ == LinkState::kMonitored) {
        s_.control_cv.wait_until(lock, now + o_.deadline, [&] {
          return (s_.has_verdict && s_.verdict_generation == link_gen_ && s_.newest.seq >= seq_) ||
                 (s_.ended && s_.ended_generation == link_gen_);
        });
      }
      takeVerdict(lock);
    }
    if (state_ == LinkState::kMonitored && watchdog_.expired(Clock::now())) {
      char why[128];
      std::snprintf(why, sizeof(why), "no verdict within %.1f ms (the oldest frame has waited %.1f ms)",
                    static_cast<double>(o_.deadline.count()) / 1000.0,
                    static_cast<double>(watchdog_.oldestWait(Clock::now()).count()) / 1000.0);
      failSafe(why);
    }
    if (state_ == LinkState::kFailSafe) d_.robot_.apply(stopCommand());  // hold while blind
    publishStatus();
    pace();
  }

  // A new link after a fail-safe stop, or the live link's end. Called with s_.mu held.
  void followLink(std::unique_lock<std::mutex>& lock) {
    if (state_ == LinkState::kFailSafe && s_.link_up && s_.generation != link_gen_) {
      link_gen_ = s_.generation;
      seq_ = 0;
      watchdog_.clear();
      state_ = LinkState::kMonitored;
      setNote("reconnected: session " + s_.opened.session_id + " (held until a resume)");
      spdlog::info("robotd: {}", note_);
    }
    if (state_ == LinkState::kMonitored && s_.ended && s_.ended_generation == link_gen_) {
      const std::string why = s_.ended_why;
      lock.unlock();
      failSafe("the stream ended: " + why);
      lock.lock();
    }
  }

  // Hands the frame to the sender, or counts it when no link can take it. s_.mu held.
  void send(const Frame& frame, Clock::time_point now) {
    if (state_ != LinkState::kMonitored || !s_.push(frame, seq_ + 1, link_gen_)) {
      ++not_sent_;
      return;
    }
    ++seq_;
    watchdog_.sent(seq_, now);
    ++sent_;
    s_.sender_cv.notify_one();
  }

  // Applies the newest verdict of the live link, if one came. Called with s_.mu held; drops
  // it while applying.
  void takeVerdict(std::unique_lock<std::mutex>& lock) {
    if (!s_.has_verdict) return;
    if (s_.verdict_generation != link_gen_ || state_ != LinkState::kMonitored) {
      s_.has_verdict = false;  // a verdict of a link already given up
      return;
    }
    const LinkVerdict v = s_.newest;
    const Clock::time_point at = s_.arrived;
    s_.has_verdict = false;
    lock.unlock();
    const auto wait = watchdog_.answered(v.seq, at);
    if (wait.count() >= 0) {
      last_latency_ = static_cast<std::uint32_t>(wait.count());
      if (out_.latency_us.size() < kMaxLatencies) out_.latency_us.push_back(static_cast<double>(wait.count()));
    }
    d_.robot_.apply(v.command);
    label_ = v.label;
    policy_ = v.policy_state;
    if (v.model_version != version_) {
      version_ = v.model_version;
      auto& versions = out_.model_versions;
      if (std::find(versions.begin(), versions.end(), version_) == versions.end()) versions.push_back(version_);
    }
    record(v.command.reaction, false);
    lock.lock();
  }

  // The protective stop: the robot first, then the record, then the link is given up.
  void failSafe(const std::string& reason) {
    d_.robot_.apply(stopCommand());
    state_ = LinkState::kFailSafe;
    record(Reaction::kStop, true);
    const auto unix_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                             std::chrono::system_clock::now().time_since_epoch())
                             .count();
    out_.fail_safe_stops.push_back(
        {robot_t_, std::chrono::duration<double>(Clock::now() - wall0_).count(), unix_ms, reason});
    spdlog::warn("robotd: fail-safe stop at t = {:.3f} s: {}", robot_t_, reason);
    setNote("fail-safe stop: " + reason);
    watchdog_.clear();
    const std::lock_guard lock(s_.mu);
    s_.drop_requested = true;
    s_.drop_generation = link_gen_;
    s_.drop_reason = reason;
    if (s_.link) s_.link->cancel();
    s_.clearQueue();
    s_.sender_cv.notify_all();
  }

  void record(Reaction r, bool fail_safe) {
    if (!first_apply_ && r == applied_) return;
    first_apply_ = false;
    applied_ = r;
    if (out_.reactions.size() < kMaxReactions) out_.reactions.push_back({robot_t_, r, label_, fail_safe});
  }

  void setNote(std::string note) {
    note_ = std::move(note);
    note_changed_ = true;
  }

  void publishStatus() {
    const std::lock_guard lock(s_.status_mu);
    DaemonStatus& st = s_.status;
    st.link = state_;
    st.robot_t = robot_t_;
    st.progress = d_.robot_.taskProgress();
    st.label = label_;
    st.reaction = applied_;
    st.policy = policy_;
    st.model_version = version_;
    st.last_latency_us = last_latency_;
    st.frames = frames_;
    st.not_sent = not_sent_;
    if (note_changed_) st.note = note_;
    note_changed_ = false;
  }

  // Paced: waits for the next cycle, applying verdicts as they arrive. Lock-step while
  // monitored: the next frame follows at once.
  void pace() {
    if (!o_.pace || (o_.lockstep && state_ == LinkState::kMonitored)) {
      next_cycle_ = Clock::now();
      return;
    }
    next_cycle_ += period_;
    if (next_cycle_ < Clock::now() - period_) next_cycle_ = Clock::now();  // no catching up after a stall
    std::unique_lock lock(s_.mu);
    while (Clock::now() < next_cycle_) {
      if (state_ != LinkState::kMonitored) {
        lock.unlock();
        std::this_thread::sleep_until(next_cycle_);
        return;
      }
      s_.control_cv.wait_until(lock, next_cycle_,
                               [&] { return s_.has_verdict || (s_.ended && s_.ended_generation == link_gen_); });
      if (s_.ended && s_.ended_generation == link_gen_) return;
      takeVerdict(lock);
    }
  }

  RobotDaemon& d_;
  Shared& s_;
  const DaemonOptions& o_;
  DaemonSummary& out_;
  Watchdog watchdog_;
  const Clock::duration period_;
  const Clock::time_point wall0_;
  Clock::time_point next_cycle_;
  std::uint64_t link_gen_ = 0;
  LinkState state_ = LinkState::kMonitored;
  std::uint64_t seq_ = 0, frames_ = 0, sent_ = 0, not_sent_ = 0;
  Reaction applied_ = Reaction::kContinue;
  bool first_apply_ = true;
  double robot_t_ = 0.0;
  ContactClass label_ = ContactClass::kNone;
  PolicyState policy_ = PolicyState::kNominal;
  std::int64_t version_ = 0;
  std::uint32_t last_latency_ = 0;
  std::string note_;
  bool note_changed_ = true;
};

DaemonSummary RobotDaemon::run() {
  Shared& s = *shared_;
  DaemonSummary out;
  out.mode = options_.lockstep ? "lock-step" : "paced";
  out.latency_us.reserve(std::min<std::size_t>(kMaxLatencies, 1 << 16));
  out.reactions.reserve(256);
  const auto wall0 = Clock::now();
  Sender sender_work(*this);
  std::thread sender([&sender_work] { sender_work.loop(); });
  {
    std::unique_lock lock(s.mu);
    s.control_cv.wait(lock, [&] { return s.link_up || s.first_failed; });
    if (s.first_failed) {
      const std::string why = s.first_error;
      lock.unlock();
      sender.join();
      throw LinkError(why);
    }
  }
  ControlLoop(*this, out).run();
  if (!out.completed) robot_.apply(stopCommand());
  {
    const std::lock_guard lock(s.mu);
    s.close_requested = true;
    s.sender_cv.notify_all();
  }
  sender.join();
  const std::lock_guard lock(s.mu);
  out.verdicts = s.verdicts;
  out.verdict_errors = s.verdict_errors;
  out.links_opened = s.links_opened;
  out.resumes = s.resumes;
  out.wall_s = std::chrono::duration<double>(Clock::now() - wall0).count();
  return out;
}

}  // namespace cep::robotd
