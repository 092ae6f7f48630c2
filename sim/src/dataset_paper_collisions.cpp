// The paper set's collisions: 12 designs of a motion through a contact pose with the dummy.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "cep/sim/arm_geometry.hpp"
#include "dataset_plan.hpp"
#include "vec_ops.hpp"

namespace cep::sim::planning {
namespace {

struct CollisionDesign {
  int motion;    // 0 joint-1 sweep, 1 shoulder (joint 2), 2 elbow (joint 4), 3 wrist (joint 6), 4 linear move
  int config;    // 0 high, 1 home, 2 reach, 3 stretched, 4 tool down at `at`
  int hit;       // 0 elbow (link4), 1 forearm (link5), 2 wrist (link6), 3 gripper, 4 tool
  int part;      // 0 head, 1 shoulder, 2 arm
  double speed;  // planned impact speed [m/s]
  bool spring;   // spring-mounted dummy
  Vec3 at;       // config 4: the tool-tip position at the touch [m]
  Vec3 dir;      // motion 4: the direction of the linear move
};

constexpr Vec3 kNone{0, 0, 0};
constexpr std::array<CollisionDesign, 12> kDesigns{{
    {0, 0, 3, 0, 0.8, false, kNone, kNone},
    {1, 0, 3, 0, 0.5, false, kNone, kNone},
    {2, 1, 3, 1, 0.3, false, kNone, kNone},
    {0, 1, 0, 1, 0.2, false, kNone, kNone},
    {4, 4, 3, 1, 0.7, false, {0.52, 0.12, 0.30}, {0.0, 1.0, 0.0}},
    {0, 1, 1, 2, 0.25, false, kNone, kNone},
    {0, 2, 4, 2, 0.5, true, kNone, kNone},
    {1, 3, 1, 0, 0.15, false, kNone, kNone},
    {3, 1, 3, 0, 0.2, false, kNone, kNone},
    {4, 4, 4, 1, 0.35, false, {0.55, -0.2, 0.42}, {0.0, 0.0, -1.0}},
    {2, 0, 3, 0, 0.6, true, kNone, kNone},
    {0, 0, 2, 2, 0.1, false, kNone, kNone},
}};
constexpr std::array<const char*, 3> kPartNames{"head", "shoulder", "arm"};
constexpr std::array<const char*, 5> kHitNames{"link4", "link5", "link6", "gripper", "tool"};
constexpr std::array<const char*, 5> kMotionNames{"joint-1 sweeps", "shoulder (joint-2) swings",
                                                  "elbow (joint-4) swings", "wrist (joint-6) swings", "linear moves"};
// Radii of the dummy's parts (mjcf_builder.cpp) and of the arm's parts that hit them [m]; the
// stylus' tip is a 12 mm sphere.
constexpr std::array<double, 3> kPartRadius{0.1, 0.08, 0.05};
constexpr std::array<double, 5> kHitRadius{kArmLinks[3].radius_m, kArmLinks[4].radius_m, kArmLinks[5].radius_m,
                                           kGripperRadiusM, 0.012};

std::size_t index(int i) {
  return static_cast<std::size_t>(i);
}

// The point of the arm that hits the dummy, at joint angles q.
Vec3 hitPoint(const CollisionDesign& d, const Joints& q) {
  const ArmPoints a = armPoints(q, kStylusLen);
  const double forearm_mid = 0.5 * (kArmLinks[4].capsule_z0_m + kArmLinks[4].capsule_z1_m);
  return d.hit == 0   ? a.link[3]
         : d.hit == 1 ? add(a.link[4], apply(a.rot[4], {0, 0, forearm_mid}))
         : d.hit == 2 ? a.link[5]
         : d.hit == 3 ? a.gripper
                      : add(a.flange, apply(a.rot[6], {0, 0, kStylusLen - 0.025}));
}

// The motion through the contact pose: q(l) = qc + dq * l (a straight joint-space line; for a
// linear move its tangent at the contact, l in metres of tool travel).
struct CollisionMotion {
  Joints qc{};     // the contact pose
  Joints dq{};     // joint direction per unit l
  Vec3 hp{};       // the hit point at the contact pose [m]
  Vec3 u{};        // unit direction of the hit point's motion
  double g = 0.0;  // metres of hit-point travel per unit l
  Joints at(double l) const {
    Joints q = qc;
    for (std::size_t j = 0; j < kJointCount; ++j) q[j] += dq[j] * l;
    return q;
  }
};

CollisionMotion collisionMotion(Rng& rng, const CollisionDesign& d) {
  CollisionMotion m;
  const double phi_c = rng.uniform(-0.5, 0.5);  // azimuth of the contact pose
  m.qc = d.config == 0   ? Joints{0, 0.3, 0, 0.9, 0, 0.4, 0}
         : d.config == 1 ? kHomeQ
         : d.config == 2 ? toolDown(0.68, 0.0, 0.25)
         : d.config == 3 ? Joints{0, 0.6, 0, 0.6, 0, 0.3, 0}
                         : toolDown(d.at[0], d.at[1], d.at[2]);
  if (d.config != 4) m.qc[0] = phi_c;
  if (d.motion < 4) {
    const std::array<std::size_t, 4> joint{0, 1, 3, 5};
    m.dq[joint[index(d.motion)]] = d.motion == 0 ? rng.sign() : 1.0;
  } else {
    const double e = 1e-4;
    const Joints a = toolDown(d.at[0] + e * d.dir[0], d.at[1] + e * d.dir[1], d.at[2] + e * d.dir[2]);
    const Joints b = toolDown(d.at[0] - e * d.dir[0], d.at[1] - e * d.dir[1], d.at[2] - e * d.dir[2]);
    for (std::size_t j = 0; j < kJointCount; ++j) m.dq[j] = (a[j] - b[j]) / (2 * e);
  }
  m.hp = hitPoint(d, m.qc);
  const double fd = 1e-5;
  Vec3 dh = add(hitPoint(d, m.at(fd)), scale(hitPoint(d, m.at(-fd)), -1.0));
  if (d.motion >= 1 && d.motion <= 3 && dh[0] * m.hp[0] + dh[1] * m.hp[1] < 0.0) {
    // Shoulder, elbow and wrist swings hit outward (away from the base): the rest of the arm
    // stays on the robot's side of the dummy.
    for (double& x : m.dq) x = -x;
    dh = scale(dh, -1.0);
  }
  m.g = std::sqrt(dh[0] * dh[0] + dh[1] * dh[1] + dh[2] * dh[2]) / (2 * fd);
  m.u = scale(dh, 1.0 / (2 * fd * m.g));
  return m;
}

// Speed and travel of the hits: the approach before the touch and the press beyond it.
struct CollisionTiming {
  double v = 0.0;         // impact speed [m/s]
  double pen = 0.0;       // commanded travel beyond the first touch [m]
  double approach = 0.0;  // travel before the touch [m]
  double span = 0.0;      // approach + pen [m]
  double ds = 0.0;        // minimum-jerk speed factor at the touch
  double v_max = 0.0;     // the arm's speed limit at the touch [m/s]
  // Duration of one approach-and-press at impact speed `speed` [s].
  double approachTime(double speed) const {
    return std::ceil(span * ds / std::min({speed, 1.0, 0.95 * v_max}) * 100.0) / 100.0;
  }
};

CollisionTiming collisionTiming(Rng& rng, const CollisionDesign& d, const CollisionMotion& m) {
  const Joints& kk = ControllerParams{}.stiffness_nm_per_rad;
  CollisionTiming t;
  // Cartesian stiffness of the arm along u at the hit point, for the clamping depth.
  double c_cart = 0.0;  // compliance [m/N] = sum_j (dq_j / g)^2 / K_j along the motion
  for (std::size_t j = 0; j < kJointCount; ++j) c_cart += m.dq[j] * m.dq[j] / (m.g * m.g) / kk[j];
  const double k_cart = 1.0 / c_cart;
  t.v = d.speed * rng.uniform(0.9, 1.1);
  // Commanded travel beyond the first touch [m]: 1.7-4 cm, so that the arm's impedance goes on
  // pressing with at most about 40-100 N once the impact is over (the recording is open loop:
  // no reaction).
  t.pen = std::clamp((40.0 + 60.0 * t.v) / k_cart, 0.008, 0.015 + 0.025 * t.v);
  // Approach: 25 cm of travel before the touch, less where a joint limit is near.
  t.approach = 0.25;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (m.dq[j] == 0.0) continue;
    const double room_back = m.dq[j] > 0 ? m.qc[j] + kJointLimitRad[j] - 0.1 : kJointLimitRad[j] - 0.1 - m.qc[j];
    t.approach = std::min(t.approach, room_back / std::abs(m.dq[j]) * m.g);
  }
  if (d.motion < 4) t.approach = std::min(t.approach, 0.8 * m.g);  // an arc of at most 0.8 rad
  t.approach = std::max(t.approach, 0.08);
  t.span = t.approach + t.pen;
  // The minimum-jerk fraction s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 reaches the touch at tau.
  const double s_k = t.approach / t.span;
  double lo = 0.0, hi = 1.0;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    const double s = mid * mid * mid * (10 - 15 * mid + 6 * mid * mid);
    (s < s_k ? lo : hi) = mid;
  }
  const double tau = 0.5 * (lo + hi);
  t.ds = 30 * tau * tau * (1 - tau) * (1 - tau);
  // Peak joint speed of the minimum-jerk move (1.875 x mean) within 95 % of every limit.
  double l_rate_max = 1e9;  // [unit l / s]
  for (std::size_t j = 0; j < kJointCount; ++j)
    if (m.dq[j] != 0.0) l_rate_max = std::min(l_rate_max, 0.95 * kJointSpeedLimitRadPerS[j] / std::abs(m.dq[j]));
  t.v_max = l_rate_max * m.g * t.ds / 1.875;
  t.v = std::min(t.v, 0.95 * t.v_max);
  return t;
}

// The dummy part's centre one touch distance ahead of the hit point along its motion, the rest
// of the body away from the arm: horizontally outward from the robot, across the motion.
void placeDummy(Rng& rng, const CollisionDesign& d, const CollisionMotion& m, DummySpec& dm) {
  const double touch = kPartRadius[index(d.part)] + kHitRadius[index(d.hit)];
  const Vec3 c = add(m.hp, scale(m.u, touch));
  const Vec3& u = m.u;
  dm.enabled = true;
  dm.mount = d.spring ? DummyMount::kSpring : DummyMount::kFixed;
  tissueOf(rng, d.part, dm);
  Vec3 a{c[0], c[1], 0.0};
  const double uh = std::hypot(u[0], u[1]);
  if (uh > 0.3) {
    const Vec3 un{u[0] / uh, u[1] / uh, 0.0};
    const double dot = a[0] * un[0] + a[1] * un[1];
    a = {a[0] - dot * un[0], a[1] - dot * un[1], 0.0};
  }
  const double an = std::hypot(a[0], a[1]);
  if (an > 0.3 * std::hypot(c[0], c[1]) || uh <= 0.3) {
    a = scale(a, 1.0 / an);
  } else {  // a radial hit: the rest of the body beside the arm's path
    const double side = rng.sign();
    a = {-side * u[1] / uh, side * u[0] / uh, 0.0};
  }
  // R(yaw) (0, 1, 0) = (-sin yaw, cos yaw): the head's side of the body is -y of the dummy frame.
  const double yaw = d.part == 0 ? std::atan2(-a[0], a[1]) : std::atan2(a[0], -a[1]);
  dm.yaw_rad = yaw;
  if (d.part == 0) {
    // Head centre = shoulder + R(yaw)(0, -0.19, 0) + (0, 0, 0.24).
    dm.pos_m = {c[0] - 0.19 * std::sin(yaw), c[1] + 0.19 * std::cos(yaw), c[2] - 0.24};
  } else if (d.part == 1) {
    dm.pos_m = c;
  } else {
    dm.pos_m = {c[0], c[1], c[2] + 0.16};
  }
}

Plan collisionPlan(Rng& rng, std::uint64_t seed, std::size_t k) {
  const CollisionDesign& d = kDesigns[k];
  const CollisionMotion m = collisionMotion(rng, d);
  const CollisionTiming t = collisionTiming(rng, d, m);
  const Joints q0 = m.at(-t.approach / m.g), qe = m.at(t.pen / m.g);
  const std::string name = "collision_" + std::string(k < 9 ? "0" : "") + std::to_string(k + 1);
  Plan p;
  p.s = base(name, name + "_move", RecordingKind::kCollision, mix(seed ^ (0xC0 + k)));
  p.group = "collision";
  Path path(q0);
  path.hold(0.8);
  // The three hits of a recording at 85 %, 100 % and 115 % of its speed (within the arm's limit).
  for (int hit = 0; hit < 3; ++hit) {
    const double t0 = path.now();
    path.exactly(qe, t.approachTime(t.v * (0.85 + 0.15 * hit)));
    path.hold(0.3);
    path.to(q0, 1.0);
    p.contacts.emplace_back(t0, path.now());
    path.hold(0.4);
  }
  finish(p.s, path, 0.4);
  DummySpec& dm = p.s.dummy;
  placeDummy(rng, d, m, dm);
  char buf[320];
  std::snprintf(buf, sizeof(buf),
                "Three back-and-forth %s; the %s hits the dummy's %s (%s mount, tissue %.0f kN/m) at about %.2f "
                "m/s (85-115 %%), then presses %.0f mm on (open loop, no reaction).",
                kMotionNames[index(d.motion)], kHitNames[index(d.hit)], kPartNames[index(d.part)],
                d.spring ? "spring" : "fixed", dm.tissue_stiffness_n_per_m / 1000.0, t.v, t.pen * 1000.0);
  p.s.description = buf;
  p.s.reference = name + "_ref";
  return p;
}

}  // namespace

void paperCollisions(Rng& rng, std::uint64_t seed, std::vector<Plan>& out) {
  for (std::size_t k = 0; k < kDesigns.size(); ++k) {
    const Plan p = collisionPlan(rng, seed, k);
    out.push_back(p);
    out.push_back(referenceOf(p, mix(p.s.seed + 1)));
  }
}

}  // namespace cep::sim::planning
