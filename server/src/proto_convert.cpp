#include "proto_convert.hpp"

#include <string>

#include "cep/core/error.hpp"

namespace cep::server {

pb::ReactionKind toProto(Reaction r) noexcept {
  return static_cast<pb::ReactionKind>(static_cast<int>(r) + 1);
}

pb::PolicyState toProto(PolicyState s) noexcept {
  return static_cast<pb::PolicyState>(static_cast<int>(s) + 1);
}

pb::ContactClass toProto(ContactClass c) noexcept { return static_cast<pb::ContactClass>(toId(c)); }

pb::DetectionMethod toProto(DetectionMethod m) noexcept {
  switch (m) {
    case DetectionMethod::kTbm: return pb::DETECTION_METHOD_TBM;
    case DetectionMethod::kDbm: return pb::DETECTION_METHOD_DBM;
    case DetectionMethod::kHybrid: return pb::DETECTION_METHOD_HYBRID;
  }
  return pb::DETECTION_METHOD_UNSPECIFIED;
}

namespace {

Reaction reactionOf(pb::ReactionKind kind, const char* field) {
  switch (kind) {
    case pb::REACTION_KIND_CONTINUE: return Reaction::kContinue;
    case pb::REACTION_KIND_COMPLIANT: return Reaction::kCompliant;
    case pb::REACTION_KIND_STOP: return Reaction::kStop;
    case pb::REACTION_KIND_RETRACT: return Reaction::kRetract;
    default: break;
  }
  throw InvalidArgument(std::string("policy.") + field + ": reaction kind " + std::to_string(static_cast<int>(kind)) +
                        " is not CONTINUE, COMPLIANT, STOP or RETRACT");
}

}  // namespace

ReactionPolicyConfig applyOverrides(const pb::ReactionPolicyOverrides& o, ReactionPolicyConfig c) {
  if (o.has_on_collision()) c.on_collision = reactionOf(o.on_collision(), "on_collision");
  if (o.has_on_control()) c.on_control = reactionOf(o.on_control(), "on_control");
  if (o.has_on_task()) c.on_task = reactionOf(o.on_task(), "on_task");
  if (o.has_compliant_stiffness_scale()) c.compliant_stiffness_scale = o.compliant_stiffness_scale();
  if (o.has_compliant_hold_s()) c.compliant_hold_s = o.compliant_hold_s();
  if (o.has_retract_duration_s()) c.retract_duration_s = o.retract_duration_s();
  if (o.has_retract_speed_rad_s()) c.retract_speed_rad_s = o.retract_speed_rad_s();
  if (o.has_retract_min_torque_nm()) c.retract_min_torque_nm = o.retract_min_torque_nm();
  if (o.has_tap_to_resume()) c.tap_to_resume = o.tap_to_resume();
  if (o.has_tap_max_s()) c.tap_max_s = o.tap_max_s();
  if (o.has_tap_min_s()) c.tap_min_s = o.tap_min_s();
  try {
    c.validate();
  } catch (const InvalidArgument& e) {
    throw InvalidArgument("policy: " + reason(e));
  }
  return c;
}

void toProto(const ReactionPolicyConfig& c, pb::ReactionPolicy* out) {
  out->set_on_collision(toProto(c.on_collision));
  out->set_on_control(toProto(c.on_control));
  out->set_on_task(toProto(c.on_task));
  out->set_compliant_stiffness_scale(c.compliant_stiffness_scale);
  out->set_compliant_hold_s(c.compliant_hold_s);
  out->set_retract_duration_s(c.retract_duration_s);
  out->set_retract_speed_rad_s(c.retract_speed_rad_s);
  out->set_retract_min_torque_nm(c.retract_min_torque_nm);
  out->set_tap_to_resume(c.tap_to_resume);
  out->set_tap_max_s(c.tap_max_s);
  out->set_tap_min_s(c.tap_min_s);
}

void toProto(const SessionVerdict& v, std::uint32_t compute_us, pb::Verdict* out) {
  out->Clear();
  const PipelineStep& s = v.step;
  out->set_seq(v.seq);
  out->set_t(v.t);
  out->set_label(toProto(s.verdict));
  for (double p : s.probability) out->add_probability(p);
  out->set_detected(s.detected);
  out->set_classified(s.classified);
  out->set_window_ready(s.window_ready);
  out->set_distance(s.distance);
  pb::Reaction* r = out->mutable_reaction();
  r->set_kind(toProto(s.command.reaction));
  r->set_stiffness_scale(s.command.stiffness_scale);
  if (s.command.reaction == Reaction::kRetract) {
    for (double d : s.command.retract_direction) r->add_retract_direction(d);
    r->set_retract_speed_rad_s(s.command.retract_speed_rad_s);
  }
  r->set_resumed(s.command.resumed);
  out->set_policy_state(toProto(v.policy_state));
  out->set_model_version(v.model_version);
  out->set_compute_us(compute_us);
  if (!v.error.empty()) out->set_error(v.error);
  out->set_dropped_before(v.dropped_before);
}

void toProto(const ContactEventInfo& e, pb::ContactEvent* out) {
  out->set_start_seq(e.start_seq);
  out->set_start_t(e.start_t);
  out->set_end_seq(e.end_seq);
  out->set_end_t(e.end_t);
  out->set_label(toProto(e.label));
  out->set_onset_to_verdict_s(e.onset_to_verdict_s);
  out->set_peak_tau_ext_norm_nm(e.peak_tau_ext_norm_nm);
  out->set_peak_force_n(e.peak_force_n);
  out->set_peak_torque_nm(e.peak_torque_nm);
  out->set_reaction(toProto(e.reaction));
}

void toProto(const ModelSwitch& m, pb::ModelSwitched* out) {
  out->set_from_version(m.from_version);
  out->set_to_version(m.to_version);
  out->set_at_seq(m.at_seq);
  out->set_shadow_started_seq(m.shadow_started_seq);
}

}  // namespace cep::server
