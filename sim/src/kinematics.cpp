#include "cep/sim/kinematics.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/number_format.hpp"
#include "cep/sim/arm_geometry.hpp"
#include "cep/sim/sensing.hpp"
#include "vec_ops.hpp"

namespace cep::sim {
namespace {

constexpr double kPi = std::numbers::pi;

Mat3 jointRotation(JointAxis axis, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return axis == JointAxis::kZ ? Mat3{c, -s, 0, s, c, 0, 0, 0, 1} : Mat3{c, 0, s, 0, 1, 0, -s, 0, c};
}

std::string point(const Vec3& p) {
  return "(" + toShortest(p[0]) + ", " + toShortest(p[1]) + ", " + toShortest(p[2]) + ") m";
}

// --- toolDownSwung: the tool tip and axis held while joint 3 swings -----------------------

using Residual6 = std::array<double, 6>;

double norm6(const Residual6& e) {
  double n = 0.0;
  for (double v : e) n += v * v;
  return std::sqrt(n);
}

// One Gauss-Newton step over joints kFree: (J^T J) dq = -J^T e by elimination with partial
// pivoting, J by central differences.
template <class ResidualFn>
void gaussNewtonStep(Joints& q, const ResidualFn& residual, const Residual6& e) {
  constexpr std::array<std::size_t, 5> kFree{0, 1, 3, 4, 5};
  std::array<Residual6, 5> jac{};  // columns: d e / d q_free[c]
  for (std::size_t c = 0; c < 5; ++c) {
    Joints qp = q, qm = q;
    qp[kFree[c]] += 1e-7;
    qm[kFree[c]] -= 1e-7;
    const Residual6 ep = residual(qp), em = residual(qm);
    for (std::size_t r = 0; r < 6; ++r) jac[c][r] = (ep[r] - em[r]) / 2e-7;
  }
  std::array<std::array<double, 6>, 5> m{};
  for (std::size_t a = 0; a < 5; ++a) {
    for (std::size_t b = 0; b < 5; ++b)
      for (std::size_t r = 0; r < 6; ++r) m[a][b] += jac[a][r] * jac[b][r];
    for (std::size_t r = 0; r < 6; ++r) m[a][5] -= jac[a][r] * e[r];
  }
  for (std::size_t c = 0; c < 5; ++c) {
    std::size_t piv = c;
    for (std::size_t r = c + 1; r < 5; ++r)
      if (std::abs(m[r][c]) > std::abs(m[piv][c])) piv = r;
    std::swap(m[c], m[piv]);
    if (std::abs(m[c][c]) < 1e-14) throw InvalidArgument("kinematics: a singular arm pose with the elbow swung out");
    for (std::size_t r = c + 1; r < 5; ++r) {
      const double f = m[r][c] / m[c][c];
      for (std::size_t k = c; k < 6; ++k) m[r][k] -= f * m[c][k];
    }
  }
  std::array<double, 5> dq{};
  for (std::size_t c = 5; c-- > 0;) {
    double v = m[c][5];
    for (std::size_t k = c + 1; k < 5; ++k) v -= m[c][k] * dq[k];
    dq[c] = v / m[c][c];
  }
  for (std::size_t c = 0; c < 5; ++c) q[kFree[c]] += dq[c];
}

// --- solveToolPose: damped least squares over all seven joints ------------------------------

// An orientation error of 1 rad weighs as 0.2 m of the tip's position error.
constexpr double kAngleWeightM = 0.2;
constexpr double kIkTolerance = 1e-9;
constexpr int kIkIterations = 400;

struct IkGoal {
  Vec3 p{};
  std::optional<Mat3> r;
  double tool = kStylusLengthM;
};

Mat3 matrixOf(const Quat& q) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  return {1 - 2 * (y * y + z * z), 2 * (x * y - w * z),     2 * (x * z + w * y),
          2 * (x * y + w * z),     1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
          2 * (x * z - w * y),     2 * (y * z + w * x),     1 - 2 * (x * x + y * y)};
}

Mat3 transposeOf(const Mat3& r) {
  return {r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]};
}

// Rotation vector (axis × angle, base frame) of r.
Vec3 rotationVector(const Mat3& r) {
  const Quat q = continuousQuaternion(r, {1, 0, 0, 0});
  const double s = std::sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  const double k = s < 1e-12 ? 2.0 : 2.0 * std::atan2(s, q[0]) / s;
  return {q[1] * k, q[2] * k, q[3] * k};
}

struct IkError {
  std::array<double, 6> e{};  // position error, then the weighted rotation vector
  double position_m = 0.0;
  double angle_rad = 0.0;
  double cost = 0.0;  // |e|²
};

IkError ikError(const IkGoal& g, const ArmPoints& a) {
  IkError out;
  for (std::size_t i = 0; i < 3; ++i) out.e[i] = g.p[i] - a.tip[i];
  out.position_m = std::sqrt(out.e[0] * out.e[0] + out.e[1] * out.e[1] + out.e[2] * out.e[2]);
  if (g.r) {
    const Vec3 w = rotationVector(mul(*g.r, transposeOf(a.rot[6])));
    for (std::size_t i = 0; i < 3; ++i) out.e[3 + i] = kAngleWeightM * w[i];
    out.angle_rad = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  }
  for (double v : out.e) out.cost += v * v;
  return out;
}

// Solves (J J^T + lambda² I) y = e for the m rows in use, then dq = J^T y.
Joints dampedStep(const std::array<std::array<double, kJointCount>, 6>& jac, const IkError& err, std::size_t m,
                  double lambda) {
  std::array<std::array<double, 7>, 6> a{};
  for (std::size_t r = 0; r < m; ++r) {
    for (std::size_t c = 0; c < m; ++c) {
      for (std::size_t j = 0; j < kJointCount; ++j) a[r][c] += jac[r][j] * jac[c][j];
    }
    a[r][r] += lambda * lambda;
    a[r][m] = err.e[r];
  }
  for (std::size_t c = 0; c < m; ++c) {  // the matrix is symmetric positive definite: no pivoting
    for (std::size_t r = c + 1; r < m; ++r) {
      const double f = a[r][c] / a[c][c];
      for (std::size_t k = c; k <= m; ++k) a[r][k] -= f * a[c][k];
    }
  }
  std::array<double, 6> y{};
  for (std::size_t c = m; c-- > 0;) {
    double v = a[c][m];
    for (std::size_t k = c + 1; k < m; ++k) v -= a[c][k] * y[k];
    y[c] = v / a[c][c];
  }
  Joints dq{};
  for (std::size_t j = 0; j < kJointCount; ++j)
    for (std::size_t r = 0; r < m; ++r) dq[j] += jac[r][j] * y[r];
  return dq;
}

// Geometric Jacobian of the tip (rows 0-2) and of the tool's rotation (rows 3-5, weighted).
std::array<std::array<double, kJointCount>, 6> jacobian(const ArmPoints& a) {
  std::array<std::array<double, kJointCount>, 6> jac{};
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const Vec3 local = kArmLinks[j].axis == JointAxis::kZ ? Vec3{0, 0, 1} : Vec3{0, 1, 0};
    const Vec3 z = apply(a.rot[j], local);
    const Vec3 d{a.tip[0] - a.link[j][0], a.tip[1] - a.link[j][1], a.tip[2] - a.link[j][2]};
    const Vec3 v{z[1] * d[2] - z[2] * d[1], z[2] * d[0] - z[0] * d[2], z[0] * d[1] - z[1] * d[0]};
    for (std::size_t i = 0; i < 3; ++i) {
      jac[i][j] = v[i];
      jac[3 + i][j] = kAngleWeightM * z[i];
    }
  }
  return jac;
}

double wrap(double a) {
  return std::remainder(a, 2.0 * kPi);
}

struct IkRun {
  Joints q{};
  IkError err;
  bool converged = false;
};

// Levenberg-Marquardt on the damping: a step that lowers the error is taken and the damping
// relaxed, another is refused and the damping raised. `limited`: each step is projected onto
// the joint limits.
IkRun descend(const IkGoal& g, Joints q, bool limited) {
  const std::size_t m = g.r ? 6 : 3;
  ArmPoints a = armPoints(q, g.tool);
  IkError err = ikError(g, a);
  double lambda = 0.05;
  for (int it = 0; it < kIkIterations && err.cost > kIkTolerance * kIkTolerance; ++it) {
    const Joints dq = dampedStep(jacobian(a), err, m, lambda);
    Joints next = q;
    double largest = 0.0;
    for (double v : dq) largest = std::max(largest, std::abs(v));
    const double shrink = largest > 0.3 ? 0.3 / largest : 1.0;  // at most 0.3 rad a step
    for (std::size_t j = 0; j < kJointCount; ++j) {
      next[j] = wrap(q[j] + shrink * dq[j]);
      if (limited) next[j] = std::clamp(next[j], -kJointLimitRad[j], kJointLimitRad[j]);
    }
    const ArmPoints na = armPoints(next, g.tool);
    const IkError ne = ikError(g, na);
    if (ne.cost < err.cost) {
      q = next, a = na, err = ne;
      lambda = std::max(1e-6, lambda * 0.5);
    } else {
      lambda *= 4.0;
      if (lambda > 1e3) break;
    }
  }
  return {q, err, err.position_m < 1e-6 && err.angle_rad < 1e-6};
}

double jointDistance(const Joints& a, const Joints& b) {
  double d = 0.0;
  for (std::size_t j = 0; j < kJointCount; ++j) d += wrap(a[j] - b[j]) * wrap(a[j] - b[j]);
  return d;
}

std::vector<Joints> ikStarts(const IkGoal& g, const Joints& start) {
  const double az = std::atan2(g.p[1], g.p[0]);
  std::vector<Joints> starts{start,
                             {az, 0.5, 0.0, 1.4, 0.0, 1.2, 0.0},
                             {az, 0.3, 0.0, 1.2, 0.0, 1.0, 0.0},
                             {az, 1.0, 0.0, 0.5, 0.0, 0.5, 0.0},
                             {az, -0.3, 0.0, -1.2, 0.0, -1.0, 0.0},
                             {wrap(az + kPi), -0.5, 0.0, -1.4, 0.0, -1.2, 0.0},
                             {az, 0.5, 0.8, 1.4, -0.8, 1.0, 0.0},
                             {az, 0.5, -0.8, 1.4, 0.8, 1.0, 0.0}};
  try {
    starts.push_back(toolDown(g.p[0], g.p[1], g.p[2], 0.0, g.tool));
  } catch (const InvalidArgument&) {
    // Not reachable pointing down: the other starts remain.
  }
  return starts;
}

void requireInReach(const IkGoal& g) {
  const Vec3 shoulder{0.0, 0.0, kShoulderHeightM};
  Vec3 target = g.p;
  double reach = kUpperArmM + kForearmM;
  const char* what = "the wrist (joint 6) for this orientation";
  if (g.r) {
    target = add(g.p, scale(apply(*g.r, {0, 0, 1}), -(kFlangeM + g.tool)));
  } else {
    reach += kFlangeM + g.tool;
    what = "the tool tip";
  }
  const double d = std::hypot(target[0] - shoulder[0], target[1] - shoulder[1], target[2] - shoulder[2]);
  if (d > reach) {
    throw InvalidArgument("kinematics: the tool pose at " + point(g.p) + " is out of reach: " + what + " would be " +
                          toShortest(std::round(d * 1000.0) / 1000.0) + " m from the shoulder (joint 2 at (0, 0, " +
                          toShortest(kShoulderHeightM) + ") m), the arm reaches " +
                          toShortest(std::round(reach * 1000.0) / 1000.0) + " m");
  }
}

// The solution without joint limits, to say which joint the pose needs beyond its limit.
[[noreturn]] void throwUnsolved(const IkGoal& g, const std::vector<Joints>& starts, const IkRun& best_limited) {
  for (const Joints& s : starts) {
    const IkRun free = descend(g, s, false);
    if (!free.converged) continue;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      if (std::abs(free.q[j]) > kJointLimitRad[j]) {
        throw InvalidArgument("kinematics: the tool pose at " + point(g.p) + " was reached only with joint " +
                              std::to_string(j + 1) + " at " + toShortest(std::round(free.q[j] * 1e4) / 1e4) + " rad, beyond its limit of ±" +
                              toShortest(std::round(kJointLimitRad[j] * 1e4) / 1e4) + " rad");
      }
    }
  }
  throw InvalidArgument("kinematics: no joint angles within the limits reach the tool pose at " + point(g.p) +
                        ": the closest leaves the tip " +
                        toShortest(std::round(best_limited.err.position_m * 1e5) / 100.0) + " mm and the orientation " +
                        toShortest(std::round(best_limited.err.angle_rad * 1e4) / 1e4) + " rad away");
}

}  // namespace

ArmPoints armPoints(const Joints& q, double tool_length_m) {
  ArmPoints a;
  Mat3 r{1, 0, 0, 0, 1, 0, 0, 0, 1};
  Vec3 p{0, 0, 0};
  for (std::size_t i = 0; i < kJointCount; ++i) {
    p = add(p, apply(r, {0, 0, i == 0 ? 0.0 : kArmLinks[i - 1].next_z_m}));
    r = mul(r, jointRotation(kArmLinks[i].axis, q[i]));
    a.link[i] = p;
    a.rot[i] = r;
  }
  a.flange = add(p, apply(r, {0, 0, kArmLinks[kJointCount - 1].next_z_m}));
  a.gripper = add(a.flange, apply(r, {0, 0, 0.5 * kGripperLengthM}));
  a.tip = add(a.flange, apply(r, {0, 0, tool_length_m}));
  a.tool_mid = add(a.flange, apply(r, {0, 0, 0.5 * (kGripperLengthM + tool_length_m)}));
  return a;
}

Quat toolOrientation(const ArmPoints& a) {
  return continuousQuaternion(a.rot[kJointCount - 1], {1, 0, 0, 0});
}

Joints toolDown(double x, double y, double z, double yaw, double tool_length_m, double tilt) {
  const double r = std::hypot(x, y) + (kFlangeM + tool_length_m) * std::sin(tilt);
  const double zw = z + (kFlangeM + tool_length_m) * std::cos(tilt);
  const double h = zw - kShoulderHeightM;
  constexpr double a = kUpperArmM, b = kForearmM;
  const double c4 = (r * r + h * h - a * a - b * b) / (2 * a * b);
  if (c4 > 1.0 || c4 < -1.0) {
    throw InvalidArgument("kinematics: the tool point " + point({x, y, z}) + " is out of reach pointing down");
  }
  const double q4 = std::acos(c4);
  const double q2 = std::atan2(r, h) - std::atan2(b * std::sin(q4), a + b * std::cos(q4));
  return {std::atan2(y, x), q2, 0.0, q4, 0.0, kPi - q2 - q4 + tilt, yaw};
}

Joints toolDownSwung(double x, double y, double z, double yaw, double tool_length_m, double tilt, double swing) {
  Joints q = toolDown(x, y, z, yaw, tool_length_m, tilt);
  if (swing == 0.0) return q;
  const ArmPoints goal = armPoints(q, tool_length_m);
  const Vec3 axis_goal = apply(goal.rot[6], {0, 0, 1});
  auto residual = [&](const Joints& qq) {
    const ArmPoints a = armPoints(qq, tool_length_m);
    const Vec3 axis = apply(a.rot[6], {0, 0, 1});
    Residual6 e{};
    for (std::size_t i = 0; i < 3; ++i) {
      e[i] = a.tip[i] - goal.tip[i];
      e[3 + i] = 0.2 * (axis[i] - axis_goal[i]);  // 0.2 m: an angle error weighed as the tip's
    }
    return e;
  };
  constexpr int kSteps = 4;
  for (int step = 1; step <= kSteps; ++step) {
    q[2] = swing * step / kSteps;
    for (int it = 0; it < 30; ++it) {
      const Residual6 e = residual(q);
      if (norm6(e) < 1e-12) break;
      gaussNewtonStep(q, residual, e);
    }
  }
  if (norm6(residual(q)) > 1e-7) {
    throw InvalidArgument("kinematics: no arm pose with the elbow swung out to " + toShortest(swing) +
                          " rad for the tool point " + point({x, y, z}));
  }
  for (std::size_t i = 0; i < kJointCount; ++i) {
    // Joints 2, 4, 6: ±120° less a margin (2.05 rad); joints 1, 3, 5, 7: ±170° less a margin.
    if (std::abs(q[i]) > (i % 2 == 1 ? 2.05 : 2.9)) {
      throw InvalidArgument("kinematics: a swung-out arm pose turns joint " + std::to_string(i + 1) +
                            " past its limit");
    }
  }
  return q;
}

IkSolution solveToolPose(const Vec3& position, const std::optional<Quat>& orientation, double tool_length_m,
                         const Joints& start) {
  for (double v : position)
    if (!std::isfinite(v)) throw InvalidArgument("kinematics: the tool position must be finite");
  for (double v : start)
    if (!std::isfinite(v)) throw InvalidArgument("kinematics: the start joint angles must be finite");
  if (!(tool_length_m >= 0.0) || !(tool_length_m <= 1.0)) {
    throw InvalidArgument("kinematics: the tool length must be in [0, 1] m, got " + toShortest(tool_length_m));
  }
  IkGoal g{position, std::nullopt, tool_length_m};
  if (orientation) {
    const Quat& o = *orientation;
    const double n = std::sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2] + o[3] * o[3]);
    if (!std::isfinite(n) || n < 1e-9) {
      throw InvalidArgument("kinematics: the tool orientation must be a non-zero quaternion (w, x, y, z)");
    }
    g.r = matrixOf({o[0] / n, o[1] / n, o[2] / n, o[3] / n});
  }
  requireInReach(g);
  const std::vector<Joints> starts = ikStarts(g, start);
  std::optional<IkRun> best;     // converged, nearest the caller's start
  std::optional<IkRun> closest;  // smallest error, converged or not
  for (const Joints& s : starts) {
    const IkRun run = descend(g, s, true);
    if (!closest || run.err.cost < closest->err.cost) closest = run;
    if (run.converged && (!best || jointDistance(run.q, start) < jointDistance(best->q, start))) best = run;
  }
  if (!best) throwUnsolved(g, starts, *closest);
  return {best->q, best->err.position_m, best->err.angle_rad};
}

}  // namespace cep::sim
