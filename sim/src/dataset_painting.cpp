// The painting set: paint roller, two strokes on the table with free-air moves between.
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

// The painting set: paint roller, two strokes on the table with free-air moves between.
struct PaintingPath {
  Path path{paintingStart()};
  Interval stroke1, stroke2;  // contact intervals of the two strokes
  double via_t = 0.0;         // time of the outermost point of the free-air move between them
  static Joints paintingStart() { return toolDown(0.38, 0.0, 0.42, 0.0, kRollerLen); }
};

// Two radial strokes, on the rays through (kStrokeX0..kStrokeX1, +-kStrokeY)'s middle, from the
// radius of (kStrokeX0, kStrokeY) out to that of (kStrokeX1, kStrokeY); the roller's axle is
// across the stroke (q7 = pi/2 keeps it normal to the arm's plane, which holds the stroke), so the
// roller rolls. Between them a free-air move through an outer via point.
constexpr double kStrokeY = 0.25, kStrokeX0 = 0.40, kStrokeX1 = 0.65;
constexpr Vec3 kPaintVia{0.72, 0.0, 0.22};

/// Azimuth of the stroke on the side y = side * kStrokeY [rad].
double strokeAzimuth(double side) {
  return std::atan2(side * kStrokeY, 0.5 * (kStrokeX0 + kStrokeX1));
}

PaintingPath paintingPath(double depth) {
  PaintingPath p;
  Path& path = p.path;
  auto down = [](double x, double y, double z) { return toolDown(x, y, z, kPi / 2, kRollerLen); };
  const double r0 = std::hypot(kStrokeX0, kStrokeY), r1 = std::hypot(kStrokeX1, kStrokeY);
  auto stroke = [&](double side, double lead) {
    const double az = strokeAzimuth(side);
    auto at = [&](double r, double z) { return down(r * std::cos(az), r * std::sin(az), z); };
    path.to(at(r0, 0.08), lead);
    path.to(at(r0, 0.004), 0.7);
    const double t0 = path.now();
    path.to(at(r0, -depth), 0.5);
    for (int s = 1; s <= 4; ++s) path.to(at(r0 + (r1 - r0) * s / 4, -depth), 0.6);
    path.to(at(r1, 0.08), 0.6);
    return Interval{t0 - 0.2, path.now()};
  };
  p.stroke1 = stroke(1.0, 1.6);
  path.to(down(kPaintVia[0], kPaintVia[1], kPaintVia[2]), 1.3);
  p.via_t = path.now();
  path.to(down(kStrokeX0 + 0.02, -0.08, 0.15), 1.2);
  p.stroke2 = stroke(-1.0, 0.8);
  path.to(PaintingPath::paintingStart(), 1.6);
  return p;
}

Scenario paintingBase(const std::string& name, RecordingKind kind, std::uint64_t seed) {
  Scenario s = base(name, "painting", kind, seed);
  s.robot_params.tool.kind = ToolKind::kRoller;
  s.robot_params.tool.length_m = kRollerLen;
  s.robot_params.tool.mass_kg = 0.35;
  s.robot_params.tool.com_m = {0.0, 0.0, 0.09};
  return s;
}

double wrapAngle(double a) {
  while (a > kPi) a -= 2 * kPi;
  while (a < -kPi) a += 2 * kPi;
  return a;
}

// The task's reference (DBM, thesis §2.2): the taught strokes, no human; and the same strokes
// in free air (table lowered): free-air data for the threshold detector.
void paintingReferences(std::uint64_t seed, const PaintingPath& taught, std::vector<Plan>& out) {
  Plan r;
  r.s = paintingBase("painting_reference", RecordingKind::kTaskContact, mix(seed + 1));
  finish(r.s, taught.path);
  r.contacts = {taught.stroke1, taught.stroke2};
  r.s.description = "The painting task without human interaction: the reference of every trial.";
  r.group = "reference";
  r.ref_of = "painting";
  out.push_back(r);
  Plan f = r;
  f.s.name = "painting_free_air";
  f.s.kind = RecordingKind::kFreeAir;
  f.s.seed = mix(seed + 2);
  f.s.model_seed = mix(seed + 1);  // the same session's robot model
  f.s.table.center_m[2] = -0.08;
  f.contacts.clear();
  f.s.description = "The painting task in free air (table lowered).";
  f.group = "free_air";
  f.ref_of.clear();
  out.push_back(f);
}

// A control contact of trial `trial`: pulling the roller down during a stroke, or lifting at the
// gripper or the arm, or pushing, during the free-air move between the strokes.
void paintingControl(Rng& rng, int trial, const PaintingPath& taught, Plan& p) {
  Interaction i;
  const int variant = trial % 4;
  i.peak_n = rng.uniform(10.0, 30.0);
  if (variant == 0) {
    i.type = InteractionType::kPull;
    i.body = "tool";
    i.point_m = {0, 0, kRollerLen - 0.03};
    i.direction = {0, 0, 1};
    const Interval& c = trial % 8 == 0 ? taught.stroke1 : taught.stroke2;
    i.start_s = c.first + 0.8;
    i.duration_s = c.second - c.first - 1.5;
  } else {
    i.type = InteractionType::kPush;
    i.body = variant == 1 ? "gripper" : (trial % 2 == 0 ? "link4" : "link3");
    i.point_m = {0, 0, variant == 1 ? 0.035 : 0.1};
    const double a = rng.uniform(-kPi, kPi);
    i.direction = variant == 3 ? Vec3{std::cos(a), std::sin(a), 0.0} : Vec3{0.0, 0.0, 1.0};
    i.start_s = taught.stroke1.second + rng.uniform(0.3, 0.5);
    i.duration_s = std::min(rng.uniform(0.6, 1.8), taught.stroke2.first - 0.4 - i.start_s);
    p.contacts.emplace_back(i.start_s, i.start_s + i.duration_s);
  }
  i.start_s = std::round(i.start_s * 100) / 100;
  i.duration_s = std::round(i.duration_s * 100) / 100;
  i.rise_s = std::min(rng.uniform(0.1, 0.5), i.duration_s / 2);
  p.s.interactions.push_back(i);
  const char* what[] = {"pulling the roller down during a stroke", "lifting the robot at the gripper",
                        "lifting the robot at the arm", "pushing the arm"};
  p.s.description = std::string("Painting with a control contact: ") + what[variant] + ".";
}

// A collision of trial `trial`: during a stroke or in free air between the strokes.
void paintingCollision(Rng& rng, int trial, const PaintingPath& taught, Plan& p) {
  DummySpec& d = p.s.dummy;
  d.enabled = true;
  if (trial % 2 == 0) {
    // During a stroke: the dummy's arm hangs onto the stroke path, its lowest point 5 mm above
    // the table; the roller runs into it.
    const double off = rng.uniform(-0.02, 0.02);  // across the stroke
    const double x = rng.uniform(0.56, 0.60);
    const double y = x * std::tan(strokeAzimuth(trial % 4 == 0 ? 1.0 : -1.0)) + off;
    d.yaw_rad = wrapAngle(std::atan2(y, x) + kPi / 2);  // head away from the robot
    d.pos_m = {x, y, 0.005 + 0.05 + 0.30};
    d.mount = trial % 3 == 0 ? DummyMount::kSpring : DummyMount::kFixed;
    tissueOf(rng, 2, d);
    p.s.description = "Painting with a collision: the dummy's arm hangs onto a stroke path.";
    return;
  }
  // In free air: a dummy part beside the outermost point of the move between the strokes, 2-4 cm
  // deeper than touching the gripper.
  const Trajectory traj(p.s.trajectory);
  const ArmPoints a = armPoints(traj.at(taught.via_t).q, kRollerLen);
  const bool head = trial % 4 == 1;
  const double rho = head ? 0.1 : 0.08;
  const double pen = rng.uniform(0.02, 0.04);
  const double phi = std::atan2(a.gripper[1], a.gripper[0]);
  const Vec3 radial{std::cos(phi), std::sin(phi), 0.0};
  const Vec3 c = add(a.gripper, scale(radial, rho + kGripperRadiusM - pen));
  const double yaw = wrapAngle(head ? phi - kPi / 2 : phi + kPi / 2);
  d.yaw_rad = yaw;
  d.mount = trial % 3 == 0 ? DummyMount::kSpring : DummyMount::kFixed;
  tissueOf(rng, head ? 0 : 1, d);
  d.pos_m = head ? Vec3{c[0] - 0.19 * std::sin(yaw), c[1] + 0.19 * std::cos(yaw), c[2] - 0.24} : c;
  p.contacts.emplace_back(taught.via_t - 0.5, taught.via_t + 0.5);
  p.s.description = std::string("Painting with a collision in free air: the gripper runs into the dummy's ") +
                    (head ? "head" : "shoulder") + " between the strokes.";
}

}  // namespace

void paintingSet(std::uint64_t seed, std::vector<Plan>& out) {
  Rng rng(mix(seed ^ 0x5A17));
  // The taught strokes, 6 mm into the table: the reference and every trial run them.
  const PaintingPath taught = paintingPath(0.006);
  paintingReferences(seed, taught, out);
  for (int k = 0; k < 60; ++k) {
    const int type = k / 20;  // 0 task, 1 control, 2 collision
    const int trial = k % 20;
    const RecordingKind kinds[] = {RecordingKind::kTaskContact, RecordingKind::kControlContact,
                                   RecordingKind::kCollision};
    const char* prefixes[] = {"paint_task_", "paint_control_", "paint_collision_"};
    const std::string name = prefixes[type] + std::string(trial < 9 ? "0" : "") + std::to_string(trial + 1);
    Plan p;
    p.s = paintingBase(name, kinds[type], mix(seed + 1000 + static_cast<std::uint64_t>(k)));
    p.s.model_seed = mix(seed + 1);  // one session: the reference's robot model
    p.s.reference = "painting_reference";
    p.group = std::string(toString(kinds[type]));
    // Every trial replays the taught strokes of the reference; the table is bolted where it was,
    // as for the paper set's task references.
    p.s.table.center_m[2] += rng.uniform(-kTableRepeatM, kTableRepeatM);
    finish(p.s, taught.path);
    p.contacts = {taught.stroke1, taught.stroke2};
    if (type == 1) {
      paintingControl(rng, trial, taught, p);
    } else if (type == 2) {
      paintingCollision(rng, trial, taught, p);
    } else {
      p.s.description = "Painting: two roller strokes on the table (pure task contact).";
    }
    out.push_back(p);
  }
}

}  // namespace cep::sim::planning
