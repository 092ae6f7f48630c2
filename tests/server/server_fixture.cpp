#include "server/server_fixture.hpp"

#include <algorithm>
#include <cmath>

#include "cep/core/recording_csv.hpp"
#include "cep/registry/registry.hpp"
#include "support/cli_run.hpp"

namespace cep::test {

const SyntheticTask& task() {
  static const SyntheticTask t = syntheticTask(7);
  return t;
}

const ModelArtifact& tbmArtifact() {
  static const ModelArtifact a = trainedTestArtifact(DetectionMethod::kTbm, 7);
  return a;
}

pb::OpenStream openFor(const Recording& r, const std::string& robot, const std::string& task) {
  pb::OpenStream o;
  o.set_robot_id(robot);
  o.set_task(task);
  for (const auto& c : r.channels.columnNames()) o.mutable_channels()->add_columns(c);
  o.set_sample_rate_hz(r.sampleRateHz());
  return o;
}

pb::StreamRequest framesOf(const Recording& r, std::size_t first, std::size_t count) {
  pb::StreamRequest req;
  const std::vector<std::string> columns = r.channels.columnNames();
  for (std::size_t i = first; i < first + count && i < r.frames.size(); ++i) {
    const Frame& f = r.frames[i];
    pb::Frame* out = req.mutable_frames()->add_frames();
    out->set_seq(i + 1);
    out->set_t(f.t);
    // Canonical order: p, o, sensors, q (ChannelSet::columnNames()).
    if (r.channels.position) for (double v : f.p) out->add_values(v);
    if (r.channels.orientation) for (double v : f.o) out->add_values(v);
    for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
      if (r.channels.hasSensor(c)) out->add_values(sensorChannel(f, c));
    }
    for (std::size_t j = 0; j < kJointCount; ++j) {
      if (r.channels.joint[j]) out->add_values(f.q[j]);
    }
  }
  return req;
}

StreamResult streamRecording(pb::Monitor::Stub& stub, const Recording& r, const pb::OpenStream& open, std::size_t batch,
                             const std::function<void(std::size_t)>& between, bool resume_after_stop) {
  StreamResult result;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
  auto stream = stub.Stream(&context);
  pb::StreamRequest req;
  *req.mutable_open() = open;
  pb::StreamResponse resp;
  const auto readUntilVerdicts = [&]() {
    while (stream->Read(&resp)) {
      if (resp.has_model_switched()) {
        result.switches.push_back(resp.model_switched());
        result.switch_before.push_back(result.verdicts.size());
        continue;
      }
      if (resp.has_verdicts()) {
        for (const auto& v : resp.verdicts().verdicts()) result.verdicts.push_back(v);
        return true;
      }
      if (resp.has_closed()) {
        result.closed = true;
        return true;
      }
      if (resp.has_resumed()) continue;
    }
    return false;
  };
  if (stream->Write(req) && stream->Read(&resp) && resp.has_opened()) {
    result.opened = resp.opened();
    for (std::size_t first = 0; first < r.frames.size(); first += batch) {
      if (!stream->Write(framesOf(r, first, batch)) || !readUntilVerdicts()) break;
      const std::size_t sent = std::min(first + batch, r.frames.size());
      if (resume_after_stop && sent < r.frames.size() &&
          result.verdicts.back().policy_state() == pb::POLICY_STATE_STOPPED) {
        pb::StreamRequest resume;
        resume.mutable_resume()->set_reason("test operator");
        if (!stream->Write(resume)) break;
        result.resumed_before.push_back(sent);
      }
      if (between) between(sent);
    }
    pb::StreamRequest close;
    close.mutable_close();
    if (stream->Write(close)) readUntilVerdicts();
  }
  stream->WritesDone();
  while (stream->Read(&resp)) {
  }
  result.status = stream->Finish();
  return result;
}

std::vector<PipelineStep> offlineReplay(std::shared_ptr<const PipelineModel> model, const Recording& r,
                                        std::shared_ptr<const Recording> reference, std::size_t first,
                                        const std::vector<std::size_t>& resumes) {
  ContactEventPipeline p(std::move(model), r.channels, {}, std::move(reference));
  p.setTimeOrigin(r.frames.front().t);
  std::vector<PipelineStep> steps;
  for (std::size_t i = first; i < r.frames.size(); ++i) {
    if (std::find(resumes.begin(), resumes.end(), i) != resumes.end()) p.resumeReactions();
    steps.push_back(p.process(r.frames[i]));
  }
  return steps;
}

void expectVerdictEquals(const pb::Verdict& v, const PipelineStep& s, const std::string& where) {
  EXPECT_TRUE(v.error().empty()) << where << ": " << v.error();
  EXPECT_EQ(v.t(), s.t) << where;
  EXPECT_EQ(static_cast<int>(v.label()), toId(s.verdict)) << where;
  EXPECT_EQ(v.detected(), s.detected) << where;
  EXPECT_EQ(v.classified(), s.classified) << where;
  EXPECT_EQ(v.window_ready(), s.window_ready) << where;
  EXPECT_NEAR(v.distance(), s.distance, 1e-12) << where;
  ASSERT_EQ(v.probability_size(), kContactClassCount) << where;
  for (int c = 0; c < static_cast<int>(kContactClassCount); ++c) EXPECT_NEAR(v.probability(c), s.probability[static_cast<std::size_t>(c)], 1e-12) << where;
  EXPECT_EQ(static_cast<int>(v.reaction().kind()), static_cast<int>(s.command.reaction) + 1) << where;
  EXPECT_EQ(v.reaction().stiffness_scale(), s.command.stiffness_scale) << where;
}

void ServerFixture::SetUp() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = std::string(info->test_suite_name()) + "_" + info->name();
  for (char& c : name) c = (c == '/') ? '_' : c;
  dir_ = freshTestDir("cep_server_" + name);
  db_ = dir_ / "cep.db";
}

void ServerFixture::TearDown() {
  if (server_) server_->shutdown();
  server_.reset();
  std::error_code ec;
  std::filesystem::remove_all(dir_, ec);
}

std::int64_t ServerFixture::publish(const ModelArtifact& artifact, bool activate) {
  registry::Registry reg(db_);
  registry::NewModel m;
  m.method = std::string(toString(artifact.method));
  m.params_json = "{}";
  m.metrics_json = "{}";
  std::string channels;
  for (const auto& c : artifact.channels.columnNames()) channels += (channels.empty() ? "" : ",") + c;
  m.channels = channels;
  m.artifact = serializeArtifact(artifact);
  const std::int64_t version = reg.publishModel(m);
  if (activate) reg.activateModel(version, "test", "server test", false);
  return version;
}

std::int64_t ServerFixture::publishCorrupt() {
  registry::Registry reg(db_);
  registry::NewModel m;
  m.method = "tbm";
  m.params_json = "{}";
  m.metrics_json = "{}";
  m.channels = "tau1";
  m.artifact = "{\"not\": \"an artifact\"}";
  return reg.publishModel(m);
}

void ServerFixture::importReference(Recording free_air, const std::string& task) {
  free_air.setMeta("kind", "free_air");
  free_air.setMeta("task", task);
  registry::Registry reg(db_);
  const auto imported = reg.importRecording(formatRecordingCsv(free_air), task + "_reference");
  reg.setTaskReference(task, imported.recording.id);
}

server::ClassifierServer& ServerFixture::start(const std::function<void(server::ClassifierServer::Options&)>& tweak) {
  server::ClassifierServer::Options o;
  o.listen = "127.0.0.1:0";
  o.http = "127.0.0.1:0";
  o.registry = db_;
  o.poll_ms = 50;
  if (tweak) tweak(o);
  server_ = std::make_unique<server::ClassifierServer>(o);
  server_->start();
  return *server_;
}

std::shared_ptr<grpc::Channel> ServerFixture::channel() const {
  return grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials());
}

std::unique_ptr<pb::Monitor::Stub> ServerFixture::stub() const { return pb::Monitor::NewStub(channel()); }

}  // namespace cep::test
