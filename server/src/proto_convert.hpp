#pragma once
/// @file
/// Conversions between the Monitor messages (proto/cep/v1/monitor.proto) and the server's
/// value types: the only place that knows both.

#include <cstdint>

#include "cep/core/model_artifact.hpp"
#include "cep/core/reaction_policy.hpp"
#include "cep/server/session.hpp"
#include "cep/v1/monitor.pb.h"

namespace cep::server {

namespace pb = ::cep::v1;

pb::ReactionKind toProto(Reaction r) noexcept;
pb::PolicyState toProto(PolicyState s) noexcept;
pb::ContactClass toProto(ContactClass c) noexcept;
pb::DetectionMethod toProto(DetectionMethod m) noexcept;

/// `base` with the fields `overrides` sets. Throws InvalidArgument naming the field for an
/// unspecified or out-of-range value (ReactionPolicyConfig::validate()).
ReactionPolicyConfig applyOverrides(const pb::ReactionPolicyOverrides& overrides, ReactionPolicyConfig base);
void toProto(const ReactionPolicyConfig& policy, pb::ReactionPolicy* out);

/// Fills a verdict message (cleared first); `compute_us` is the server time of the frame.
void toProto(const SessionVerdict& verdict, std::uint32_t compute_us, pb::Verdict* out);
void toProto(const ContactEventInfo& event, pb::ContactEvent* out);
void toProto(const ModelSwitch& change, pb::ModelSwitched* out);

}  // namespace cep::server
