#pragma once
// Planning helpers shared by the dataset generators (internal to cep_sim): the seeded random
// numbers, the waypoint builder, the planned recording and its references. The paper set lives
// in dataset_paper*.cpp, the painting set in dataset_painting.cpp, the selection and split in
// dataset.cpp, the parallel writer in dataset_writer.cpp.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "cep/sim/dataset.hpp"
#include "cep/sim/kinematics.hpp"
#include "cep/sim/scenario.hpp"

namespace cep::sim::planning {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kStylusLen = kStylusLengthM;  // the default stylus [m]
inline constexpr double kRollerLen = 0.15;            // paint roller length [m]
inline constexpr double kSpeedMargin = 0.8;           // fraction of the joint speed limit the planner aims at
inline constexpr double kTableRepeatM = 0.0002;       // a bolted table's top from run to run: within ±0.2 mm

/// A seeded generator with portable uniform draws (the same numbers on every platform).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : g_(seed) {}
  double uniform(double a, double b) { return a + (b - a) * (static_cast<double>(g_() >> 11) * 0x1.0p-53); }
  double sign() { return (g_() & 1U) != 0 ? 1.0 : -1.0; }

 private:
  std::mt19937_64 g_;
};

/// SplitMix64's finaliser: derives independent seeds from one.
inline std::uint64_t mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

/// Trajectory building: waypoints with segment times that respect the arm's speed limits.
class Path {
 public:
  explicit Path(const Joints& start) { w_.push_back({0.0, start}); }
  /// Moves to q in at least dt seconds (longer if the joints need it).
  double to(const Joints& q, double dt) {
    const Joints& last = w_.back().q_rad;
    double need = dt;
    for (std::size_t i = 0; i < kJointCount; ++i) {
      need = std::max(need, 2.2 * std::abs(q[i] - last[i]) / (kSpeedMargin * kJointSpeedLimitRadPerS[i]));
    }
    need = std::ceil(need * 100.0 - 1e-9) / 100.0;  // whole centiseconds: readable files
    w_.push_back({now() + need, q});
    return need;
  }
  /// Moves to q in exactly dt seconds (the caller checked the speed).
  void exactly(const Joints& q, double dt) { w_.push_back({now() + dt, q}); }
  void hold(double dt) { w_.push_back({now() + dt, w_.back().q_rad}); }
  double now() const { return w_.back().t_s; }
  const Joints& last() const { return w_.back().q_rad; }
  std::vector<Waypoint> waypoints() const { return w_; }

 private:
  std::vector<Waypoint> w_;
};

/// A planned contact interval [start, end] [s].
using Interval = std::pair<double, double>;

/// One planned recording.
struct Plan {
  Scenario s;
  std::string group;
  std::vector<Interval> contacts;
  std::string ref_of;  // for a generated reference: the name of its recording
};

/// A scenario with its name, task, kind and seed set, everything else at the defaults.
Scenario base(const std::string& name, const std::string& task, RecordingKind kind, std::uint64_t seed);

/// Sets the trajectory of `p` and a duration `tail` seconds past its end (rounded up to 0.1 s).
void finish(Scenario& s, const Path& p, double tail = 0.6);

/// A free-air reference of a contact scenario: same trajectory, no dummy, no boxes, no hand
/// forces, the table lowered out of reach; another seed (another run of the same robot).
Plan referenceOf(const Plan& p, std::uint64_t seed);

/// The reference of a task-contact scenario: the same trajectory in the same world set up
/// again, no dummy and no hand forces; another seed.
Plan taskReferenceOf(const Plan& p, std::uint64_t seed);

/// Draws the dummy's tissue stiffness and damping for part 0 head, 1 shoulder, 2 arm.
void tissueOf(Rng& rng, int part, DummySpec& d);

/// The paper set (SPEC §8): free-air motions, control contacts, collisions, task contacts,
/// mixed recordings and their references, in that order.
void paperSet(std::uint64_t seed, std::vector<Plan>& out);
/// The paper set's 12 collision recordings and their free-air references.
void paperCollisions(Rng& rng, std::uint64_t seed, std::vector<Plan>& out);
/// The paper set's task-contact and mixed recordings and their task references.
void paperTasks(Rng& rng, std::uint64_t seed, std::vector<Plan>& out);
/// A random hand interaction of `type` on `body` from `start` [s], at most `max_len` [s] long.
Interaction randomInteraction(Rng& rng, InteractionType type, const std::string& body, double start, double max_len);

/// The painting set: the reference, its free-air run and 20 trials per contact type.
void paintingSet(std::uint64_t seed, std::vector<Plan>& out);

}  // namespace cep::sim::planning
