#include "cep/sim/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "cep/core/error.hpp"

namespace cep::sim {
namespace {

// Knot velocities are clamped to kMaxSlopeRatio × the smaller neighbouring secant slope. A
// quintic Hermite segment with zero end accelerations and end slopes m0, m1 (relative to its
// secant) is monotone for all m0, m1 in [0, 15/7]; 2 keeps a margin.
constexpr double kMaxSlopeRatio = 2.0;

double knotVelocity(double h0, double d0, double h1, double d1) {
  // PCHIP (Fritsch–Carlson with Brodlie's weights): zero at extrema and pauses.
  if (d0 == 0.0 || d1 == 0.0 || (d0 > 0.0) != (d1 > 0.0)) return 0.0;
  const double w1 = 2.0 * h1 + h0;
  const double w2 = h1 + 2.0 * h0;
  const double v = (w1 + w2) / (w1 / d0 + w2 / d1);
  const double limit = kMaxSlopeRatio * std::min(std::abs(d0), std::abs(d1));
  return std::clamp(v, -limit, limit);
}

}  // namespace

Trajectory::Trajectory(std::vector<Waypoint> waypoints) : waypoints_(std::move(waypoints)) {
  const std::size_t n = waypoints_.size();
  if (n < 2) {
    throw InvalidArgument("trajectory: needs at least 2 waypoints, got " + std::to_string(n));
  }
  for (std::size_t i = 0; i < n; ++i) {
    const Waypoint& w = waypoints_[i];
    if (!std::isfinite(w.t_s))
      throw InvalidArgument("trajectory: waypoint " + std::to_string(i) + ": time is not finite");
    for (std::size_t j = 0; j < kJointCount; ++j) {
      if (!std::isfinite(w.q_rad[j])) {
        throw InvalidArgument("trajectory: waypoint " + std::to_string(i) + ": joint " + std::to_string(j + 1) +
                              " angle is not finite");
      }
    }
    if (i > 0 && !(w.t_s > waypoints_[i - 1].t_s)) {
      throw InvalidArgument("trajectory: waypoint " + std::to_string(i) + ": time " + std::to_string(w.t_s) +
                            " s is not after waypoint " + std::to_string(i - 1) + "'s " +
                            std::to_string(waypoints_[i - 1].t_s) + " s");
    }
  }
  knot_qd_.assign(n, Joints{});
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const double h0 = waypoints_[i].t_s - waypoints_[i - 1].t_s;
    const double h1 = waypoints_[i + 1].t_s - waypoints_[i].t_s;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      const double d0 = (waypoints_[i].q_rad[j] - waypoints_[i - 1].q_rad[j]) / h0;
      const double d1 = (waypoints_[i + 1].q_rad[j] - waypoints_[i].q_rad[j]) / h1;
      knot_qd_[i][j] = knotVelocity(h0, d0, h1, d1);
    }
  }
}

JointState Trajectory::at(double t_s) const noexcept {
  JointState st;
  if (!(t_s > waypoints_.front().t_s)) {
    st.q = waypoints_.front().q_rad;
    return st;
  }
  if (t_s >= waypoints_.back().t_s) {
    st.q = waypoints_.back().q_rad;
    return st;
  }
  // Segment k with t_k <= t < t_{k+1}; at a knot time this is the segment starting there (s = 0).
  const auto it = std::upper_bound(waypoints_.begin(), waypoints_.end(), t_s,
                                   [](double t, const Waypoint& w) { return t < w.t_s; });
  const std::size_t k = static_cast<std::size_t>(it - waypoints_.begin()) - 1;
  const Waypoint& a = waypoints_[k];
  const Waypoint& b = waypoints_[k + 1];
  const double h = b.t_s - a.t_s;
  const double s = (t_s - a.t_s) / h;
  const double s2 = s * s;
  const double s3 = s2 * s;
  const double s4 = s3 * s;
  const double s5 = s4 * s;
  // Quintic Hermite basis with zero end accelerations: H1 blends the positions, G0 and G1
  // carry the start and end velocities.
  const double h1 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
  const double h1d = 30.0 * s2 - 60.0 * s3 + 30.0 * s4;
  const double h1dd = 60.0 * s - 180.0 * s2 + 120.0 * s3;
  const double g0 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
  const double g0d = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4;
  const double g0dd = -36.0 * s + 96.0 * s2 - 60.0 * s3;
  const double g1 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
  const double g1d = -12.0 * s2 + 28.0 * s3 - 15.0 * s4;
  const double g1dd = -24.0 * s + 84.0 * s2 - 60.0 * s3;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const double dq = b.q_rad[j] - a.q_rad[j];
    const double m0 = h * knot_qd_[k][j];
    const double m1 = h * knot_qd_[k + 1][j];
    st.q[j] = a.q_rad[j] + dq * h1 + m0 * g0 + m1 * g1;
    st.qd[j] = (dq * h1d + m0 * g0d + m1 * g1d) / h;
    st.qdd[j] = (dq * h1dd + m0 * g0dd + m1 * g1dd) / (h * h);
  }
  return st;
}

double Trajectory::duration() const noexcept {
  return waypoints_.back().t_s;
}

const std::vector<Waypoint>& Trajectory::waypoints() const noexcept {
  return waypoints_;
}

double forceMagnitude(const Interaction& i, double t_s) noexcept {
  const double u = t_s - i.start_s;
  const double d = i.duration_s;
  if (!(u > 0.0) || !(u < d)) return 0.0;
  const double rise = i.type == InteractionType::kTap ? 0.5 * d : std::min(i.rise_s, 0.5 * d);
  const double peak = std::max(0.0, i.peak_n);
  if (!(rise > 0.0)) return peak;
  const double edge = std::min(u, d - u);  // time since onset, or until the end
  if (edge >= rise) return peak;
  return peak * 0.5 * (1.0 - std::cos(std::numbers::pi * edge / rise));
}

Vec3 interactionForce(const Interaction& i, double t_s) noexcept {
  const double f = forceMagnitude(i, t_s);
  const double norm = std::hypot(i.direction[0], i.direction[1], i.direction[2]);
  if (f == 0.0 || !(norm > 0.0) || !std::isfinite(norm)) return {0.0, 0.0, 0.0};
  double scale = f / norm;
  if (i.type == InteractionType::kPull) scale = -scale;
  Vec3 force{scale * i.direction[0], scale * i.direction[1], scale * i.direction[2]};
  if (i.type == InteractionType::kGuide) {
    const double x = std::clamp((t_s - i.start_s) / i.duration_s, 0.0, 1.0);
    const double angle = i.turn_rad * x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
    const double c = std::cos(angle);
    const double sn = std::sin(angle);
    force = {c * force[0] - sn * force[1], sn * force[0] + c * force[1], force[2]};
  }
  return force;
}

}  // namespace cep::sim
