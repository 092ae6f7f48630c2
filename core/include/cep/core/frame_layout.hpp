#pragma once
/// @file
/// The order in which a robot stream sends its signal values (SPEC §2 channels named as the
/// recording CSV columns of SPEC §3), and the mapping of a row of values onto a Frame.

#include <array>
#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "cep/core/frame.hpp"

namespace cep {

/// A stream's value columns, in the order the robot sends them. Immutable value.
class FrameLayout {
 public:
  /// Number of signal columns of SPEC §3 (px..qz, tau1..tau7, fx..mz, q1..q7).
  static constexpr std::size_t kMaxColumns = 27;

  /// Parses column names ("px", "tau3", "fz", "q7", ...). Throws InvalidArgument naming the
  /// problem for an empty list, an unknown or repeated name, or an incomplete group (px py pz,
  /// qw qx qy qz and fx..mz each come whole, as in a recording).
  static FrameLayout parse(std::span<const std::string> columns);

  /// The channels the columns provide.
  const ChannelSet& channels() const noexcept { return channels_; }
  /// Number of values per frame.
  std::size_t size() const noexcept { return size_; }
  /// The column names, in stream order.
  std::vector<std::string> columnNames() const;

  /// Writes time `t` [s] and the values (one per column, stream order) into `frame`; fields
  /// of absent channels keep their values. No allocation. Throws InvalidArgument when the
  /// value count differs from size().
  void fill(double t, std::span<const double> values, Frame& frame) const;
  /// The inverse of fill(): writes the frame's values of the columns, in stream order, into
  /// `values`. No allocation. Throws InvalidArgument when values.size() differs from size().
  void extract(const Frame& frame, std::span<double> values) const;
  /// The layout of `channels`' columns in canonical order (ChannelSet::columnNames()).
  static FrameLayout of(const ChannelSet& channels);

 private:
  std::array<unsigned char, kMaxColumns> field_{};  ///< per stream column: the field id (see frame_layout.cpp)
  std::size_t size_ = 0;
  ChannelSet channels_;
};

}  // namespace cep
