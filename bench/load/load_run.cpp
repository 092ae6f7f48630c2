#include "load_run.hpp"

#include <grpcpp/grpcpp.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <unistd.h>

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

enum class Op { kStart, kOpenWrite, kOpenRead, kWrite, kRead, kWritesDone, kFinish };

class RobotStream;

/// The tag of one kind of operation of one robot on the completion queue.
struct OpTag {
  RobotStream* robot;
  Op op;
};

/// One robot: its own channel (so its own TCP connection) and call, driven through the shared
/// completion queue. Reads and the open handshake run on the completion thread only. Writes go
/// to whichever thread holds the write token (`busy_`): the pacer when a batch falls due and no
/// write is in flight, else the completion thread when the previous write completes; so there
/// is never more than one write outstanding, and no lock. The call ends (Finish) once the reads
/// have ended and the writer has stopped, whichever comes last.
class RobotStream {
 public:
  RobotStream(std::size_t index, const ReplaySource& source, const PacingSchedule& schedule, const LoadOptions& o,
              std::chrono::system_clock::time_point call_deadline, grpc::CompletionQueue& cq)
      : index_(index), source_(source), schedule_(schedule), options_(o), cq_(cq),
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
    prepareRequests();
  }

  /// Starts the call; the open handshake continues on the completion thread.
  void startOpening() {
    call_ = stub_->PrepareAsyncStream(&context_, &cq_);
    started();
    call_->StartCall(tag(Op::kStart));
  }
  bool opened() const { return state_.load(std::memory_order_acquire) == kOpened; }
  bool finished() const { return state_.load(std::memory_order_acquire) == kFinished; }
  /// Why the stream could not be opened ("" when it was); read once finished().
  const std::string& openFailure() const { return open_failure_; }
  std::uint32_t maxBatchFrames() const { return max_batch_frames_; }
  void cancel() { context_.TryCancel(); }
  std::uint64_t framesSent() const { return frames_sent_.load(std::memory_order_relaxed); }
  std::uint64_t verdicts() const { return verdicts_.load(std::memory_order_relaxed); }

  /// The pacer: the first `batches` batches are due.
  void markDue(std::uint64_t batches) {
    due_.store(batches, std::memory_order_release);
    if (!busy_.exchange(true, std::memory_order_acq_rel)) continueWriting();
  }

  /// The completion thread: operation `op` completed with `ok`.
  void onEvent(Op op, bool ok) {
    // Pairs with started(): what the thread that started the operation wrote is visible here.
    // (gRPC's queue orders it too, but in code ThreadSanitizer cannot see.)
    ops_started_.load(std::memory_order_acquire);
    switch (op) {
      case Op::kStart: ok ? call_->Write(open_request_, tag(Op::kOpenWrite)) : finish(); break;
      case Op::kOpenWrite: ok ? call_->Read(&response_, tag(Op::kOpenRead)) : finish(); break;
      case Op::kOpenRead: ok ? onOpened() : finish(); break;
      case Op::kRead: ok ? onResponse() : onReadsEnded(); break;
      case Op::kWrite: ok ? continueWriting() : writerStopped(); break;
      case Op::kWritesDone: writerStopped(); break;
      case Op::kFinish: onFinished(); break;
    }
  }

  /// The results; call once finished().
  RobotResult takeResult() {
    result_.frames_sent = frames_sent_.load();
    result_.verdicts = verdicts_.load();
    result_.late_frames = late_frames_.load();
    result_.latency_ns.resize(std::min<std::uint64_t>(result_.verdicts, result_.latency_ns.size()));
    return std::move(result_);
  }

 private:
  static constexpr int kOpening = 0, kOpened = 1, kFinished = 2;

  void* tag(Op op) { return &tags_[static_cast<int>(op)]; }

  /// Before every operation is started: publishes this thread's writes to the completion thread.
  void started() { ops_started_.fetch_add(1, std::memory_order_release); }

  void prepareRequests() {
    pb::OpenStream* open = open_request_.mutable_open();
    open->set_robot_id(result_.robot_id);
    open->set_task(options_.task);
    for (const auto& c : source_.columns) open->mutable_channels()->add_columns(c);
    open->set_sample_rate_hz(options_.stream_rate_hz > 0.0 ? options_.stream_rate_hz : options_.rate_hz);
    close_request_.mutable_close();
    const auto columns = static_cast<int>(source_.columns.size());
    auto* frames = request_.mutable_frames()->mutable_frames();
    for (std::size_t k = 0; k < schedule_.batch(); ++k) frames->Add()->mutable_values()->Resize(columns, 0.0);
  }

  void onOpened() {
    if (response_.kind_case() != pb::StreamResponse::kOpened) {
      open_failure_ = "the server answered open with response kind " + std::to_string(response_.kind_case()) +
                      ", not opened";
      context_.TryCancel();
      finish();
      return;
    }
    max_batch_frames_ = response_.opened().max_batch_frames();
    call_->Read(&response_, tag(Op::kRead));
    busy_.store(false, std::memory_order_release);  // the open handshake held the write token
    state_.store(kOpened, std::memory_order_release);
  }

  void onResponse() {
    const std::int64_t arrived = nanosSinceEpoch(Clock::now());
    switch (response_.kind_case()) {
      case pb::StreamResponse::kVerdicts:
        next_frame_ = countVerdicts(response_.verdicts(), next_batch_++, next_frame_, arrived);
        verdicts_.store(next_frame_, std::memory_order_relaxed);
        break;
      case pb::StreamResponse::kModelSwitched: ++result_.model_switches; break;
      case pb::StreamResponse::kClosed: result_.closed = true; break;
      default: break;
    }
    call_->Read(&response_, tag(Op::kRead));
  }

  /// Books the verdicts of batch `batch`, whose first frame is `frame`; returns the next frame.
  std::uint64_t countVerdicts(const pb::VerdictBatch& b, std::uint64_t batch, std::uint64_t frame, std::int64_t arrived) {
    const bool known = batch < schedule_.batchesPerRobot();
    if (!known || static_cast<std::size_t>(b.verdicts_size()) != schedule_.batchSize(batch)) ++result_.sequence_errors;
    const std::int64_t sent = known ? send_ns_[batch].load(std::memory_order_acquire) : 0;
    for (const pb::Verdict& v : b.verdicts()) {
      if (frame < result_.latency_ns.size() && sent != 0) result_.latency_ns[frame] = arrived - sent;
      if (v.seq() != frame + 1) ++result_.sequence_errors;
      if (!v.error().empty()) ++result_.verdict_errors;
      result_.server_dropped_before += v.dropped_before();
      ++frame;
    }
    return frame;
  }

  void onReadsEnded() {
    reads_ended_.store(true, std::memory_order_release);
    vote();
    // An idle writer takes the token to see that the stream is over and stop.
    if (!busy_.exchange(true, std::memory_order_acq_rel)) continueWriting();
  }

  /// Called with the write token held: starts the next write, or stops, or gives the token back.
  void continueWriting() {
    for (;;) {
      if (reads_ended_.load(std::memory_order_acquire)) return writerStopped();
      const std::uint64_t sent = batches_sent_;
      if (sent < schedule_.batchesPerRobot()) {
        if (sent < due_.load(std::memory_order_acquire)) return writeBatch(sent);
      } else if (!close_written_) {
        close_written_ = true;
        started();
        return call_->Write(close_request_, tag(Op::kWrite));
      } else {
        writes_done_ = true;
        started();
        return call_->WritesDone(tag(Op::kWritesDone));
      }
      busy_.store(false, std::memory_order_release);
      // A batch that fell due after the check above finds the token free, or is written here.
      if (!(sent < due_.load(std::memory_order_acquire) || reads_ended_.load(std::memory_order_acquire))) return;
      if (busy_.exchange(true, std::memory_order_acq_rel)) return;
    }
  }

  void writeBatch(std::uint64_t j) {
    fillBatch(j);
    const Clock::time_point now = Clock::now();
    const Clock::time_point due = t0_ + schedule_.batchDue(index_, j);
    if (now - due >= schedule_.period()) late_frames_.fetch_add(schedule_.batchSize(j), std::memory_order_relaxed);
    send_ns_[j].store(nanosSinceEpoch(now), std::memory_order_release);
    batches_sent_ = j + 1;
    frames_sent_.fetch_add(schedule_.batchSize(j), std::memory_order_relaxed);
    started();
    call_->Write(request_, tag(Op::kWrite));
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

  /// The writer will write no more (it keeps the token, so nobody does).
  void writerStopped() { vote(); }

  /// Reads ended and writer stopped: the second of the two ends the call.
  void vote() {
    if (votes_.fetch_add(1, std::memory_order_acq_rel) == 1) finish();
  }

  void finish() {
    started();
    call_->Finish(&status_, tag(Op::kFinish));
  }

  void onFinished() {
    result_.status_ok = status_.ok();
    result_.status = describe(status_);
    if (state_.load(std::memory_order_acquire) == kOpening && open_failure_.empty()) {
      open_failure_ = "open failed: " + result_.status;
    }
    state_.store(kFinished, std::memory_order_release);
  }

 public:
  /// [steady clock] the schedule's start; set before the pacer starts.
  Clock::time_point t0_{};

 private:
  std::size_t index_;
  const ReplaySource& source_;
  const PacingSchedule& schedule_;
  const LoadOptions& options_;
  grpc::CompletionQueue& cq_;
  OpTag tags_[7] = {{this, Op::kStart}, {this, Op::kOpenWrite}, {this, Op::kOpenRead}, {this, Op::kWrite},
                    {this, Op::kRead},  {this, Op::kWritesDone}, {this, Op::kFinish}};
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<pb::Monitor::Stub> stub_;
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientAsyncReaderWriter<pb::StreamRequest, pb::StreamResponse>> call_;
  pb::StreamRequest open_request_;
  pb::StreamRequest close_request_;
  pb::StreamRequest request_;   // the write token holder's, reused for every batch
  pb::StreamResponse response_;  // the completion thread's
  grpc::Status status_;
  std::unique_ptr<std::atomic<std::int64_t>[]> send_ns_;  // [ns] steady clock at each batch's Write
  std::atomic<std::uint64_t> due_{0};       // batches due (the pacer's)
  std::atomic<bool> busy_{true};            // the write token; the open handshake holds it first
  std::atomic<bool> reads_ended_{false};
  std::atomic<int> votes_{0};
  std::atomic<std::uint64_t> ops_started_{0};
  std::atomic<int> state_{kOpening};
  std::atomic<std::uint64_t> frames_sent_{0};
  std::atomic<std::uint64_t> verdicts_{0};
  std::atomic<std::uint64_t> late_frames_{0};
  std::uint64_t batches_sent_ = 0;  // the token holder's
  bool close_written_ = false;      // the token holder's
  bool writes_done_ = false;        // the token holder's
  std::uint64_t next_batch_ = 0;    // the completion thread's
  std::uint64_t next_frame_ = 0;    // the completion thread's
  std::uint32_t max_batch_frames_ = 0;
  std::string open_failure_;
  RobotResult result_;  // the completion thread's until takeResult()
};

/// The completion thread: runs each robot's next step until the queue is shut down and drained.
void drain(grpc::CompletionQueue& cq) {
  void* tag = nullptr;
  bool ok = false;
  while (cq.Next(&tag, &ok)) {
    auto* t = static_cast<OpTag*>(tag);
    t->robot->onEvent(t->op, ok);
  }
}

/// The pacer: marks each robot's batches due at their time; returns early when `stop` is set.
void pace(std::vector<std::unique_ptr<RobotStream>>& robots, const PacingSchedule& schedule, Clock::time_point t0,
          const std::atomic<bool>& stop) {
  // The default 50 µs timer slack would make every wake-up that much late.
  ::prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
  for (std::uint64_t j = 0; j < schedule.batchesPerRobot(); ++j) {
    for (std::size_t r = 0; r < robots.size(); ++r) {
      const Clock::time_point due = t0 + schedule.batchDue(r, j);
      if (Clock::now() < due) std::this_thread::sleep_until(due);
      if (stop.load(std::memory_order_relaxed)) return;
      robots[r]->markDue(j + 1);
    }
  }
}

void checkOptions(const LoadOptions& o, const std::vector<ReplaySource>& sources) {
  if (o.server.empty()) throw InvalidArgument("load: no server address");
  if (sources.empty()) throw InvalidArgument("load: no recording to replay");
  if (o.robots == 0 || o.robots > 256) throw InvalidArgument("load: robots " + std::to_string(o.robots) + " is not in 1..256");
  if (!(o.drain_s >= 0.0) || !(o.open_timeout_s > 0.0)) throw InvalidArgument("load: drain and open timeouts must be positive");
}

/// The robots, the completion queue and the two threads that drive them. The destructor cancels
/// whatever still runs and waits for every call to end (bounded by the calls' deadline), so no
/// exit path leaves an operation pending on a destroyed queue.
class Fleet {
 public:
  Fleet(const LoadOptions& o, const std::vector<ReplaySource>& sources, const PacingSchedule& schedule)
      : options_(o), schedule_(schedule) {
    // A backstop only: the drain deadline cancels every call well before it.
    const auto call_deadline = std::chrono::system_clock::now() +
                               std::chrono::duration_cast<std::chrono::system_clock::duration>(
                                   std::chrono::duration<double>(o.open_timeout_s + o.seconds + o.drain_s + 10.0));
    for (std::size_t i = 0; i < o.robots; ++i) {
      robots_.push_back(std::make_unique<RobotStream>(i, sources[i % sources.size()], schedule, o, call_deadline, cq_));
    }
    completion_ = std::thread([this] { drain(cq_); });
    for (auto& r : robots_) r->startOpening();
  }
  ~Fleet() {
    stop_.store(true);
    if (pacer_.joinable()) pacer_.join();
    for (auto& r : robots_) r->cancel();
    awaitFinished();
    cq_.Shutdown();
    completion_.join();
  }
  Fleet(const Fleet&) = delete;
  Fleet& operator=(const Fleet&) = delete;

  /// Waits until every stream is open; throws LoadError naming the first that failed or hung,
  /// or a batch above the server's limit.
  void awaitOpened() {
    const auto deadline = Clock::now() + std::chrono::duration<double>(options_.open_timeout_s);
    for (;;) {
      std::size_t open = 0;
      for (std::size_t i = 0; i < robots_.size(); ++i) {
        if (robots_[i]->finished()) {
          throw LoadError("server " + options_.server + ": stream load-" + std::to_string(i) + ": " +
                          robots_[i]->openFailure());
        }
        open += robots_[i]->opened() ? 1 : 0;
      }
      if (open == robots_.size()) break;
      if (Clock::now() > deadline) {
        std::ostringstream msg;
        msg << "server " << options_.server << ": " << open << " of " << robots_.size() << " streams opened within "
            << options_.open_timeout_s << " s (the server accepts connections but does not answer open)";
        throw LoadError(msg.str());
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    const std::uint32_t limit = robots_.front()->maxBatchFrames();
    if (limit > 0 && options_.batch > limit) {
      throw LoadError("server " + options_.server + ": batch " + std::to_string(options_.batch) +
                      " exceeds the server's limit of " + std::to_string(limit) +
                      " frames per batch (StreamOpened.max_batch_frames)");
    }
  }

  void startPacing(Clock::time_point t0) {
    for (auto& r : robots_) r->t0_ = t0;
    pacer_ = std::thread([this, t0] { pace(robots_, schedule_, t0, stop_); });
  }

  /// Prints progress once per second until every stream has ended or the drain deadline passes;
  /// returns true when it had to stop at the deadline.
  bool watch(Clock::time_point t0, std::size_t& threads_max, std::ostream& progress) {
    const auto end = t0 + std::chrono::duration_cast<Clock::duration>(
                              std::chrono::duration<double>(options_.seconds + options_.drain_s));
    auto next_report = t0 + std::chrono::seconds(1);
    for (;;) {
      if (allFinished()) return false;
      const auto now = Clock::now();
      if (now >= end) return true;
      if (now >= next_report) {
        std::uint64_t sent = 0, verdicts = 0;
        for (const auto& r : robots_) {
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

  /// Cancels the streams still running, waits for every call to end, returns the results.
  std::vector<RobotResult> finish() {
    stop_.store(true);
    if (pacer_.joinable()) pacer_.join();
    for (auto& r : robots_) {
      if (!r->finished()) r->cancel();
    }
    awaitFinished();
    std::vector<RobotResult> results;
    for (auto& r : robots_) results.push_back(r->takeResult());
    return results;
  }

 private:
  bool allFinished() const {
    return std::all_of(robots_.begin(), robots_.end(), [](const auto& r) { return r->finished(); });
  }
  void awaitFinished() const {
    while (!allFinished()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }

  const LoadOptions& options_;
  const PacingSchedule& schedule_;
  grpc::CompletionQueue cq_;
  std::vector<std::unique_ptr<RobotStream>> robots_;  // destroyed before cq_
  std::thread completion_;
  std::thread pacer_;
  std::atomic<bool> stop_{false};
};

}  // namespace

LoadResult runLoad(const LoadOptions& o, const std::vector<ReplaySource>& sources, std::ostream& progress) {
  checkOptions(o, sources);
  const PacingSchedule schedule(o.rate_hz, o.batch, o.robots, o.seconds, o.phase_groups);
  Fleet fleet(o, sources, schedule);
  fleet.awaitOpened();
  LoadResult result;
  result.client_threads = 3;
  // The schedule starts a little later so that the pacer is asleep before the first frame.
  const Clock::time_point t0 = Clock::now() + std::chrono::milliseconds(20);
  const double client_cpu0 = cpuSecondsOfThisProcess();
  const std::optional<double> server_cpu0 = o.server_pid > 0 ? processCpuSeconds(o.server_pid) : std::nullopt;
  fleet.startPacing(t0);
  result.process_threads_max = threadsOfThisProcess();
  result.cancelled_at_deadline = fleet.watch(t0, result.process_threads_max, progress);
  result.robots = fleet.finish();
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
