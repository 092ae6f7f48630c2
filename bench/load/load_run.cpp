#include "load_run.hpp"

#include <grpcpp/grpcpp.h>
#include <sys/prctl.h>
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <fstream>
#include <memory>
#include <sstream>
#include <thread>

#include "cep/v1/monitor.grpc.pb.h"
#include "pacing.hpp"

namespace cep::load {
namespace {

namespace pb = cep::v1;
using Clock = std::chrono::steady_clock;

std::int64_t nanosSinceEpoch(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

std::string describe(const grpc::Status& s) {
  if (s.ok()) return "OK";
  return statusCodeName(s.error_code()) + ": " + s.error_message();
}

double cpuSecondsOfThisProcess() {
  rusage u{};
  ::getrusage(RUSAGE_SELF, &u);
  const auto sec = [](const timeval& t) { return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_usec) * 1e-6; };
  return sec(u.ru_utime) + sec(u.ru_stime);
}

std::size_t threadsOfThisProcess() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("Threads:", 0) == 0) return static_cast<std::size_t>(std::stoul(line.substr(8)));
  }
  return 0;
}

/// One robot: its own channel (so its own TCP connection), stream, sender and receiver thread.
/// The sender writes send_ns_[batch] before the batch's Write; the receiver reads it when the
/// batch's verdicts arrive. Everything else either thread touches is its own, or atomic.
class RobotStream {
 public:
  RobotStream(std::size_t index, const ReplaySource& source, const PacingSchedule& schedule, const LoadOptions& o,
              std::chrono::system_clock::time_point call_deadline)
      : index_(index), source_(source), schedule_(schedule), options_(o),
        send_ns_(std::make_unique<std::atomic<std::int64_t>[]>(schedule.batchesPerRobot())) {
    result_.robot_id = "load-" + std::to_string(index);
    result_.recording = source.name;
    result_.latency_ns.assign(schedule.framesPerRobot(), 0);
    grpc::ChannelArguments args;
    // A robot is a machine of its own: no connection shared with the other streams.
    args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
    channel_ = grpc::CreateCustomChannel(o.server, grpc::InsecureChannelCredentials(), args);
    stub_ = pb::Monitor::NewStub(channel_);
    context_.set_deadline(call_deadline);
    if (!o.token.empty()) context_.AddMetadata("authorization", "Bearer " + o.token);
    prepareRequest();
  }

  /// Starts the receiver, which opens the stream; opened() or failed() tells how that went.
  void startOpening() { receiver_ = std::thread([this] { receive(); }); }
  bool opened() const { return state_.load(std::memory_order_acquire) >= kOpened; }
  bool failed() const { return state_.load(std::memory_order_acquire) == kFailed; }
  bool done() const { return state_.load(std::memory_order_acquire) >= kDone; }
  std::string failure() const { return failure_; }  // read after failed() or after finish()
  std::uint32_t maxBatchFrames() const { return max_batch_frames_; }

  void startSending(Clock::time_point t0) { sender_ = std::thread([this, t0] { send(t0); }); }
  void cancel() { context_.TryCancel(); }
  std::uint64_t framesSent() const { return frames_sent_.load(std::memory_order_relaxed); }
  std::uint64_t verdicts() const { return verdicts_.load(std::memory_order_relaxed); }

  /// Joins the threads and ends the call; the stream must be done, failed or cancelled.
  RobotResult finish() {
    if (sender_.joinable()) sender_.join();
    if (receiver_.joinable()) receiver_.join();
    if (!finished_) setStatus(stream_ ? stream_->Finish() : grpc::Status(grpc::StatusCode::INTERNAL, "no call"));
    result_.frames_sent = frames_sent_.load();
    result_.verdicts = verdicts_.load();
    result_.late_frames = late_frames_;
    result_.latency_ns.resize(std::min<std::uint64_t>(result_.verdicts, result_.latency_ns.size()));
    return std::move(result_);
  }

 private:
  static constexpr int kOpening = 0, kOpened = 1, kFailed = 2, kDone = 3;

  void prepareRequest() {
    const auto columns = static_cast<int>(source_.columns.size());
    auto* frames = request_.mutable_frames()->mutable_frames();
    for (std::size_t k = 0; k < schedule_.batch(); ++k) {
      pb::Frame* f = frames->Add();
      f->mutable_values()->Resize(columns, 0.0);
    }
  }

  void setStatus(const grpc::Status& s) {
    finished_ = true;
    result_.status_ok = s.ok();
    result_.status = describe(s);
  }

  void fail(const std::string& what) {
    failure_ = what;
    state_.store(kFailed, std::memory_order_release);
  }

  bool open() {
    stream_ = stub_->Stream(&context_);
    pb::StreamRequest open_request;
    pb::OpenStream* open = open_request.mutable_open();
    open->set_robot_id(result_.robot_id);
    open->set_task(options_.task);
    for (const auto& c : source_.columns) open->mutable_channels()->add_columns(c);
    open->set_sample_rate_hz(options_.stream_rate_hz > 0.0 ? options_.stream_rate_hz : options_.rate_hz);
    pb::StreamResponse response;
    const bool wrote = stream_->Write(open_request);
    if (!wrote || !stream_->Read(&response)) {
      if (wrote) stream_->WritesDone();
      setStatus(stream_->Finish());
      fail("open failed: " + result_.status);
      return false;
    }
    if (response.kind_case() != pb::StreamResponse::kOpened) {
      fail("the server answered open with response kind " + std::to_string(response.kind_case()) + ", not opened");
      return false;
    }
    max_batch_frames_ = response.opened().max_batch_frames();
    return true;
  }

  void receive() {
    if (!open()) return;
    state_.store(kOpened, std::memory_order_release);
    pb::StreamResponse response;
    std::uint64_t batch = 0;
    std::uint64_t frame = 0;
    while (stream_->Read(&response)) {
      const std::int64_t arrived = nanosSinceEpoch(Clock::now());
      switch (response.kind_case()) {
        case pb::StreamResponse::kVerdicts:
          frame = countVerdicts(response.verdicts(), batch++, frame, arrived);
          verdicts_.store(frame, std::memory_order_relaxed);
          break;
        case pb::StreamResponse::kModelSwitched: ++result_.model_switches; break;
        case pb::StreamResponse::kClosed: result_.closed = true; break;
        default: break;
      }
    }
    state_.store(kDone, std::memory_order_release);
  }

  /// Books the verdicts of batch `batch`, whose first frame is `frame`; returns the next frame.
  std::uint64_t countVerdicts(const pb::VerdictBatch& b, std::uint64_t batch, std::uint64_t frame, std::int64_t arrived) {
    if (batch >= schedule_.batchesPerRobot() || static_cast<std::size_t>(b.verdicts_size()) != schedule_.batchSize(batch)) {
      ++result_.sequence_errors;
    }
    const std::int64_t sent = batch < schedule_.batchesPerRobot() ? send_ns_[batch].load(std::memory_order_acquire) : 0;
    for (const pb::Verdict& v : b.verdicts()) {
      if (frame < result_.latency_ns.size() && sent != 0) result_.latency_ns[frame] = arrived - sent;
      if (v.seq() != frame + 1) ++result_.sequence_errors;
      if (!v.error().empty()) ++result_.verdict_errors;
      result_.server_dropped_before += v.dropped_before();
      ++frame;
    }
    return frame;
  }

  void fillBatch(std::uint64_t index) {
    auto* frames = request_.mutable_frames()->mutable_frames();
    const std::size_t size = schedule_.batchSize(index);
    while (static_cast<std::size_t>(frames->size()) > size) frames->RemoveLast();  // the last, partial batch
    const double rate = options_.stream_rate_hz > 0.0 ? options_.stream_rate_hz : options_.rate_hz;
    const std::uint64_t first = schedule_.batchFirstFrame(index);
    const std::size_t columns = source_.columns.size();
    for (std::size_t k = 0; k < size; ++k) {
      const std::uint64_t i = first + k;
      pb::Frame* f = frames->Mutable(static_cast<int>(k));
      f->set_seq(i + 1);
      f->set_t(static_cast<double>(i) / rate);
      const double* row = source_.row(static_cast<std::size_t>(i % source_.frames));
      std::copy(row, row + columns, f->mutable_values()->mutable_data());
    }
  }

  void send(Clock::time_point t0) {
    // The default 50 µs timer slack would make every wake-up that much late.
    ::prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
    const std::uint64_t batches = schedule_.batchesPerRobot();
    for (std::uint64_t j = 0; j < batches; ++j) {
      const Clock::time_point due = t0 + schedule_.batchDue(index_, j);
      if (Clock::now() < due) std::this_thread::sleep_until(due);
      fillBatch(j);
      const Clock::time_point now = Clock::now();
      if (now - due >= schedule_.period()) late_frames_ += schedule_.batchSize(j);
      send_ns_[j].store(nanosSinceEpoch(now), std::memory_order_release);
      if (!stream_->Write(request_)) return;  // the call ended; finish() reports its status
      frames_sent_.fetch_add(schedule_.batchSize(j), std::memory_order_relaxed);
    }
    pb::StreamRequest close;
    close.mutable_close();
    if (stream_->Write(close)) stream_->WritesDone();
  }

  std::size_t index_;
  const ReplaySource& source_;
  const PacingSchedule& schedule_;
  const LoadOptions& options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<pb::Monitor::Stub> stub_;
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReaderWriter<pb::StreamRequest, pb::StreamResponse>> stream_;
  pb::StreamRequest request_;  // the sender's, reused for every batch
  std::unique_ptr<std::atomic<std::int64_t>[]> send_ns_;  // [ns] steady clock at each batch's Write
  std::atomic<std::uint64_t> frames_sent_{0};
  std::atomic<std::uint64_t> verdicts_{0};
  std::atomic<int> state_{kOpening};
  std::uint64_t late_frames_ = 0;    // the sender's
  std::uint32_t max_batch_frames_ = 0;
  std::string failure_;
  bool finished_ = false;
  RobotResult result_;               // the receiver's until finish()
  std::thread sender_;
  std::thread receiver_;
};

void checkOptions(const LoadOptions& o, const std::vector<ReplaySource>& sources) {
  if (o.server.empty()) throw InvalidArgument("load: no server address");
  if (sources.empty()) throw InvalidArgument("load: no recording to replay");
  if (o.robots == 0 || o.robots > 256) throw InvalidArgument("load: robots " + std::to_string(o.robots) + " is not in 1..256");
  if (!(o.drain_s >= 0.0) || !(o.open_timeout_s > 0.0)) throw InvalidArgument("load: drain and open timeouts must be positive");
}

/// Waits until every stream is open; throws LoadError naming the first that failed or hung.
void awaitOpened(std::vector<std::unique_ptr<RobotStream>>& robots, const LoadOptions& o) {
  const auto deadline = Clock::now() + std::chrono::duration<double>(o.open_timeout_s);
  for (;;) {
    std::size_t open = 0;
    for (std::size_t i = 0; i < robots.size(); ++i) {
      if (robots[i]->failed()) {
        for (auto& r : robots) r->cancel();
        const std::string why = robots[i]->failure();
        for (auto& r : robots) r->finish();
        throw LoadError("server " + o.server + ": stream load-" + std::to_string(i) + ": " + why);
      }
      open += robots[i]->opened() ? 1 : 0;
    }
    if (open == robots.size()) return;
    if (Clock::now() > deadline) {
      for (auto& r : robots) r->cancel();
      for (auto& r : robots) r->finish();
      std::ostringstream msg;
      msg << "server " << o.server << ": " << open << " of " << robots.size() << " streams opened within "
          << o.open_timeout_s << " s (the server accepts connections but does not answer open)";
      throw LoadError(msg.str());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

/// Prints progress once per second until every stream is done or the drain deadline passes;
/// returns true when it had to stop at the deadline.
bool watch(std::vector<std::unique_ptr<RobotStream>>& robots, Clock::time_point t0, const LoadOptions& o,
           std::size_t& threads_max, std::ostream& progress) {
  const auto end = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.seconds + o.drain_s));
  auto next_report = t0 + std::chrono::seconds(1);
  for (;;) {
    bool all_done = true;
    for (const auto& r : robots) all_done = all_done && r->done();
    if (all_done) return false;
    const auto now = Clock::now();
    if (now >= end) return true;
    if (now >= next_report) {
      std::uint64_t sent = 0, verdicts = 0;
      for (const auto& r : robots) {
        sent += r->framesSent();
        verdicts += r->verdicts();
      }
      threads_max = std::max(threads_max, threadsOfThisProcess());
      progress << "cep-load: " << std::chrono::duration_cast<std::chrono::seconds>(now - t0).count() << " s: sent "
               << sent << " frames, " << verdicts << " verdicts" << std::endl;
      next_report += std::chrono::seconds(1);
    }
    std::this_thread::sleep_until(std::min({now + std::chrono::milliseconds(5), next_report, end}));
  }
}

}  // namespace

LoadResult runLoad(const LoadOptions& o, const std::vector<ReplaySource>& sources, std::ostream& progress) {
  checkOptions(o, sources);
  const PacingSchedule schedule(o.rate_hz, o.batch, o.robots, o.seconds);
  // A backstop only: the drain deadline below cancels every call well before it.
  const auto call_deadline = std::chrono::system_clock::now() +
                             std::chrono::duration_cast<std::chrono::system_clock::duration>(
                                 std::chrono::duration<double>(o.open_timeout_s + o.seconds + o.drain_s + 10.0));
  std::vector<std::unique_ptr<RobotStream>> robots;
  for (std::size_t i = 0; i < o.robots; ++i) {
    robots.push_back(std::make_unique<RobotStream>(i, sources[i % sources.size()], schedule, o, call_deadline));
  }
  for (auto& r : robots) r->startOpening();
  awaitOpened(robots, o);
  for (std::size_t i = 0; i < robots.size(); ++i) {
    const std::uint32_t limit = robots[i]->maxBatchFrames();
    if (limit > 0 && o.batch > limit) {
      for (auto& r : robots) r->cancel();
      for (auto& r : robots) r->finish();
      throw LoadError("server " + o.server + ": batch " + std::to_string(o.batch) + " exceeds the server's limit of " +
                      std::to_string(limit) + " frames per batch (StreamOpened.max_batch_frames)");
    }
  }
  LoadResult result;
  result.client_threads = 2 * robots.size() + 1;
  // The schedule starts a little later so that every sender is asleep before its first frame.
  const Clock::time_point t0 = Clock::now() + std::chrono::milliseconds(20);
  const double client_cpu0 = cpuSecondsOfThisProcess();
  const std::optional<double> server_cpu0 = o.server_pid > 0 ? processCpuSeconds(o.server_pid) : std::nullopt;
  for (auto& r : robots) r->startSending(t0);
  result.process_threads_max = threadsOfThisProcess();
  result.cancelled_at_deadline = watch(robots, t0, o, result.process_threads_max, progress);
  if (result.cancelled_at_deadline) {
    for (auto& r : robots) r->cancel();
  }
  for (auto& r : robots) result.robots.push_back(r->finish());
  result.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  result.client_cpu_s = cpuSecondsOfThisProcess() - client_cpu0;
  if (server_cpu0) {
    if (const auto cpu1 = processCpuSeconds(o.server_pid)) result.server_cpu_s = *cpu1 - *server_cpu0;
  }
  return result;
}

std::string statusCodeName(int code) {
  static constexpr const char* kNames[] = {"OK", "CANCELLED", "UNKNOWN", "INVALID_ARGUMENT", "DEADLINE_EXCEEDED",
                                           "NOT_FOUND", "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED",
                                           "FAILED_PRECONDITION", "ABORTED", "OUT_OF_RANGE", "UNIMPLEMENTED",
                                           "INTERNAL", "UNAVAILABLE", "DATA_LOSS", "UNAUTHENTICATED"};
  if (code >= 0 && code < static_cast<int>(std::size(kNames))) return kNames[code];
  return "status " + std::to_string(code);
}

std::optional<double> processCpuSeconds(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat;
  if (!std::getline(in, stat)) return std::nullopt;
  // "pid (comm) state ppid ...": comm may hold spaces and parentheses, so fields count from the last ')'.
  const auto paren = stat.rfind(')');
  if (paren == std::string::npos) return std::nullopt;
  std::istringstream fields(stat.substr(paren + 1));
  std::string field;
  unsigned long long utime = 0, stime = 0;
  for (int i = 3; i <= 15 && fields >> field; ++i) {  // field 3 is the state; 14 utime, 15 stime
    if (i == 14) utime = std::stoull(field);
    if (i == 15) stime = std::stoull(field);
  }
  if (!fields) return std::nullopt;
  return static_cast<double>(utime + stime) / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

}  // namespace cep::load
