#pragma once
/// @file
/// A recording as a picture (thesis Fig. 3.8): tau_ext, wrist force and torque, and the
/// ground-truth labels over time, written as a self-contained SVG.

#include <cstddef>
#include <string>

#include "cep/core/recording.hpp"

namespace cep::sim {

struct PlotOptions {
  double width_px = 1200.0;          ///< drawing width [px]
  double panel_height_px = 180.0;    ///< height of each signal panel [px]
  std::size_t max_points = 2000;     ///< per series; longer series are reduced to min/max per bucket
  std::string title;                 ///< defaults to the recording's task and kind
};

/// SVG text of the plot: panels for tau1..tau7 [N·m], fx fy fz [N], mx my mz [N·m] (only the
/// channels present), and a band of the `label` column (none/task/control/collision/unlabelled)
/// with `contact_force` [N] when present. Throws InvalidArgument for an empty recording.
std::string plotRecordingSvg(const Recording& recording, const PlotOptions& options = {});

}  // namespace cep::sim
