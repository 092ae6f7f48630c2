#pragma once
/// @file
/// Registry rows as cep.v1 messages: the one file of the trainer's services that knows both
/// (trainer_services.cpp uses it). Private to cep::trainer_service.

#include <cstdint>
#include <string>

#include "cep/registry/registry.hpp"
#include "cep/v1/registry.pb.h"
#include "cep/v1/trainer.pb.h"

namespace cep::trainer {

/// "2026-12-12T17:03:00.123Z" -> ms since the Unix epoch; 0 for "" or an unreadable value.
std::int64_t unixMs(const std::string& iso);

void toProto(const registry::RecordingInfo& r, ::cep::v1::RecordingInfo* out);
void toProto(const registry::JobInfo& j, ::cep::v1::Job* out);
void toProto(const registry::ModelInfo& m, ::cep::v1::Model* out);

}  // namespace cep::trainer
