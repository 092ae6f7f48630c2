// The paper set (SPEC §8): free-air motions, control contacts, and the order of the whole set.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/sim/arm_geometry.hpp"
#include "cep/sim/trajectory.hpp"
#include "dataset_plan.hpp"
#include "vec_ops.hpp"

namespace cep::sim::planning {
namespace {

// 14 distinct free-air motions (home to home), covering every joint's rotation, linear moves,
// pick and place and button pushing. Tool tip stays >= 3 cm above the table.
std::vector<std::pair<std::string, Path>> freeMotions() {
  std::vector<std::pair<std::string, Path>> m;
  auto joint = [&](int j, double a, double b, double dt) {
    Path p(kHomeQ);
    p.hold(0.5);
    Joints q = kHomeQ;
    q[static_cast<std::size_t>(j)] += a;
    p.to(q, dt);
    p.hold(0.3);
    q = kHomeQ;
    q[static_cast<std::size_t>(j)] += b;
    p.to(q, 2 * dt);
    p.hold(0.5);
    p.to(kHomeQ, dt);
    m.emplace_back("joint" + std::to_string(j + 1) + "_rotation", p);
  };
  joint(0, 1.0, -1.0, 1.9);
  joint(1, -0.4, 0.25, 1.7);
  joint(2, 0.8, -0.8, 1.8);
  joint(3, -0.45, 0.25, 1.7);
  joint(4, 1.0, -1.0, 1.7);
  joint(5, 0.5, -0.5, 1.6);
  joint(6, 1.5, -1.5, 1.7);
  {
    Path p(kHomeQ);
    p.to(toolDown(0.40, 0.0, 0.15), 1.5);
    for (int k = 1; k <= 5; ++k) p.to(toolDown(0.40 + 0.06 * k, 0.0, 0.15), 0.5);
    p.hold(0.4);
    for (int k = 4; k >= 0; --k) p.to(toolDown(0.40 + 0.06 * k, 0.0, 0.15), 0.5);
    p.to(kHomeQ, 1.5);
    m.emplace_back("linear_x", p);
  }
  {
    Path p(kHomeQ);
    p.to(toolDown(0.5, -0.3, 0.2), 1.8);
    for (int k = 1; k <= 6; ++k) p.to(toolDown(0.5, -0.3 + 0.1 * k, 0.2), 0.5);
    p.hold(0.4);
    for (int k = 5; k >= 0; --k) p.to(toolDown(0.5, -0.3 + 0.1 * k, 0.2), 0.5);
    p.to(kHomeQ, 1.8);
    m.emplace_back("linear_y", p);
  }
  {
    Path p(kHomeQ);
    p.to(toolDown(0.5, 0.1, 0.45), 1.5);
    for (int k = 1; k <= 5; ++k) p.to(toolDown(0.5, 0.1, 0.45 - 0.08 * k), 0.5);
    p.hold(0.4);
    for (int k = 4; k >= 0; --k) p.to(toolDown(0.5, 0.1, 0.45 - 0.08 * k), 0.5);
    p.to(kHomeQ, 1.5);
    m.emplace_back("linear_z", p);
  }
  auto pick = [&](const std::string& name, Vec3 a, Vec3 b, double yaw) {
    Path p(kHomeQ);
    p.to(toolDown(a[0], a[1], 0.15), 1.5);
    p.to(toolDown(a[0], a[1], a[2]), 1.0);
    p.hold(0.8);
    p.to(toolDown(a[0], a[1], 0.15), 1.0);
    p.to(toolDown(b[0], b[1], 0.15, yaw), 2.0);
    p.to(toolDown(b[0], b[1], b[2], yaw), 0.8);
    p.hold(0.8);
    p.to(toolDown(b[0], b[1], 0.15, yaw), 1.0);
    p.to(kHomeQ, 1.6);
    m.emplace_back(name, p);
  };
  pick("pick_place_a", {0.45, 0.2, 0.03}, {0.40, -0.3, 0.03}, 0.8);
  pick("pick_place_b", {0.62, -0.15, 0.04}, {0.55, 0.3, 0.05}, -1.0);
  auto buttons = [&](const std::string& name, const std::vector<Vec3>& pts) {
    Path p(kHomeQ);
    for (const Vec3& b : pts) {
      p.to(toolDown(b[0], b[1], 0.10), 1.2);
      p.to(toolDown(b[0], b[1], b[2]), 0.5);
      p.hold(0.3);
      p.to(toolDown(b[0], b[1], 0.10), 0.5);
    }
    p.to(kHomeQ, 1.5);
    m.emplace_back(name, p);
  };
  buttons("button_push_a", {{0.45, 0.25, 0.035}, {0.55, 0.0, 0.035}, {0.45, -0.25, 0.035}});
  buttons("button_push_b", {{0.65, 0.15, 0.05}, {0.42, 0.12, 0.04}, {0.6, -0.2, 0.04}, {0.4, -0.1, 0.035}});
  return m;
}

}  // namespace

Interaction randomInteraction(Rng& rng, InteractionType type, const std::string& body, double start, double max_len) {
  Interaction i;
  i.type = type;
  i.body = body;
  i.start_s = start;
  // A random direction on the sphere (pushes and pulls in all directions).
  Vec3 d{};
  double n = 0.0;
  do {
    d = {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
    n = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  } while (n < 0.2 || n > 1.0);
  i.direction = scale(d, 1.0 / n);
  const double z = body == "link1" ? 0.05 : body == "tool" ? 0.1 : body == "gripper" ? 0.035 : 0.08;
  i.point_m = {0.0, 0.0, z};
  i.peak_n = rng.uniform(5.0, 40.0);
  if (type == InteractionType::kTap) {
    i.duration_s = rng.uniform(0.05, 0.2);
    i.rise_s = i.duration_s / 2;
  } else {
    i.duration_s = std::clamp(rng.uniform(0.3, 3.0), 0.3, std::max(0.3, max_len));
    i.rise_s = std::min(rng.uniform(0.1, 0.6), i.duration_s / 2);
    i.rise_s = std::max(i.rise_s, std::min(0.1, i.duration_s / 2));
  }
  if (type == InteractionType::kGuide) i.turn_rad = rng.uniform(-0.7, 0.7);
  if (body == "link1") {
    // Only a horizontal force at link1 can be felt (by joint 1), and only off its axis: the
    // control generator then puts the hand on the link's surface, pushing tangentially.
    i.direction[2] = 0.0;
    const double h = std::hypot(i.direction[0], i.direction[1]);
    i.direction = h > 1e-6 ? Vec3{i.direction[0] / h, i.direction[1] / h, 0.0} : Vec3{0.0, 1.0, 0.0};
  }
  return i;
}

namespace {

// Control contacts: 9 recordings on the first 9 free-air motions, each with two slow waypoint
// approaches (dwell, the arm creeping forward and down) added, as a robot that waits for its
// operator; 4 hand interactions each: two timed into the approaches (where people grab a
// waiting arm: tool, gripper, forearm; holding it up or lifting it like a table press loads it,
// some pressing the tool down) and two during motion (every body in turn: link1..7, gripper,
// tool; a hand holding the moving arm back, against the point's velocity), every type. Each has
// its own free-air reference of the same (paused) trajectory.
constexpr std::array<InteractionType, 4> kHandTypes{InteractionType::kPush, InteractionType::kPull,
                                                    InteractionType::kTap, InteractionType::kGuide};
constexpr std::array<const char*, 4> kGrabBodies{"tool", "gripper", "link4", "tool"};

// The control scenarios' generators and the bodies they take in turn. The control scenarios'
// own draws (creep, hand directions and forces) come from a second generator, so the main one
// (and the collision recordings drawn from it next) does not depend on them.
struct ControlDraws {
  Rng& rng;  // the paper set's main generator
  Rng rc;    // creep, and the hands that grab the waiting arm
  Rng rl;    // hand points and directions on the base link (link1)
  std::size_t body_counter = 0;
  std::size_t grab_counter = 0;
};

// A time window for a hand interaction: a pause of the arm, or motion between pauses.
struct HandWindow {
  Interval span;
  bool pause;
};

void paperFreeAir(std::uint64_t seed, std::vector<Plan>& out) {
  const auto motions = freeMotions();
  for (std::size_t k = 0; k < motions.size(); ++k) {
    Plan p;
    p.s = base(motions[k].first, motions[k].first, RecordingKind::kFreeAir, mix(seed + 100 + k));
    finish(p.s, motions[k].second);
    p.s.description = "Free-air motion " + motions[k].first + " (reference of its task).";
    p.group = "free_air";
    out.push_back(p);
  }
}

// Dwell at two interior waypoints (about 1/3 and 2/3 along the motion).
std::vector<Waypoint> withDwells(std::vector<Waypoint> w, ControlDraws& draws) {
  const std::size_t n = w.size();
  const std::size_t i1 = std::max<std::size_t>(1, n / 3), i2 = std::max(i1 + 1, (2 * n) / 3);
  for (std::size_t i : {i2, i1}) {  // the later one first: indices stay valid
    if (i + 1 >= n) continue;
    const double dwell = std::round(draws.rng.uniform(1.3, 2.4) * 100) / 100;
    // The arm does not stand still while it waits: it creeps forward and down (joint 2,
    // 0.04-0.09 rad, 1-4 cm/s at the tool), as a slow approach the operator takes over.
    Waypoint d = w[i];
    d.t_s += dwell;
    d.q_rad[1] += std::round(draws.rc.uniform(0.04, 0.09) * 1000) / 1000;
    for (std::size_t m = i + 1; m < w.size(); ++m) w[m].t_s += dwell;
    w.insert(w.begin() + static_cast<std::ptrdiff_t>(i) + 1, d);
  }
  return w;
}

// The pauses (a repeated waypoint is an exact pause) and the motion between them; of the motion
// windows only the first ones, so that there are 4 windows in all, in time order.
std::vector<HandWindow> handWindows(const std::vector<Waypoint>& w) {
  std::vector<HandWindow> windows;
  double free_from = 0.4;
  for (std::size_t m = 0; m + 1 < w.size(); ++m) {
    double dq = 0.0;
    for (std::size_t jj = 0; jj < kJointCount; ++jj) dq = std::max(dq, std::abs(w[m + 1].q_rad[jj] - w[m].q_rad[jj]));
    if (dq > 0.1 || w[m + 1].t_s - w[m].t_s < 1.0) continue;
    const Interval pause{w[m].t_s, w[m + 1].t_s};
    if (pause.first - 0.35 - free_from >= 0.65) windows.push_back({{free_from, pause.first - 0.35}, false});
    windows.push_back({pause, true});
    free_from = pause.second + 0.35;
  }
  if (w.back().t_s - 0.2 - free_from >= 0.65) windows.push_back({{free_from, w.back().t_s - 0.2}, false});
  std::size_t n_pause = 0, n_motion = 0;
  for (const HandWindow& win : windows) n_pause += win.pause ? 1 : 0;
  const std::size_t motion_quota = 4 - std::min<std::size_t>(2, n_pause);
  std::vector<HandWindow> kept;
  for (const HandWindow& win : windows) {
    if (!win.pause && n_motion >= motion_quota) continue;
    if (!win.pause) ++n_motion;
    kept.push_back(win);
  }
  return kept;
}

// World position of a body's interaction point (approximately: the body origin, the gripper
// centre or the middle of the tool) at time t.
Vec3 bodyPoint(const Trajectory& traj, const std::string& body, double t) {
  const ArmPoints a = armPoints(traj.at(t).q, kStylusLen);
  if (body == "gripper") return a.gripper;
  if (body == "tool") return a.tool_mid;
  return a.link[static_cast<std::size_t>(body[4] - '1')];
}

// A hand on the base link acts through joint 1 only, and only with the tangential part of its
// force: a force through the axis is borne by the base. A person who turns the robot there
// pushes tangentially on the link's surface (its capsule, 0.10-0.22 m up), either way round.
// Point and direction are set for the joint-1 angle at the force's peak; the link turns little
// during a hand contact. Own generator: every other draw of the plan is independent of it.
void onBaseLink(Rng& rl, const Trajectory& traj, Interaction& i) {
  const double radius = kArmLinks[0].radius_m;
  const double phi = rl.uniform(-kPi, kPi), up = std::round(rl.uniform(0.10, 0.22) * 1000) / 1000;
  const double turn = rl.uniform(0.0, 1.0) < 0.5 ? -1.0 : 1.0;
  const double q1 = traj.at(i.start_s + i.rise_s).q[0];
  i.point_m = {std::round(radius * std::cos(phi) * 10000) / 10000, std::round(radius * std::sin(phi) * 10000) / 10000,
               up};
  const double psi = phi + q1 + turn * kPi / 2;  // world azimuth of the tangential force
  i.direction = {std::cos(psi), std::sin(psi), 0.0};
}

// A hand that holds the moving arm back: the force against the point's velocity shortly after
// onset (when the point moves faster than 0.1 m/s there).
void holdingBack(const Trajectory& traj, Interaction& i) {
  const double tv = i.start_s + std::min(0.2, 0.5 * i.duration_s);
  const Vec3 d = add(bodyPoint(traj, i.body, tv + 0.01), scale(bodyPoint(traj, i.body, tv), -1.0));
  const double v = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / 0.01;
  if (v > 0.1) {
    const double sgn = i.type == InteractionType::kPull ? 1.0 : -1.0;
    i.direction = scale(d, sgn / (v * 0.01));
  }
}

// At the creeping tool, gripper or forearm the hand holds the arm up against its approach or
// lifts it (an upward force tilted up to 40 deg, 10-40 N: the load a table press puts on the
// wrist and joints 2 and 4); every fourth presses the tool down. `grab`: the count of grabs so far.
void grabbingTheWaitingArm(Rng& rc, std::size_t grab, Interaction& i) {
  const bool down = grab % 4 == 0;
  const double tilt = rc.uniform(0.0, 0.7), az = rc.uniform(-kPi, kPi);
  Vec3 f{std::sin(tilt) * std::cos(az), std::sin(tilt) * std::sin(az), std::cos(tilt) * (down ? -1.0 : 1.0)};
  i.direction = i.type == InteractionType::kPull ? scale(f, -1.0) : f;
  i.peak_n = rc.uniform(10.0, 40.0);
  // A quick grip builds up its force in 0.1-0.3 s; a hand that holds the approaching arm back
  // in 0.3-0.6 s (slower than the arm creeps: the tool is stopped, not lifted).
  const bool hold = grab % 2 == 1;
  if (i.type != InteractionType::kTap)
    i.rise_s = std::min(hold ? rc.uniform(0.3, 0.6) : rc.uniform(0.1, 0.3), i.duration_s / 2);
}

Interaction handInteraction(ControlDraws& draws, InteractionType t, const HandWindow& win, const Trajectory& traj) {
  const double len = win.span.second - win.span.first;
  const std::string body = win.pause
                               ? std::string(kGrabBodies[draws.grab_counter++ % kGrabBodies.size()])
                               : std::string(kInteractionBodies[draws.body_counter++ % kInteractionBodies.size()]);
  const double start =
      win.pause ? win.span.first + draws.rng.uniform(0.05, 0.25) : win.span.first + draws.rng.uniform(0.0, 0.25 * len);
  const double max_len = win.span.second - (win.pause ? 0.05 : 0.0) - start;
  Interaction i = randomInteraction(draws.rng, t, body, std::round(start * 100) / 100, max_len);
  i.duration_s = std::round(std::min(i.duration_s, max_len) * 100) / 100;
  if (body == "link1") onBaseLink(draws.rl, traj, i);
  if (!win.pause && body != "link1") holdingBack(traj, i);
  if (win.pause) grabbingTheWaitingArm(draws.rc, draws.grab_counter, i);
  i.rise_s = std::min(std::round(i.rise_s * 1000) / 1000, i.duration_s / 2);
  return i;
}

// Control recording k on free-air motion `ref`.
Plan controlPlan(const Plan& ref, std::size_t k, std::uint64_t seed, ControlDraws& draws) {
  Plan p;
  p.s = ref.s;
  p.s.name = "control_" + std::string("0") + std::to_string(k + 1);
  p.s.task = p.s.name;
  p.s.kind = RecordingKind::kControlContact;
  p.s.reference = p.s.name + "_ref";
  p.s.seed = mix(seed + 200 + k);
  p.group = "control_contact";
  const std::vector<Waypoint> w = withDwells(ref.s.trajectory, draws);
  p.s.trajectory = w;
  p.s.duration_s = std::ceil((w.back().t_s + 0.6) * 10.0) / 10.0;
  const Trajectory traj(w);
  std::size_t j = 0;
  for (const HandWindow& win : handWindows(w)) {
    const Interaction i = handInteraction(draws, kHandTypes[(k + j++) % kHandTypes.size()], win, traj);
    p.s.interactions.push_back(i);
    p.contacts.emplace_back(i.start_s, i.start_s + i.duration_s);
  }
  p.s.description = "Hand interactions (pushes, pulls, taps, guiding) during " + ref.s.name +
                    " with two waypoint pauses, two of them while the arm waits.";
  return p;
}

}  // namespace

void paperSet(std::uint64_t seed, std::vector<Plan>& out) {
  Rng rng(mix(seed));
  paperFreeAir(seed, out);
  ControlDraws draws{rng, Rng(mix(seed ^ 0xC0C0'7AC7ULL)), Rng(mix(seed ^ 0x0BA5'E11AULL))};
  std::vector<Plan> controls;
  for (std::size_t k = 0; k < 9; ++k) controls.push_back(controlPlan(out[k], k, seed, draws));
  for (const Plan& p : controls) {
    out.push_back(p);
    out.push_back(referenceOf(p, mix(p.s.seed + 1)));
  }
  paperCollisions(rng, seed, out);
  paperTasks(rng, seed, out);
}

}  // namespace cep::sim::planning
