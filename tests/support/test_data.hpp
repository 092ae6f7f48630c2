#pragma once
/// @file
/// Deterministic synthetic recordings for unit tests and benchmarks (not physics:
/// the MuJoCo twin provides realistic data).

#include <cstdint>
#include <vector>

#include "cep/core/recording.hpp"

namespace cep::test {

/// One synthetic contact to inject: a smooth bump on some channels.
struct SyntheticContact {
  double start_s = 1.0;        ///< onset [s]
  double duration_s = 0.5;     ///< length [s]
  double amplitude = 10.0;     ///< peak added to the affected channels [Nm or N]
  double rise_s = 0.1;         ///< rise time of the bump [s]
  ContactClass label = ContactClass::kControlContact;
};

/// A free-air-like run: smooth joint motion, noisy tau_ext and wrench, consistent p/o from q.
/// Same seed, same recording. Contacts add bumps and set label/event/contact_force columns.
Recording syntheticRecording(double duration_s, double rate_hz, std::uint32_t seed,
                             const std::vector<SyntheticContact>& contacts = {});

/// A 6-joint arm without wrist sensor or Cartesian pose at 200 Hz: tau1..6 and q1..6 of
/// syntheticRecording(0.5, 200, 3) only, metadata robot = six-joint, sample_rate_hz = 200.
Recording sixJointRecording();

}  // namespace cep::test
