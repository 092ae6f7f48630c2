#include "service_messages.hpp"

#include <cstdio>
#include <ctime>
#include <string_view>

#include "cep/core/recording_kind.hpp"

namespace cep::trainer {
namespace {

namespace pb = ::cep::v1;
using registry::JobInfo;
using registry::JobState;
using registry::ModelInfo;
using registry::ModelStatus;
using registry::RecordingInfo;

void fillChannels(const std::string& comma_separated, pb::ChannelSet* out) {
  std::string_view rest = comma_separated;
  while (!rest.empty()) {
    const auto comma = rest.find(',');
    const auto column = rest.substr(0, comma);
    if (!column.empty()) out->add_columns(std::string(column));
    if (comma == std::string_view::npos) break;
    rest.remove_prefix(comma + 1);
  }
}

pb::DetectionMethod toProtoMethod(const std::string& method) {
  if (method == "tbm") return pb::DETECTION_METHOD_TBM;
  if (method == "dbm") return pb::DETECTION_METHOD_DBM;
  if (method == "hybrid") return pb::DETECTION_METHOD_HYBRID;
  return pb::DETECTION_METHOD_UNSPECIFIED;
}

pb::JobState toProto(JobState s) {
  switch (s) {
    case JobState::kQueued:
      return pb::JOB_STATE_QUEUED;
    case JobState::kRunning:
      return pb::JOB_STATE_RUNNING;
    case JobState::kSucceeded:
      return pb::JOB_STATE_SUCCEEDED;
    case JobState::kFailed:
      return pb::JOB_STATE_FAILED;
    case JobState::kCancelled:
      return pb::JOB_STATE_CANCELLED;
    case JobState::kInterrupted:
      return pb::JOB_STATE_INTERRUPTED;
  }
  return pb::JOB_STATE_UNSPECIFIED;
}

pb::ModelStatus toProto(ModelStatus s) {
  switch (s) {
    case ModelStatus::kStaged:
      return pb::MODEL_STATUS_STAGED;
    case ModelStatus::kActive:
      return pb::MODEL_STATUS_ACTIVE;
    case ModelStatus::kRetired:
      return pb::MODEL_STATUS_RETIRED;
  }
  return pb::MODEL_STATUS_UNSPECIFIED;
}

}  // namespace

std::int64_t unixMs(const std::string& iso) {
  if (iso.empty()) return 0;
  std::tm tm{};
  int ms = 0;
  const int n = std::sscanf(iso.c_str(), "%d-%d-%dT%d:%d:%d.%dZ", &tm.tm_year, &tm.tm_mon, &tm.tm_mday, &tm.tm_hour,
                            &tm.tm_min, &tm.tm_sec, &ms);
  if (n < 6) return 0;
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  return static_cast<std::int64_t>(timegm(&tm)) * 1000 + (n == 7 ? ms : 0);
}

void toProto(const RecordingInfo& r, pb::RecordingInfo* out) {
  out->set_id(r.id);
  out->set_name(r.name);
  out->set_robot(r.robot);
  out->set_task(r.task);
  out->set_kind(r.kind ? std::string(toString(*r.kind)) : std::string());
  out->set_reference(r.reference);
  out->set_split(std::string(toString(r.split)));
  out->set_contacts(r.contacts);
  out->set_sample_rate_hz(r.sample_rate_hz);
  fillChannels(r.channels, out->mutable_channels());
  out->set_samples(r.samples);
  out->set_has_ground_truth(r.has_ground_truth);
  out->set_sha256(r.sha256);
  out->set_bytes(r.bytes);
  out->set_imported_at_unix_ms(unixMs(r.imported_at));
}

void toProto(const JobInfo& j, pb::Job* out) {
  out->set_id(j.id);
  out->set_kind(j.kind);
  out->set_spec_json(j.spec_json);
  out->set_state(toProto(j.state));
  out->set_progress(j.progress);
  out->set_stage(j.stage);
  out->set_error(j.error);
  out->set_created_at_unix_ms(unixMs(j.created_at));
  out->set_started_at_unix_ms(unixMs(j.started_at));
  out->set_finished_at_unix_ms(unixMs(j.finished_at));
  out->set_model_version(j.model_version.value_or(0));
}

void toProto(const ModelInfo& m, pb::Model* out) {
  out->set_version(m.version);
  out->set_method(toProtoMethod(m.method));
  out->set_params_json(m.params_json);
  fillChannels(m.channels, out->mutable_channels());
  for (const auto& [id, sha] : m.training_recordings) {
    auto* ref = out->add_training_recordings();
    ref->set_recording_id(id);
    ref->set_sha256(sha);
  }
  out->set_metrics_json(m.metrics_json);
  out->set_analysis_json(m.analysis_json);
  out->set_artifact_sha256(m.artifact_sha256);
  out->set_artifact_bytes(m.artifact_bytes);
  out->set_created_at_unix_ms(unixMs(m.created_at));
  out->set_status(toProto(m.status));
  out->set_parent_version(m.parent_version.value_or(0));
  out->set_job_id(m.job_id.value_or(0));
  out->set_hold_reason(m.hold_reason);
}

}  // namespace cep::trainer
