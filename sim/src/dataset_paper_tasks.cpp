// The paper set's task contacts (pressing, sliding, pushing boxes) and mixed recordings.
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

/// A tool tilt for a task contact around (x, y): up to ±0.25 rad (14°), leaning back towards
/// the base close in, where leaning forward would bend the elbow past 2.0 rad.
/// `closest`: the smallest distance from the base axis the tool tip takes in that contact [m].
double taskTilt(Rng& rng, double closest) {
  const double t = rng.uniform(-0.25, 0.25);
  return closest < 0.5 ? std::abs(t) : t;
}

// Pressing, sliding and box pushing with the stylus; optionally hand interactions (mixed).
// varied: every other press comes down in one quick, moving approach (the tip still travelling
// sideways and down when it lands) and is held only briefly, as a quick stamping press.
Plan pressTask(Rng& rng, const std::string& name, std::uint64_t seed, int n, bool varied = true) {
  Plan p;
  p.s = base(name, name, RecordingKind::kTaskContact, seed);
  p.group = "task_contact/press";
  Path path(kHomeQ);
  // Tool tilts from their own generator: the other draws stay as they were.
  Rng tilts(mix(seed ^ 0x7117'0001ULL));
  Rng swings(mix(seed ^ 0x54170001'0000ULL));  // elbow swings from their own generator
  for (int k = 0; k < n; ++k) {
    const double swing = varied ? swings.uniform(-0.6, 0.6) : 0.0;  // joint 3, the elbow out of the plane
    const double x = rng.uniform(0.40, 0.65), y = rng.uniform(-0.3, 0.3);
    // 1.5-12 mm below the top: steady press forces from a light touch (~5 N) to ~40 N.
    const double depth = varied ? rng.uniform(0.0015, 0.012) : rng.uniform(0.004, 0.008);
    // The tool's yaw (joint 7) differs from press to press: the wrist sees the press and its
    // friction in another direction of its frame each time.
    const double yaw = varied ? rng.uniform(-2.5, 2.5) : 0.0;
    if (varied && k % 2 == 1) {
      // The approach starts 4-7 cm to the side, within the comfortable reach (0.44-0.68 m).
      double ax = 0.0, ay = 0.0;
      do {
        const double a = rng.uniform(-kPi, kPi), off = rng.uniform(0.04, 0.07);
        ax = x - off * std::cos(a);
        ay = y - off * std::sin(a);
      } while (std::hypot(ax, ay) < 0.44 || std::hypot(ax, ay) > 0.68);
      const double tilt = taskTilt(tilts, std::min(std::hypot(x, y), std::hypot(ax, ay)));
      path.to(toolDownSwung(ax, ay, 0.03, yaw, kStylusLen, tilt, swing), k == 0 ? 1.5 : 0.8);
      const double t0 = path.now();
      path.to(toolDownSwung(x, y, -depth, yaw, kStylusLen, tilt, swing), rng.uniform(0.3, 0.45));
      path.hold(rng.uniform(0.1, 0.5));
      path.to(toolDownSwung(x, y, 0.04, yaw, kStylusLen, tilt, swing), 0.4);
      p.contacts.emplace_back(t0, path.now());
      continue;
    }
    const double tilt = varied ? taskTilt(tilts, std::hypot(x, y)) : 0.0;
    path.to(toolDownSwung(x, y, 0.04, yaw, kStylusLen, tilt, swing), k == 0 ? 1.5 : 0.8);
    path.to(toolDownSwung(x, y, 0.005, yaw, kStylusLen, tilt, swing), 0.6);
    const double t0 = path.now();
    if (varied) {
      // A force-ramped press: down to the touch, then the force is built up over 0.3-1.5 s.
      path.to(toolDownSwung(x, y, 0.0, yaw, kStylusLen, tilt, swing), 0.3);
      path.to(toolDownSwung(x, y, -depth, yaw, kStylusLen, tilt, swing), rng.uniform(0.3, 1.5));
    } else {
      path.to(toolDownSwung(x, y, -depth, yaw, kStylusLen, tilt, swing), 1.0);
    }
    path.hold(varied ? rng.uniform(0.1, 2.2) : rng.uniform(0.6, 1.4));
    path.to(toolDownSwung(x, y, 0.04, yaw, kStylusLen, tilt, swing), 0.6);
    p.contacts.emplace_back(t0 - 0.2, path.now());
  }
  path.to(kHomeQ, 1.3);
  finish(p.s, path);
  p.s.description = varied ? "Repetitive pressing on the table: the stylus tip commanded 1.5-12 mm below the top; "
                             "every other press is a quick one landing from a moving approach."
                           : "Repetitive pressing on the table: the stylus tip commanded 4-8 mm below the top.";
  return p;
}

// varied: every other stroke lands while moving along the stroke and runs about three times faster.
Plan slideTask(Rng& rng, const std::string& name, std::uint64_t seed, int n, bool varied = true) {
  Plan p;
  p.s = base(name, name, RecordingKind::kTaskContact, seed);
  p.group = "task_contact/slide";
  Path path(kHomeQ);
  Rng tilts(mix(seed ^ 0x7117'0002ULL));       // tool tilts from their own generator
  Rng swings(mix(seed ^ 0x54170002'0000ULL));  // elbow swings from their own generator
  for (int k = 0; k < n; ++k) {
    const double swing = varied ? swings.uniform(-0.6, 0.6) : 0.0;  // joint 3, the elbow out of the plane
    // A stroke that starts and ends well within reach (0.44 to 0.68 m from the base).
    double x = 0.0, y = 0.0, dx = 0.0, dy = 0.0, len = 0.0;
    do {
      x = rng.uniform(0.46, 0.62);
      y = rng.uniform(-0.25, 0.25);
      const double ang = rng.uniform(-kPi, kPi);
      len = rng.uniform(0.1, 0.18);
      dx = std::cos(ang);
      dy = std::sin(ang);
    } while (std::hypot(x + dx * len, y + dy * len) < 0.44 || std::hypot(x + dx * len, y + dy * len) > 0.68 ||
             std::abs(y + dy * len) > 0.35 || std::hypot(x, y) > 0.68 || std::hypot(x, y) < 0.44 ||
             std::hypot(x - dx * 0.06, y - dy * 0.06) < 0.42 || std::hypot(x - dx * 0.06, y - dy * 0.06) > 0.7);
    const double depth = varied ? rng.uniform(0.0015, 0.01) : rng.uniform(0.004, 0.008);
    const double yaw = varied ? rng.uniform(-2.5, 2.5) : 0.0;  // tool orientation, as for presses
    const double closest =
        std::min({std::hypot(x, y), std::hypot(x + dx * len, y + dy * len), std::hypot(x - dx * 0.06, y - dy * 0.06)});
    const double tilt = varied ? taskTilt(tilts, closest) : 0.0;
    // Varying pressure along the stroke: each quarter ends 1.5-10 mm below the top.
    auto depthAt = [&](int s) { return varied && s > 0 ? rng.uniform(0.0015, 0.01) : depth; };
    if (varied && k % 2 == 0) {
      path.to(toolDownSwung(x - dx * 0.06, y - dy * 0.06, 0.015, yaw, kStylusLen, tilt, swing), k == 0 ? 1.5 : 0.8);
      const double t0 = path.now();
      path.to(toolDownSwung(x, y, -depth, yaw, kStylusLen, tilt, swing), rng.uniform(0.25, 0.35));
      const double seg = rng.uniform(0.15, 0.25);
      for (int s = 1; s <= 4; ++s)
        path.to(toolDownSwung(x + dx * len * s / 4, y + dy * len * s / 4, -depthAt(s), yaw, kStylusLen, tilt, swing),
                seg);
      path.to(toolDownSwung(x + dx * len, y + dy * len, 0.04, yaw, kStylusLen, tilt, swing), 0.5);
      p.contacts.emplace_back(t0, path.now());
      continue;
    }
    path.to(toolDownSwung(x, y, 0.04, yaw, kStylusLen, tilt, swing), k == 0 ? 1.5 : 0.8);
    path.to(toolDownSwung(x, y, 0.005, yaw, kStylusLen, tilt, swing), 0.6);
    const double t0 = path.now();
    path.to(toolDownSwung(x, y, -depth, yaw, kStylusLen, tilt, swing), varied ? rng.uniform(0.3, 1.0) : 0.8);
    for (int s = 1; s <= 4; ++s)
      path.to(toolDownSwung(x + dx * len * s / 4, y + dy * len * s / 4, -depthAt(s), yaw, kStylusLen, tilt, swing),
              0.5);
    path.to(toolDownSwung(x + dx * len, y + dy * len, 0.04, yaw, kStylusLen, tilt, swing), 0.6);
    p.contacts.emplace_back(t0 - 0.2, path.now());
  }
  path.to(kHomeQ, 1.3);
  finish(p.s, path);
  p.s.description = varied ? "Sliding with pressure: stylus strokes of 10-18 cm, 1.5-10 mm below the table top; "
                             "every other stroke lands while moving and runs at about 0.2 m/s."
                           : "Sliding with pressure: stylus strokes of 10-18 cm, 4-8 mm below the table top.";
  return p;
}

Plan pushTask(Rng& rng, const std::string& name, std::uint64_t seed) {
  Plan p;
  p.s = base(name, name, RecordingKind::kTaskContact, seed);
  p.group = "task_contact/push";
  Path path(kHomeQ);
  Rng tilts(mix(seed ^ 0x7117'0003ULL));       // tool tilts from their own generator
  Rng swings(mix(seed ^ 0x54170003'0000ULL));  // elbow swings from their own generator
  const std::array<Vec3, 3> spots{{{0.53, 0.22, 0}, {0.6, 0.0, 0}, {0.53, -0.22, 0}}};
  for (std::size_t k = 0; k < spots.size(); ++k) {
    BoxSpec b;
    b.name = "b" + std::to_string(k + 1);
    const double h = rng.uniform(0.03, 0.045);
    b.half_size_m = {h, h, h};
    b.mass_kg = rng.uniform(0.2, 1.0);
    b.friction = rng.uniform(0.3, 0.8);
    const double yaw = rng.uniform(-2.5, 2.5);  // the stylus' orientation about its axis
    b.pos_m = {spots[k][0] + rng.uniform(-0.02, 0.02), spots[k][1] + rng.uniform(-0.02, 0.02), h};
    p.s.boxes.push_back(b);
    // The push direction: the middle box away from the base (within 29 degrees), a side box
    // anywhere from away from the base to sideways (86 degrees), outwards so that it never meets
    // another box or the tool's next landing spot. A sideways push loads the vertical base joint
    // as a hand does.
    const double radial = std::atan2(b.pos_m[1], b.pos_m[0]), u = rng.uniform(-0.5, 0.5);
    const double ang = k == 1 ? radial + u : radial + (b.pos_m[1] > 0 ? 1.5 : -1.5) * (u + 0.5);
    const double dx = std::cos(ang), dy = std::sin(ang);
    // The tool lands 7 cm before the box's face across the push direction (h (|dx| + |dy|) from
    // the centre), so that the tilted tool and gripper clear every edge of the box on the way down.
    const double extent = h * (std::abs(dx) + std::abs(dy)), push = rng.uniform(0.07, 0.1);
    const double back = extent + 0.07, sx = b.pos_m[0] - dx * back, sy = b.pos_m[1] - dy * back;
    const double reach = back - h + push - 0.03;  // the tool ends 4-9 cm past the box's face
    const double tilt = taskTilt(tilts, std::min(std::hypot(sx, sy), std::hypot(sx + dx * reach, sy + dy * reach)));
    const double swing = swings.uniform(-0.6, 0.6);  // joint 3, the elbow out of the plane
    path.to(toolDownSwung(sx, sy, 2 * h + 0.06, yaw, kStylusLen, tilt, swing), k == 0 ? 1.5 : 1.0);
    path.to(toolDownSwung(sx, sy, 0.015, yaw, kStylusLen, tilt, swing), 0.8);
    const double t0 = path.now();
    const double seg = k % 2 == 0 ? rng.uniform(0.25, 0.4) : 0.6;  // faster pushes along the same path
    for (int s = 1; s <= 3; ++s) {
      const double f = reach * s / 3;
      path.to(toolDownSwung(sx + dx * f, sy + dy * f, 0.015, yaw, kStylusLen, tilt, swing), seg);
    }
    path.hold(0.2);
    const double f = reach;
    path.to(toolDownSwung(sx + dx * (f - 0.03), sy + dy * (f - 0.03), 0.015, yaw, kStylusLen, tilt, swing), 0.5);
    path.to(toolDownSwung(sx + dx * (f - 0.03), sy + dy * (f - 0.03), 2 * h + 0.08, yaw, kStylusLen, tilt, swing), 0.8);
    p.contacts.emplace_back(t0, path.now());
  }
  path.to(kHomeQ, 1.3);
  finish(p.s, path);
  p.s.description = "Pushing boxes of 0.2-1 kg across the table with the stylus.";
  return p;
}

}  // namespace

void paperTasks(Rng& rng, std::uint64_t seed, std::vector<Plan>& out) {
  // Task contacts: 3 pressing, 3 sliding, 2 box pushing recordings, 3 events each.
  std::vector<Plan> tasks;
  for (int k = 0; k < 3; ++k)
    tasks.push_back(pressTask(rng, "press_0" + std::to_string(k + 1), mix(seed + 300 + k), 3));
  for (int k = 0; k < 3; ++k)
    tasks.push_back(slideTask(rng, "slide_0" + std::to_string(k + 1), mix(seed + 310 + k), 3));
  for (int k = 0; k < 2; ++k) tasks.push_back(pushTask(rng, "push_0" + std::to_string(k + 1), mix(seed + 320 + k)));
  // Combined task + control: a hand force during a press/slide, and one in free air.
  for (int k = 0; k < 2; ++k) {
    Plan p = k == 0 ? pressTask(rng, "mixed_01", mix(seed + 330), 3, false)
                    : slideTask(rng, "mixed_02", mix(seed + 331), 3, false);
    p.s.kind = RecordingKind::kMixed;
    p.group = "mixed";
    // During the second contact: a downward or sideways hand force on the tool or gripper, from
    // 1.3 s into the contact's interval until the lift, so that the contact begins as the task's
    // and the person joins it. The descent starts 0.2 s into the interval and reaches its depth
    // at 1.0 s (slide) or 1.2 s (press); the hand comes 0.7-0.9 s after the touch.
    const Interval& c = p.contacts[1];
    Interaction during;
    during.type = k == 0 ? InteractionType::kPush : InteractionType::kPull;
    during.body = k == 0 ? "tool" : "gripper";
    during.point_m = {0, 0, k == 0 ? 0.1 : 0.035};
    during.direction = k == 0 ? Vec3{0.0, 0.0, -1.0} : Vec3{-0.6, 0.8, 0.0};
    during.start_s = std::round((c.first + 1.3) * 100) / 100;
    during.duration_s = std::round((c.second - c.first - 1.9) * 100) / 100;
    during.rise_s = std::min(0.25, during.duration_s / 2);
    during.peak_n = rng.uniform(10.0, 20.0);
    p.s.interactions.push_back(during);
    // Between the second and third contact: a push at the elbow in free air.
    const Interval& c3 = p.contacts[2];
    Interaction free = randomInteraction(rng, InteractionType::kPush, "link4", 0.0, 0.0);
    free.start_s = std::round((c.second + 0.3) * 100) / 100;
    free.duration_s = std::round(std::min(1.2, c3.first - c.second - 0.7) * 100) / 100;
    free.rise_s = std::min(free.rise_s, free.duration_s / 2);
    p.s.interactions.push_back(free);
    p.contacts.emplace_back(free.start_s, free.start_s + free.duration_s);
    p.s.description = "Task contacts with a hand force during the second one and a push in free air.";
    tasks.push_back(p);
  }
  for (Plan& p : tasks) {
    p.s.reference = p.s.name + "_ref";
    out.push_back(p);
    out.push_back(taskReferenceOf(p, mix(p.s.seed + 1)));
  }
}

}  // namespace cep::sim::planning
