#include "cep/server/session.hpp"

#include <cmath>
#include <utility>

#include "cep/core/error.hpp"

namespace cep::server {
namespace {

std::uint8_t code(auto e) { return static_cast<std::uint8_t>(e); }

/// Reactions ordered by how much they take from the task: stop and retract > compliant > continue.
int strength(Reaction r) {
  switch (r) {
    case Reaction::kContinue: return 0;
    case Reaction::kCompliant: return 1;
    case Reaction::kStop:
    case Reaction::kRetract: return 2;
  }
  return 0;
}

double norm3(const double* v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

}  // namespace

Session::Session(SessionSpec spec, std::shared_ptr<const ServedModel> model, const ModelSource* source,
                 std::shared_ptr<const TaskReference> reference, SessionObserver* observer)
    : spec_(std::move(spec)), model_(std::move(model)), source_(spec_.pinned ? nullptr : source),
      reference_(std::move(reference)), observer_(observer) {
  if (!model_ || !model_->model) throw InvalidArgument("session: no model");
  // Read before building: a version activated while this session opens is adopted at once.
  if (source_) seen_generation_ = source_->generation();
  pipeline_ = makePipeline(*model_);
  if (spec_.start_stopped) pipeline_->holdReactions();
  stats_.model_version.store(model_->version, std::memory_order_relaxed);
}

std::unique_ptr<ContactEventPipeline> Session::makePipeline(const ServedModel& model) const {
  const ModelArtifact& a = model.model->artifact();
  if (std::abs(a.features.sample_rate_hz - spec_.sample_rate_hz) > 1e-6 * a.features.sample_rate_hz) {
    throw InvalidArgument("model version " + std::to_string(model.version) + " is trained at " +
                          std::to_string(a.features.sample_rate_hz) + " Hz, the stream runs at " +
                          std::to_string(spec_.sample_rate_hz) + " Hz");
  }
  std::shared_ptr<const Recording> reference;
  if (a.dbm) {
    if (!reference_) {
      throw InvalidArgument("model version " + std::to_string(model.version) + " (" + std::string(toString(a.method)) +
                            ") needs the reference run of the stream's task" +
                            (spec_.task.empty() ? std::string(", and the stream named no task")
                                                : ", and task '" + spec_.task + "' has none"));
    }
    reference = reference_->recording;
  }
  try {
    return std::make_unique<ContactEventPipeline>(model.model, spec_.layout.channels(), spec_.policy, reference);
  } catch (const InvalidArgument& e) {
    throw InvalidArgument("model version " + std::to_string(model.version) + ": " + reason(e));
  }
}

void Session::reject(SessionVerdict& out, std::string why) {
  out.error = std::move(why);
  out.step = pipeline_->last();
  out.policy_state = pipeline_->policyState();
  out.model_version = model_->version;
  stats_.rejected.fetch_add(1, std::memory_order_relaxed);
}

void Session::process(const FrameIn& in, SessionVerdict& out) {
  stats_.frames.fetch_add(1, std::memory_order_relaxed);
  out.seq = in.seq;
  out.t = in.t;
  out.dropped_before = 0;
  out.error.clear();
  if (have_seq_ && in.seq <= last_seq_) {
    reject(out, "sequence number " + std::to_string(in.seq) + " does not increase (previous " +
                    std::to_string(last_seq_) + ")");
    return;
  }
  if (have_seq_ && in.seq > last_seq_ + 1) {
    out.dropped_before = in.seq - last_seq_ - 1;
    stats_.dropped.fetch_add(out.dropped_before, std::memory_order_relaxed);
  }
  have_seq_ = true;
  last_seq_ = in.seq;
  if (in.values.size() != spec_.layout.size()) {
    reject(out, "frame " + std::to_string(in.seq) + ": " + std::to_string(in.values.size()) +
                    " values, the stream declared " + std::to_string(spec_.layout.size()) + " columns");
    return;
  }
  spec_.layout.fill(in.t, in.values, frame_);
  if (started_ && source_ && source_->generation() != seen_generation_) adoptNewerModel(in.seq);
  try {
    pipeline_->process(frame_);
  } catch (const InvalidArgument& e) {
    reject(out, "frame " + std::to_string(in.seq) + ": " + reason(e));
    return;
  }
  if (!started_) {
    started_ = true;
    t0_ = in.t;
    rate_window_t_ = in.t;
  }
  if (shadow_) advanceShadow(in.seq);
  out.step = pipeline_->last();
  out.policy_state = pipeline_->policyState();
  out.model_version = model_->version;
  track(out);
}

void Session::adoptNewerModel(std::uint64_t seq) {
  seen_generation_ = source_->generation();
  std::shared_ptr<const ServedModel> next = source_->active();
  if (!next) return;  // nothing active any more: keep serving what runs
  if (next->version == model_->version) {  // e.g. a rollback during the warm-up
    shadow_.reset();
    shadow_model_.reset();
    return;
  }
  if ((shadow_model_ && next->version == shadow_model_->version) || next->version == refused_version_) return;
  try {
    auto shadow = makePipeline(*next);
    shadow->setTimeOrigin(t0_);
    shadow_ = std::move(shadow);
    shadow_model_ = std::move(next);
    shadow_started_seq_ = seq;
  } catch (const Error& e) {
    shadow_.reset();
    shadow_model_.reset();
    refused_version_ = next->version;
    if (observer_) observer_->switchRefused(next->version, reason(e));
  }
}

void Session::advanceShadow(std::uint64_t seq) {
  try {
    shadow_->process(frame_);
  } catch (const InvalidArgument& e) {
    // The frame suits the running model but not the new one: a replay from the shadow's
    // start would differ, so this stream keeps its version.
    refused_version_ = shadow_model_->version;
    if (observer_) observer_->switchRefused(shadow_model_->version, reason(e));
    shadow_.reset();
    shadow_model_.reset();
    return;
  }
  // The switch waits for a warm window, and for the running policy to be nominal or in the
  // state the new one is in, so a swap never releases a stop or ends a compliant phase by
  // itself (an operator's resume re-arms both pipelines).
  const PolicyState running = pipeline_->policyState();
  if (!shadow_->last().window_ready || (running != PolicyState::kNominal && running != shadow_->policyState())) return;
  switched_ = ModelSwitch{model_->version, shadow_model_->version, seq, shadow_started_seq_};
  pipeline_ = std::move(shadow_);
  model_ = std::move(shadow_model_);
  stats_.model_version.store(model_->version, std::memory_order_relaxed);
  if (observer_) observer_->modelSwitched(*switched_);
}

void Session::track(const SessionVerdict& out) {
  const PipelineStep& s = out.step;
  const Reaction reaction = s.command.reaction;
  stats_.verdicts[toId(s.verdict)].fetch_add(1, std::memory_order_relaxed);
  stats_.reactions[code(reaction)].fetch_add(1, std::memory_order_relaxed);
  stats_.label.store(code(s.verdict), std::memory_order_relaxed);
  stats_.reaction.store(code(reaction), std::memory_order_relaxed);
  stats_.policy_state.store(code(out.policy_state), std::memory_order_relaxed);
  if (out.t - rate_window_t_ >= 1.0) {
    const std::uint64_t frames = stats_.frames.load(std::memory_order_relaxed);
    stats_.frame_rate_hz.store(static_cast<double>(frames - rate_window_frames_) / (out.t - rate_window_t_),
                               std::memory_order_relaxed);
    rate_window_t_ = out.t;
    rate_window_frames_ = frames;
  }

  if (s.detected) {
    const bool onset = !in_event_;
    if (onset) {
      in_event_ = true;
      event_ = ContactEventInfo{};
      event_.start_seq = out.seq;
      event_.start_t = out.t;
    }
    event_.end_seq = out.seq;
    event_.end_t = out.t;
    double tau2 = 0.0;
    for (double v : frame_.tau_ext) tau2 += v * v;
    event_.peak_tau_ext_norm_nm = std::max(event_.peak_tau_ext_norm_nm, std::sqrt(tau2));
    event_.peak_force_n = std::max(event_.peak_force_n, norm3(&frame_.w[0]));
    event_.peak_torque_nm = std::max(event_.peak_torque_nm, norm3(&frame_.w[3]));
    if (event_.label == ContactClass::kNone && s.verdict != ContactClass::kNone) {
      event_.label = s.verdict;
      event_.onset_to_verdict_s = out.t - event_.start_t;
    }
    if (strength(reaction) > strength(event_.reaction)) event_.reaction = reaction;
    if (onset && observer_) observer_->contactStarted(event_);
  } else if (in_event_) {
    in_event_ = false;
    if (observer_) observer_->contactEnded(event_);
  }
  if (reaction != last_reaction_) {
    const Reaction from = last_reaction_;
    last_reaction_ = reaction;
    if (observer_) observer_->reactionChanged(out, from);
  }
}

PolicyState Session::policyState() const noexcept { return pipeline_->policyState(); }

PolicyState Session::resume() noexcept {
  const PolicyState before = pipeline_->policyState();
  pipeline_->resumeReactions();
  if (shadow_) shadow_->resumeReactions();
  return before;
}

std::optional<ModelSwitch> Session::takeSwitch() noexcept {
  std::optional<ModelSwitch> s = switched_;
  switched_.reset();
  return s;
}

std::optional<ContactEventInfo> Session::openEvent() const noexcept {
  if (!in_event_) return std::nullopt;
  return event_;
}

}  // namespace cep::server
