#include "replay_source.hpp"

#include "cep/core/error.hpp"

namespace cep::load {

void appendFrameValues(const Frame& f, const ChannelSet& channels, std::vector<double>& out) {
  if (channels.position) out.insert(out.end(), f.p.begin(), f.p.end());
  if (channels.orientation) out.insert(out.end(), f.o.begin(), f.o.end());
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
    if (channels.hasSensor(c)) out.push_back(sensorChannel(f, c));
  }
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (channels.joint[j]) out.push_back(f.q[j]);
  }
}

ReplaySource makeReplaySource(const Recording& recording, std::string name) {
  ReplaySource s;
  s.name = std::move(name);
  s.columns = recording.channels.columnNames();
  if (recording.frames.empty()) throw InvalidArgument("recording '" + s.name + "' has no frame to replay");
  if (s.columns.empty()) throw InvalidArgument("recording '" + s.name + "' has no signal column to replay");
  s.frames = recording.frames.size();
  s.values.reserve(s.frames * s.columns.size());
  for (const Frame& f : recording.frames) appendFrameValues(f, recording.channels, s.values);
  return s;
}

}  // namespace cep::load
