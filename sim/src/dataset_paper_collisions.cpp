// The paper set's collisions: 12 designs of a motion through a contact pose with the dummy.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/sim/trajectory.hpp"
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

}  // namespace

void paperCollisions(Rng& rng, std::uint64_t seed, std::vector<Plan>& out) {
  const Vec3 none{0, 0, 0};
  const std::array<CollisionDesign, 12> designs{{
      {0, 0, 3, 0, 0.8, false, none, none},
      {1, 0, 3, 0, 0.5, false, none, none},
      {2, 1, 3, 1, 0.3, false, none, none},
      {0, 1, 0, 1, 0.2, false, none, none},
      {4, 4, 3, 1, 0.7, false, {0.52, 0.12, 0.30}, {0.0, 1.0, 0.0}},
      {0, 1, 1, 2, 0.25, false, none, none},
      {0, 2, 4, 2, 0.5, true, none, none},
      {1, 3, 1, 0, 0.15, false, none, none},
      {3, 1, 3, 0, 0.2, false, none, none},
      {4, 4, 4, 1, 0.35, false, {0.55, -0.2, 0.42}, {0.0, 0.0, -1.0}},
      {2, 0, 3, 0, 0.6, true, none, none},
      {0, 0, 2, 2, 0.1, false, none, none},
  }};
  const char* part_names[] = {"head", "shoulder", "arm"};
  const char* hit_names[] = {"link4", "link5", "link6", "gripper", "tool"};
  const char* motion_names[] = {"joint-1 sweeps", "shoulder (joint-2) swings", "elbow (joint-4) swings",
                                "wrist (joint-6) swings", "linear moves"};
  const std::array<double, 3> part_radius{0.1, 0.08, 0.05};
  const std::array<double, 5> hit_radius{0.065, 0.06, 0.06, 0.045, 0.012};
  const Joints& kk = ControllerParams{}.stiffness_nm_per_rad;
  for (std::size_t k = 0; k < designs.size(); ++k) {
    const CollisionDesign& d = designs[k];
    const double phi_c = rng.uniform(-0.5, 0.5);  // azimuth of the contact pose
    Joints qc = d.config == 0   ? Joints{0, 0.3, 0, 0.9, 0, 0.4, 0}
                : d.config == 1 ? kHomeQ
                : d.config == 2 ? toolDown(0.68, 0.0, 0.25)
                : d.config == 3 ? Joints{0, 0.6, 0, 0.6, 0, 0.3, 0}
                                : toolDown(d.at[0], d.at[1], d.at[2]);
    if (d.config != 4) qc[0] = phi_c;
    auto hitPoint = [&](const Joints& q) {
      const ArmPoints a = armPoints(q, kStylusLen);
      return d.hit == 0   ? a.link[3]
             : d.hit == 1 ? add(a.link[4], apply(a.rot[4], {0, 0, 0.085}))
             : d.hit == 2 ? a.link[5]
             : d.hit == 3 ? a.gripper
                          : add(a.flange, apply(a.rot[6], {0, 0, kStylusLen - 0.025}));
    };
    // The motion through the contact pose: q(l) = qc + dq * l (a straight joint-space line; for
    // a linear move its tangent at the contact, l in metres of tool travel).
    Joints dq{};
    if (d.motion < 4) {
      const std::array<std::size_t, 4> joint{0, 1, 3, 5};
      dq[joint[static_cast<std::size_t>(d.motion)]] = d.motion == 0 ? rng.sign() : 1.0;
    } else {
      const double e = 1e-4;
      const Joints a = toolDown(d.at[0] + e * d.dir[0], d.at[1] + e * d.dir[1], d.at[2] + e * d.dir[2]);
      const Joints b = toolDown(d.at[0] - e * d.dir[0], d.at[1] - e * d.dir[1], d.at[2] - e * d.dir[2]);
      for (std::size_t j = 0; j < kJointCount; ++j) dq[j] = (a[j] - b[j]) / (2 * e);
    }
    auto at = [&](double l) {
      Joints q = qc;
      for (std::size_t j = 0; j < kJointCount; ++j) q[j] += dq[j] * l;
      return q;
    };
    const Vec3 hp = hitPoint(qc);
    const double fd = 1e-5;
    Vec3 dh = add(hitPoint(at(fd)), scale(hitPoint(at(-fd)), -1.0));
    if (d.motion >= 1 && d.motion <= 3 && dh[0] * hp[0] + dh[1] * hp[1] < 0.0) {
      // Shoulder, elbow and wrist swings hit outward (away from the base): the rest of the arm
      // stays on the robot's side of the dummy.
      for (double& x : dq) x = -x;
      dh = scale(dh, -1.0);
    }
    const double g = std::sqrt(dh[0] * dh[0] + dh[1] * dh[1] + dh[2] * dh[2]) / (2 * fd);  // m per unit l
    const Vec3 u = scale(dh, 1.0 / (2 * fd * g));
    // Cartesian stiffness of the arm along u at the hit point, for the clamping depth.
    double c_cart = 0.0;  // compliance [m/N] = sum_j (dq_j / g)^2 / K_j along the motion
    for (std::size_t j = 0; j < kJointCount; ++j) c_cart += dq[j] * dq[j] / (g * g) / kk[j];
    const double k_cart = 1.0 / c_cart;
    double v = d.speed * rng.uniform(0.9, 1.1);
    // Commanded travel beyond the first touch [m]: 1.7-4 cm, so that the arm's impedance goes
    // on pressing with at most about 40-100 N once the impact is over (the recording is open
    // loop: no reaction).
    const double pen = std::clamp((40.0 + 60.0 * v) / k_cart, 0.008, 0.015 + 0.025 * v);
    // Approach: 25 cm of travel before the touch, less where a joint limit is near.
    double approach = 0.25;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      if (dq[j] == 0.0) continue;
      const double room_back = dq[j] > 0 ? qc[j] + kJointLimitRad[j] - 0.1 : kJointLimitRad[j] - 0.1 - qc[j];
      approach = std::min(approach, room_back / std::abs(dq[j]) * g);
    }
    if (d.motion < 4) approach = std::min(approach, 0.8 * g);  // an arc of at most 0.8 rad
    approach = std::max(approach, 0.08);
    const double span = approach + pen;  // [m]
    const double s_k = approach / span;
    double lo = 0.0, hi = 1.0;
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      const double s = mid * mid * mid * (10 - 15 * mid + 6 * mid * mid);
      (s < s_k ? lo : hi) = mid;
    }
    const double tau = 0.5 * (lo + hi);
    const double ds = 30 * tau * tau * (1 - tau) * (1 - tau);
    // Peak joint speed of the minimum-jerk move (1.875 x mean) within 95 % of every limit.
    double l_rate_max = 1e9;  // [unit l / s]
    for (std::size_t j = 0; j < kJointCount; ++j)
      if (dq[j] != 0.0) l_rate_max = std::min(l_rate_max, 0.95 * kJointSpeedLimitRadPerS[j] / std::abs(dq[j]));
    const double v_max = l_rate_max * g * ds / 1.875;
    v = std::min(v, 0.95 * v_max);
    auto approachTime = [&](double speed) {
      return std::ceil(span * ds / std::min({speed, 1.0, 0.95 * v_max}) * 100.0) / 100.0;
    };
    const Joints q0 = at(-approach / g), qe = at(pen / g);
    const std::string name = "collision_" + std::string(k < 9 ? "0" : "") + std::to_string(k + 1);
    Plan p;
    p.s = base(name, name + "_move", "collision", mix(seed ^ (0xC0 + k)));
    p.group = "collision";
    Path path(q0);
    path.hold(0.8);
    // The three hits of a recording at 85 %, 100 % and 115 % of its speed (within the arm's limit).
    for (int hit = 0; hit < 3; ++hit) {
      const double t0 = path.now();
      path.exactly(qe, approachTime(v * (0.85 + 0.15 * hit)));
      path.hold(0.3);
      path.to(q0, 1.0);
      p.contacts.emplace_back(t0, path.now());
      path.hold(0.4);
    }
    finish(p.s, path, 0.4);
    // The dummy part's centre one touch distance ahead of the hit point along its motion.
    const double touch = part_radius[static_cast<std::size_t>(d.part)] + hit_radius[static_cast<std::size_t>(d.hit)];
    const Vec3 c = add(hp, scale(u, touch));
    DummySpec& dm = p.s.dummy;
    dm.enabled = true;
    dm.mount = d.spring ? DummyMount::kSpring : DummyMount::kFixed;
    tissueOf(rng, d.part, dm);
    // The rest of the body away from the arm: horizontally outward from the robot, across the motion.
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
    char buf[320];
    std::snprintf(buf, sizeof(buf),
                  "Three back-and-forth %s; the %s hits the dummy's %s (%s mount, tissue %.0f kN/m) at about %.2f "
                  "m/s (85-115 %%), then presses %.0f mm on (open loop, no reaction).",
                  motion_names[d.motion], hit_names[d.hit], part_names[d.part], d.spring ? "spring" : "fixed",
                  dm.tissue_stiffness_n_per_m / 1000.0, v, pen * 1000.0);
    p.s.description = buf;
    p.s.reference = name + "_ref";
    out.push_back(p);
    out.push_back(referenceOf(p, mix(p.s.seed + 1)));
  }
}

}  // namespace cep::sim::planning
