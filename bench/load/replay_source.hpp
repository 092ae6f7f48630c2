#pragma once
/// @file
/// A recording laid out for replay by the load generator: its signal columns (SPEC §3 names,
/// in the order of ChannelSet::columnNames) and every frame's values in that order, row-major,
/// so that filling a Frame message is one copy.

#include <cstddef>
#include <string>
#include <vector>

#include "cep/core/recording.hpp"

namespace cep::load {

/// One recording, ready to be replayed. Immutable once built; shared by the robots that replay it.
struct ReplaySource {
  std::string name;                  ///< the recording's file name
  std::vector<std::string> columns;  ///< the signal columns sent (no t, no ground truth)
  std::vector<double> values;        ///< frames × columns.size(), row-major
  std::size_t frames = 0;

  /// The values of frame `i` (0 <= i < frames): columns.size() doubles.
  const double* row(std::size_t i) const noexcept { return values.data() + i * columns.size(); }
};

/// Appends the values of the channels `channels` has, in the order of channels.columnNames().
void appendFrameValues(const Frame& f, const ChannelSet& channels, std::vector<double>& out);

/// The replay layout of `recording`. Throws InvalidArgument naming `name` when it has no frame
/// or no signal column.
ReplaySource makeReplaySource(const Recording& recording, std::string name);

}  // namespace cep::load
