#include "cep/sim/dataset.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <map>
#include <mutex>
#include <numbers>
#include <random>
#include <set>
#include <thread>
#include <utility>

#include "cep/core/error.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/sim/trajectory.hpp"
#include "cep/sim/twin.hpp"
#include "cep/io/recording_file.hpp"

namespace cep::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kFlange = 0.078;     // joint 6 to flange [m]
constexpr double kStylusLen = 0.12;   // default stylus length [m]
constexpr double kRollerLen = 0.15;   // paint roller length [m]
constexpr double kSpeedMargin = 0.8;  // fraction of the joint speed limit the planner aims at
constexpr double kTableRepeatM = 0.0002;  // a bolted table's top from run to run: within ±0.2 mm

// ---------------------------------------------------------------------------------------------
// Random numbers: a seeded generator with portable uniform draws.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : g_(seed) {}
  double uniform(double a, double b) { return a + (b - a) * (static_cast<double>(g_() >> 11) * 0x1.0p-53); }
  double sign() { return (g_() & 1U) != 0 ? 1.0 : -1.0; }

 private:
  std::mt19937_64 g_;
};

std::uint64_t mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

// ---------------------------------------------------------------------------------------------
// Kinematics of the twin's arm (docs/scenarios.md joint conventions).
using Mat3 = std::array<double, 9>;

Mat3 mul(const Mat3& a, const Mat3& b) {
  Mat3 c{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) c[3 * i + j] += a[3 * i + k] * b[3 * k + j];
  return c;
}
Vec3 apply(const Mat3& r, const Vec3& v) {
  return {r[0] * v[0] + r[1] * v[1] + r[2] * v[2], r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
          r[6] * v[0] + r[7] * v[1] + r[8] * v[2]};
}
Vec3 add(const Vec3& a, const Vec3& b) {
  return {a[0] + b[0], a[1] + b[1], a[2] + b[2]};
}
Vec3 scale(const Vec3& a, double k) {
  return {a[0] * k, a[1] * k, a[2] * k};
}

/// Points of the arm in the base frame: body origins link1..link7, gripper centre, tool tip.
struct ArmPoints {
  std::array<Vec3, kJointCount> link{};
  std::array<Mat3, kJointCount> rot{};
  Vec3 flange{}, gripper{}, tip{}, tool_mid{};
};

ArmPoints forward(const Joints& q, double tool_len) {
  constexpr std::array<double, kJointCount> kOffset{0.0, 0.31, 0.2, 0.2, 0.2, 0.19, 0.0};
  ArmPoints a;
  Mat3 r{1, 0, 0, 0, 1, 0, 0, 0, 1};
  Vec3 p{0, 0, 0};
  for (std::size_t i = 0; i < kJointCount; ++i) {
    p = add(p, apply(r, {0, 0, kOffset[i]}));
    const double c = std::cos(q[i]), s = std::sin(q[i]);
    const Mat3 j = i % 2 == 0 ? Mat3{c, -s, 0, s, c, 0, 0, 0, 1} : Mat3{c, 0, s, 0, 1, 0, -s, 0, c};
    r = mul(r, j);
    a.link[i] = p;
    a.rot[i] = r;
  }
  a.flange = add(p, apply(r, {0, 0, kFlange}));
  a.gripper = add(a.flange, apply(r, {0, 0, 0.035}));
  a.tip = add(a.flange, apply(r, {0, 0, tool_len}));
  a.tool_mid = add(a.flange, apply(r, {0, 0, 0.5 * (0.07 + tool_len)}));
  return a;
}

/// Tool pointing down with its tip at (x, y, z), tilted by `tilt` [rad] from the vertical in
/// the arm's plane (positive: the tool leans back towards the base); q7 = yaw. Elbow up.
Joints toolDown(double x, double y, double z, double yaw = 0.0, double tool_len = kStylusLen, double tilt = 0.0) {
  const double r = std::hypot(x, y) + (kFlange + tool_len) * std::sin(tilt);
  const double zw = z + (kFlange + tool_len) * std::cos(tilt);
  const double h = zw - 0.31;
  constexpr double a = 0.4, b = 0.39;
  const double c4 = (r * r + h * h - a * a - b * b) / (2 * a * b);
  if (c4 > 1.0 || c4 < -1.0) throw InvalidArgument("dataset: tool point out of reach");
  const double q4 = std::acos(c4);
  const double q2 = std::atan2(r, h) - std::atan2(b * std::sin(q4), a + b * std::cos(q4));
  return {std::atan2(y, x), q2, 0.0, q4, 0.0, kPi - q2 - q4 + tilt, yaw};
}

/// The same tool pose with the elbow swung out of the arm's plane: joint 3 at `swing` [rad] and
/// joints 1, 2, 4, 5, 6 solved (Gauss-Newton from the planar pose, the swing reached in steps) so
/// that the tool tip and the tool's axis are where `toolDown` puts them; q7 = yaw. A 7-DoF arm
/// holds a pose with its elbow anywhere on a circle, and a person teaching it leaves the elbow
/// where it falls, not in the vertical plane through the base. swing = 0 is `toolDown` itself.
Joints toolDownSwung(double x, double y, double z, double yaw, double tool_len, double tilt, double swing) {
  Joints q = toolDown(x, y, z, yaw, tool_len, tilt);
  if (swing == 0.0) return q;
  const ArmPoints goal = forward(q, tool_len);
  const Vec3 axis_goal = apply(goal.rot[6], {0, 0, 1});
  constexpr std::array<std::size_t, 5> kFree{0, 1, 3, 4, 5};
  using Residual = std::array<double, 6>;
  auto residual = [&](const Joints& qq) {
    const ArmPoints a = forward(qq, tool_len);
    const Vec3 axis = apply(a.rot[6], {0, 0, 1});
    Residual e{};
    for (std::size_t i = 0; i < 3; ++i) {
      e[i] = a.tip[i] - goal.tip[i];
      e[3 + i] = 0.2 * (axis[i] - axis_goal[i]);  // 0.2 m: an angle error weighed as the tip's
    }
    return e;
  };
  auto norm = [](const Residual& e) {
    double n = 0.0;
    for (double v : e) n += v * v;
    return std::sqrt(n);
  };
  constexpr int kSteps = 4;
  for (int step = 1; step <= kSteps; ++step) {
    q[2] = swing * step / kSteps;
    for (int it = 0; it < 30; ++it) {
      const Residual e = residual(q);
      if (norm(e) < 1e-12) break;
      std::array<Residual, 5> jac{};  // columns: d e / d q_free[c]
      for (std::size_t c = 0; c < 5; ++c) {
        Joints qp = q, qm = q;
        qp[kFree[c]] += 1e-7;
        qm[kFree[c]] -= 1e-7;
        const Residual ep = residual(qp), em = residual(qm);
        for (std::size_t r = 0; r < 6; ++r) jac[c][r] = (ep[r] - em[r]) / 2e-7;
      }
      // Gauss-Newton step: (J^T J) dq = -J^T e, by elimination with partial pivoting.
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
        if (std::abs(m[c][c]) < 1e-14) throw InvalidArgument("dataset: a singular arm pose with the elbow swung out");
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
  }
  if (norm(residual(q)) > 1e-7)
    throw InvalidArgument("dataset: no arm pose with the elbow swung out for this tool point");
  for (std::size_t i = 0; i < kJointCount; ++i) {
    // Joints 2, 4, 6: ±120° less a margin (2.05 rad); joints 1, 3, 5, 7: ±170° less a margin.
    if (std::abs(q[i]) > (i % 2 == 1 ? 2.05 : 2.9))
      throw InvalidArgument("dataset: a swung-out arm pose turns joint " + std::to_string(i + 1) + " past its limit");
  }
  return q;
}

/// A tool tilt for a task contact around (x, y): up to ±0.25 rad (14°), leaning back towards
/// the base close in, where leaning forward would bend the elbow past 2.0 rad.
/// `closest`: the smallest distance from the base axis the tool tip takes in that contact [m].
double taskTilt(Rng& rng, double closest) {
  const double t = rng.uniform(-0.25, 0.25);
  return closest < 0.5 ? std::abs(t) : t;
}

// ---------------------------------------------------------------------------------------------
// Trajectory building: waypoints with segment times that respect the arm's speed limits.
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

using Interval = std::pair<double, double>;

/// Number of contact episodes of planned intervals that begin before `end` (overlapping or
/// nearly touching intervals merge, as the twin's event ids do).
std::size_t countEpisodes(std::vector<Interval> iv, double end) {
  std::sort(iv.begin(), iv.end());
  std::size_t n = 0;
  double reach = -1e9;
  for (const Interval& i : iv) {
    if (i.first >= end) continue;
    if (n == 0 || i.first > reach + 0.1) ++n;
    reach = std::max(reach, i.second);
  }
  return n;
}

struct Plan {
  Scenario s;
  std::string group;
  std::vector<Interval> contacts;
  std::string ref_of;  // for a generated reference: the name of its recording
};

Scenario base(const std::string& name, const std::string& task, const std::string& kind, std::uint64_t seed) {
  Scenario s;
  s.name = name;
  s.task = task;
  s.kind = kind;
  s.seed = seed;
  return s;
}

void finish(Scenario& s, const Path& p, double tail = 0.6) {
  s.trajectory = p.waypoints();
  s.duration_s = std::ceil((p.now() + tail) * 10.0) / 10.0;
}

// A free-air reference of a contact scenario: same trajectory, no dummy, no boxes, no hand
// forces, the table lowered out of reach; another seed (another run of the same robot).
Plan referenceOf(const Plan& p, std::uint64_t seed) {
  Plan r;
  r.s = p.s;
  r.s.name = p.s.name + "_ref";
  r.s.kind = "free_air";
  r.s.reference.clear();
  r.s.seed = seed;
  r.s.dummy.enabled = false;
  r.s.boxes.clear();
  r.s.interactions.clear();
  r.s.table.center_m[2] = -0.08;
  r.s.description = "Free-air reference of " + p.s.name + ": the same trajectory without world contacts.";
  r.group = "reference";
  r.ref_of = p.s.name;
  return r;
}

// The reference of a task-contact scenario (thesis §2.2: "task-contacts are part of the reference
// sample ... once run without human interaction"): the same trajectory in the same world, the
// table and boxes kept, no dummy and no hand forces; another seed, and the world as it is on
// another run: the bolted table where it was (its top within ±0.2 mm, its surface friction within
// ±5 %), the boxes as a person sets them up again (within ±3 mm, friction within ±10 %).
Plan taskReferenceOf(const Plan& p, std::uint64_t seed) {
  Plan r = referenceOf(p, seed);
  Rng rng(mix(seed ^ 0x7A5C'0F0EULL));
  r.s.kind = "task_contact";
  r.s.table = p.s.table;
  r.s.table.center_m[2] += rng.uniform(-kTableRepeatM, kTableRepeatM);
  r.s.table.friction *= rng.uniform(0.95, 1.05);
  r.s.boxes = p.s.boxes;
  for (BoxSpec& b : r.s.boxes) {
    b.pos_m[0] += rng.uniform(-0.003, 0.003);
    b.pos_m[1] += rng.uniform(-0.003, 0.003);
    b.friction *= rng.uniform(0.9, 1.1);
  }
  // Its contacts: the task's own, not the hand forces of the recording.
  r.contacts.clear();
  for (const Interval& c : p.contacts) {
    const bool hand = std::any_of(p.s.interactions.begin(), p.s.interactions.end(), [&](const Interaction& i) {
      return std::abs(c.first - i.start_s) < 1e-9 && std::abs(c.second - (i.start_s + i.duration_s)) < 1e-9;
    });
    if (!hand) r.contacts.push_back(c);
  }
  r.s.description = "Reference of " + p.s.name + ": the same task, its table and boxes set up again, no human.";
  return r;
}

// ---------------------------------------------------------------------------------------------
// The paper set.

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

// Tissue of the dummy's parts (a padded cover, softer than the ISO/TS 15066 body-region
// constants, which include the bone): head 15-25, shoulder 10-16, arm 8-12 kN/m (for the 4 kg
// reference mass of mjcf_builder.cpp: natural frequencies of 45-80 rad/s, an impact rises in
// 10-25 ms); damping ratio 0.25-0.5 (visco-elastic tissue that gives back part of the energy).
void tissueOf(Rng& rng, int part, DummySpec& d) {
  const std::array<std::array<double, 2>, 3> k{{{15000.0, 25000.0}, {10000.0, 16000.0}, {8000.0, 12000.0}}};
  const auto pi = static_cast<std::size_t>(part);
  d.tissue_stiffness_n_per_m = std::round(rng.uniform(k[pi][0], k[pi][1]));
  d.tissue_damping_ratio = std::round(rng.uniform(0.25, 0.5) * 100) / 100;
}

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
      const ArmPoints a = forward(q, kStylusLen);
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

// Pressing, sliding and box pushing with the stylus; optionally hand interactions (mixed).
// varied: every other press comes down in one quick, moving approach (the tip still travelling
// sideways and down when it lands) and is held only briefly, as a quick stamping press.
Plan pressTask(Rng& rng, const std::string& name, std::uint64_t seed, int n, bool varied = true) {
  Plan p;
  p.s = base(name, name, "task_contact", seed);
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
  p.s = base(name, name, "task_contact", seed);
  p.group = "task_contact/slide";
  Path path(kHomeQ);
  Rng tilts(mix(seed ^ 0x7117'0002ULL));  // tool tilts from their own generator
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
    const double closest = std::min({std::hypot(x, y), std::hypot(x + dx * len, y + dy * len),
                                     std::hypot(x - dx * 0.06, y - dy * 0.06)});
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
  p.s = base(name, name, "task_contact", seed);
  p.group = "task_contact/push";
  Path path(kHomeQ);
  Rng tilts(mix(seed ^ 0x7117'0003ULL));  // tool tilts from their own generator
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

void paperSet(std::uint64_t seed, std::vector<Plan>& out) {
  Rng rng(mix(seed));
  const auto motions = freeMotions();
  for (std::size_t k = 0; k < motions.size(); ++k) {
    Plan p;
    p.s = base(motions[k].first, motions[k].first, "free_air", mix(seed + 100 + k));
    finish(p.s, motions[k].second);
    p.s.description = "Free-air motion " + motions[k].first + " (reference of its task).";
    p.group = "free_air";
    out.push_back(p);
  }
  // Control contacts: 9 recordings on the first 9 free-air motions, each with two slow waypoint
  // approaches (dwell, the arm creeping forward and down) added, as a robot that waits for its
  // operator; 4 hand interactions each: two timed into the approaches (where people grab a
  // waiting arm: tool, gripper, forearm; holding it up or lifting it like a table press loads
  // it, some pressing the tool down) and two during motion (every body in turn: link1..7, gripper, tool; a hand
  // holding the moving arm back, against the point's velocity), every type. Each has its own
  // free-air reference of the same (paused) trajectory.
  const std::array<InteractionType, 4> types{InteractionType::kPush, InteractionType::kPull, InteractionType::kTap,
                                             InteractionType::kGuide};
  const std::array<const char*, 4> grab_bodies{"tool", "gripper", "link4", "tool"};
  std::size_t body_counter = 0, grab_counter = 0;
  std::vector<Plan> controls;
  // The control scenarios' own draws (creep, hand directions and forces) come from a second
  // generator, so the main one (and the collision recordings drawn from it next) is unchanged.
  Rng rc(mix(seed ^ 0xC0C0'7AC7ULL));
  Rng rl(mix(seed ^ 0x0BA5'E11AULL));  // hand points and directions on the base link (link1)
  for (std::size_t k = 0; k < 9; ++k) {
    const Plan& ref = out[k];
    Plan p;
    p.s = ref.s;
    p.s.name = "control_" + std::string("0") + std::to_string(k + 1);
    p.s.task = p.s.name;
    p.s.kind = "control_contact";
    p.s.reference = p.s.name + "_ref";
    p.s.seed = mix(seed + 200 + k);
    p.group = "control_contact";
    // Dwell at two interior waypoints (about 1/3 and 2/3 along the motion).
    std::vector<Waypoint> w = ref.s.trajectory;
    const std::size_t n = w.size();
    const std::size_t i1 = std::max<std::size_t>(1, n / 3), i2 = std::max(i1 + 1, (2 * n) / 3);
    for (std::size_t i : {i2, i1}) {  // the later one first: indices stay valid
      if (i + 1 >= n) continue;
      const double dwell = std::round(rng.uniform(1.3, 2.4) * 100) / 100;
      // The arm does not stand still while it waits: it creeps forward and down (joint 2,
      // 0.04-0.09 rad, 1-4 cm/s at the tool), as a slow approach the operator takes over.
      Waypoint d = w[i];
      d.t_s += dwell;
      d.q_rad[1] += std::round(rc.uniform(0.04, 0.09) * 1000) / 1000;
      for (std::size_t m = i + 1; m < w.size(); ++m) w[m].t_s += dwell;
      w.insert(w.begin() + static_cast<std::ptrdiff_t>(i) + 1, d);
    }
    p.s.trajectory = w;
    p.s.duration_s = std::ceil((w.back().t_s + 0.6) * 10.0) / 10.0;
    // Time windows: the pauses (a repeated waypoint is an exact pause) and the motion between.
    std::vector<std::pair<Interval, bool>> windows;  // window, is a pause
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
    // Two pauses and the first motion windows, 4 in all, in time order.
    std::size_t n_pause = 0, n_motion = 0;
    for (const auto& [win, is_pause] : windows) n_pause += is_pause ? 1 : 0;
    const std::size_t motion_quota = 4 - std::min<std::size_t>(2, n_pause);
    const Trajectory traj(w);
    // World position of a body's interaction point (approximately: the body origin, the gripper
    // centre or the middle of the tool) at time t.
    auto bodyPoint = [&](const std::string& body, double t) {
      const ArmPoints a = forward(traj.at(t).q, kStylusLen);
      if (body == "gripper") return a.gripper;
      if (body == "tool") return a.tool_mid;
      return a.link[static_cast<std::size_t>(body[4] - '1')];
    };
    int j = 0;
    for (const auto& [win, is_pause] : windows) {
      if (!is_pause && n_motion >= motion_quota) continue;
      if (!is_pause) ++n_motion;
      const InteractionType t = types[(k + static_cast<std::size_t>(j++)) % types.size()];
      const double len = win.second - win.first;
      const std::string body =
          is_pause ? std::string(grab_bodies[grab_counter++ % grab_bodies.size()])
                   : std::string(kInteractionBodies[body_counter++ % kInteractionBodies.size()]);
      const double start = is_pause ? win.first + rng.uniform(0.05, 0.25) : win.first + rng.uniform(0.0, 0.25 * len);
      const double max_len = win.second - (is_pause ? 0.05 : 0.0) - start;
      Interaction i = randomInteraction(rng, t, body, std::round(start * 100) / 100, max_len);
      i.duration_s = std::round(std::min(i.duration_s, max_len) * 100) / 100;
      if (body == "link1") {
        // A hand on the base link acts through joint 1 only, and only with the tangential part
        // of its force: a force through the axis is borne by the base. A person who turns the
        // robot there pushes tangentially on the link's surface (capsule radius 0.07 m, 0.10-0.22 m
        // up), either way round. Point and direction are set for the joint-1 angle at the
        // force's peak; the link turns little during a hand contact. Own generator: every other
        // draw of the plan is unchanged.
        const double phi = rl.uniform(-kPi, kPi), up = std::round(rl.uniform(0.10, 0.22) * 1000) / 1000;
        const double turn = rl.uniform(0.0, 1.0) < 0.5 ? -1.0 : 1.0;
        const double q1 = traj.at(i.start_s + i.rise_s).q[0];
        i.point_m = {std::round(0.07 * std::cos(phi) * 10000) / 10000, std::round(0.07 * std::sin(phi) * 10000) / 10000,
                     up};
        const double psi = phi + q1 + turn * kPi / 2;  // world azimuth of the tangential force
        i.direction = {std::cos(psi), std::sin(psi), 0.0};
      }
      if (!is_pause && body != "link1") {
        // A hand that holds the moving arm back: the force against the point's velocity
        // shortly after onset (when the point moves faster than 0.1 m/s there).
        const double tv = i.start_s + std::min(0.2, 0.5 * i.duration_s);
        const Vec3 d = add(bodyPoint(body, tv + 0.01), scale(bodyPoint(body, tv), -1.0));
        const double v = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / 0.01;
        if (v > 0.1) {
          const double sgn = i.type == InteractionType::kPull ? 1.0 : -1.0;
          i.direction = scale(d, sgn / (v * 0.01));
        }
      }
      if (is_pause) {
        // At the creeping tool, gripper or forearm the hand holds the arm up against its
        // approach or lifts it (an upward force tilted up to 40 deg, 10-40 N: the load a table
        // press puts on the wrist and joints 2 and 4); every fourth presses the tool down.
        const bool down = grab_counter % 4 == 0;
        const double tilt = rc.uniform(0.0, 0.7), az = rc.uniform(-kPi, kPi);
        Vec3 f{std::sin(tilt) * std::cos(az), std::sin(tilt) * std::sin(az), std::cos(tilt) * (down ? -1.0 : 1.0)};
        i.direction = i.type == InteractionType::kPull ? scale(f, -1.0) : f;
        i.peak_n = rc.uniform(10.0, 40.0);
        // A quick grip builds up its force in 0.1-0.3 s; a hand that holds the approaching arm
        // back in 0.3-0.6 s (slower than the arm creeps: the tool is stopped, not lifted).
        const bool hold = grab_counter % 2 == 1;
        if (i.type != InteractionType::kTap)
          i.rise_s = std::min(hold ? rc.uniform(0.3, 0.6) : rc.uniform(0.1, 0.3), i.duration_s / 2);
      }
      i.rise_s = std::min(std::round(i.rise_s * 1000) / 1000, i.duration_s / 2);
      p.s.interactions.push_back(i);
      p.contacts.emplace_back(i.start_s, i.start_s + i.duration_s);
    }
    p.s.description = "Hand interactions (pushes, pulls, taps, guiding) during " + ref.s.name +
                      " with two waypoint pauses, two of them while the arm waits.";
    controls.push_back(p);
  }
  for (const Plan& p : controls) {
    out.push_back(p);
    out.push_back(referenceOf(p, mix(p.s.seed + 1)));
  }
  paperCollisions(rng, seed, out);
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
    p.s.kind = "mixed";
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

// ---------------------------------------------------------------------------------------------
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

Scenario paintingBase(const std::string& name, const std::string& kind, std::uint64_t seed) {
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

void paintingSet(std::uint64_t seed, std::vector<Plan>& out) {
  Rng rng(mix(seed ^ 0x5A17));
  // The taught strokes, 6 mm into the table: the reference and every trial run them.
  const PaintingPath taught = paintingPath(0.006);
  {
    // The task's reference (DBM, thesis §2.2): the taught strokes, no human.
    Plan r;
    r.s = paintingBase("painting_reference", "task_contact", mix(seed + 1));
    finish(r.s, taught.path);
    r.contacts = {taught.stroke1, taught.stroke2};
    r.s.description = "The painting task without human interaction: the reference of every trial.";
    r.group = "reference";
    r.ref_of = "painting";
    out.push_back(r);
    // The same strokes in free air (table lowered): free-air data for the threshold detector.
    Plan f = r;
    f.s.name = "painting_free_air";
    f.s.kind = "free_air";
    f.s.seed = mix(seed + 2);
    f.s.model_seed = mix(seed + 1);  // the same session's robot model
    f.s.table.center_m[2] = -0.08;
    f.contacts.clear();
    f.s.description = "The painting task in free air (table lowered).";
    f.group = "free_air";
    f.ref_of.clear();
    out.push_back(f);
  }
  for (int k = 0; k < 60; ++k) {
    const int type = k / 20;  // 0 task, 1 control, 2 collision
    const int trial = k % 20;
    const char* kinds[] = {"task_contact", "control_contact", "collision"};
    const char* prefixes[] = {"paint_task_", "paint_control_", "paint_collision_"};
    const std::string name = prefixes[type] + std::string(trial < 9 ? "0" : "") + std::to_string(trial + 1);
    Plan p;
    p.s = paintingBase(name, kinds[type], mix(seed + 1000 + static_cast<std::uint64_t>(k)));
    p.s.model_seed = mix(seed + 1);  // one session: the reference's robot model
    p.s.reference = "painting_reference";
    p.group = kinds[type];
    // Every trial replays the taught strokes of the reference; the table is bolted where it was,
    // as for the paper set's task references.
    p.s.table.center_m[2] += rng.uniform(-kTableRepeatM, kTableRepeatM);
    finish(p.s, taught.path);
    p.contacts = {taught.stroke1, taught.stroke2};
    if (type == 1) {
      Interaction i;
      const int variant = trial % 4;
      i.peak_n = rng.uniform(10.0, 30.0);
      if (variant == 0) {  // pulling the roller down during a stroke
        i.type = InteractionType::kPull;
        i.body = "tool";
        i.point_m = {0, 0, kRollerLen - 0.03};
        i.direction = {0, 0, 1};
        const Interval& c = trial % 8 == 0 ? taught.stroke1 : taught.stroke2;
        i.start_s = c.first + 0.8;
        i.duration_s = c.second - c.first - 1.5;
      } else {  // lifting at the gripper or the arm, or pushing, during the free-air move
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
    } else if (type == 2) {
      DummySpec& d = p.s.dummy;
      d.enabled = true;
      if (trial % 2 == 0) {
        // During a stroke: the dummy's arm hangs onto the stroke path, its lowest point 5 mm
        // above the table; the roller runs into it.
        const double off = rng.uniform(-0.02, 0.02);  // across the stroke
        const double x = rng.uniform(0.56, 0.60);
        const double y = x * std::tan(strokeAzimuth(trial % 4 == 0 ? 1.0 : -1.0)) + off;
        d.yaw_rad = wrapAngle(std::atan2(y, x) + kPi / 2);  // head away from the robot
        d.pos_m = {x, y, 0.005 + 0.05 + 0.30};
        d.mount = trial % 3 == 0 ? DummyMount::kSpring : DummyMount::kFixed;
        tissueOf(rng, 2, d);
        p.s.description = "Painting with a collision: the dummy's arm hangs onto a stroke path.";
      } else {
        // In free air: a dummy part beside the outermost point of the move between the strokes,
        // 2-4 cm deeper than touching the gripper.
        const Trajectory traj(p.s.trajectory);
        const ArmPoints a = forward(traj.at(taught.via_t).q, kRollerLen);
        const bool head = trial % 4 == 1;
        const double rho = head ? 0.1 : 0.08;
        const double pen = rng.uniform(0.02, 0.04);
        const double phi = std::atan2(a.gripper[1], a.gripper[0]);
        const Vec3 radial{std::cos(phi), std::sin(phi), 0.0};
        const Vec3 c = add(a.gripper, scale(radial, rho + 0.045 - pen));
        const double yaw = wrapAngle(head ? phi - kPi / 2 : phi + kPi / 2);
        d.yaw_rad = yaw;
        d.mount = trial % 3 == 0 ? DummyMount::kSpring : DummyMount::kFixed;
        tissueOf(rng, head ? 0 : 1, d);
        d.pos_m = head ? Vec3{c[0] - 0.19 * std::sin(yaw), c[1] + 0.19 * std::cos(yaw), c[2] - 0.24} : c;
        p.contacts.emplace_back(taught.via_t - 0.5, taught.via_t + 0.5);
        p.s.description = std::string("Painting with a collision in free air: the gripper runs into the dummy's ") +
                          (head ? "head" : "shoulder") + " between the strokes.";
      }
    } else {
      p.s.description = "Painting: two roller strokes on the table (pure task contact).";
    }
    out.push_back(p);
  }
}

std::vector<Plan> plan(DatasetKind kind, const DatasetOptions& options) {
  if (!(options.duration_scale > 0.0) || !(options.duration_scale <= 1.0)) {
    throw InvalidArgument("dataset: duration_scale must be in (0, 1], got " + std::to_string(options.duration_scale));
  }
  std::vector<Plan> all;
  if (kind == DatasetKind::kPaper) {
    paperSet(options.seed, all);
  } else {
    paintingSet(options.seed, all);
  }
  // One robot per session: a recording and its reference share the estimator's model errors (the
  // robot's identification), which stay those its own seed draws; a reference takes them from
  // the first recording that names it (painting: every trial shares the reference's).
  std::map<std::string, std::uint64_t> model_of;
  for (Plan& p : all) {
    if (p.s.reference.empty()) continue;
    if (p.s.model_seed == 0) p.s.model_seed = p.s.seed;
    model_of.emplace(p.s.reference, p.s.model_seed);
  }
  for (Plan& p : all)
    if (const auto it = model_of.find(p.s.name); it != model_of.end()) p.s.model_seed = it->second;
  // Truncate (tests): shorter recordings, interactions cut to fit.
  if (options.duration_scale < 1.0) {
    for (Plan& p : all) {
      Scenario& s = p.s;
      s.duration_s = std::max(0.1, std::round(s.duration_s * options.duration_scale * 100) / 100);
      std::vector<Interaction> kept;
      for (Interaction i : s.interactions) {
        if (i.start_s >= s.duration_s) continue;
        if (i.start_s + i.duration_s > s.duration_s) {
          if (i.type == InteractionType::kTap) continue;
          i.duration_s = s.duration_s - i.start_s;
          i.rise_s = std::min(i.rise_s, i.duration_s / 2);
        }
        kept.push_back(i);
      }
      s.interactions = kept;
    }
  }
  // Limit: the first `limit` recordings of each group, plus the references they need.
  if (options.limit > 0) {
    std::map<std::string, std::size_t> taken;
    std::set<std::string> keep;
    for (const Plan& p : all) {
      if (!p.ref_of.empty()) continue;
      if (taken[p.group]++ < options.limit) {
        keep.insert(p.s.name);
        if (!p.s.reference.empty()) keep.insert(p.s.reference);
      }
    }
    std::vector<Plan> kept;
    for (const Plan& p : all)
      if (keep.count(p.s.name) != 0) kept.push_back(p);
    all = kept;
  }
  for (const Plan& p : all) validateScenario(p.s, "dataset " + datasetName(kind) + " " + p.s.name);
  return all;
}

// Splits by recording; a generated reference follows its recording.
std::vector<DatasetRecording> toRecordings(const std::vector<Plan>& plans) {
  std::map<std::string, std::size_t> seen;
  std::map<std::string, std::string> split_of;
  std::set<std::string> references;
  for (const Plan& p : plans)
    if (!p.s.reference.empty()) references.insert(p.s.reference);
  std::vector<DatasetRecording> out;
  for (const Plan& p : plans) {
    DatasetRecording r;
    r.scenario = p.s;
    r.group = p.group;
    r.contacts = countEpisodes(p.contacts, p.s.duration_s);
    if (references.count(p.s.name) != 0) r.role = "reference";
    if (p.ref_of.empty()) {
      // Counting per kind (continuing across its groups, e.g. press, slide, push) with the
      // pattern TSTS STST TSTS ...: every kind is split half/half (every block of 4 is 2/2), and
      // variants that cycle with period 2 or 4 (painting trials) land on both sides.
      const std::size_t n = seen[p.s.kind]++;
      r.split = (n + n / 4) % 2 == 0 ? "train" : "test";
      split_of[p.s.name] = r.split;
    } else {
      r.split = split_of.count(p.ref_of) != 0 ? split_of[p.ref_of] : "train";
    }
    out.push_back(std::move(r));
  }
  return out;
}


void writeTextAtomic(const std::filesystem::path& path, const std::string& text) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw Error("dataset: cannot write " + tmp.string());
    f << text;
    f.flush();
    if (!f) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw Error("dataset: write failed for " + tmp.string());
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw Error("dataset: cannot rename " + tmp.string() + " to " + path.string());
  }
}

}  // namespace

std::string datasetName(DatasetKind kind) {
  return kind == DatasetKind::kPaper ? "paper" : "painting";
}

std::vector<DatasetRecording> datasetPlan(DatasetKind kind, const DatasetOptions& options) {
  return toRecordings(plan(kind, options));
}

std::vector<Scenario> datasetScenarios(DatasetKind kind, const DatasetOptions& options) {
  std::vector<Scenario> out;
  for (DatasetRecording& r : datasetPlan(kind, options)) out.push_back(std::move(r.scenario));
  return out;
}

DatasetManifest buildDataset(DatasetKind kind, const std::filesystem::path& out, const DatasetOptions& options,
                             std::ostream& progress) {
  const std::vector<DatasetRecording> recs = datasetPlan(kind, options);
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) throw Error("dataset: cannot create " + out.string() + ": " + ec.message());
  unsigned threads = options.threads != 0 ? options.threads : std::max(1U, std::thread::hardware_concurrency());
  threads = std::min<unsigned>(threads, static_cast<unsigned>(std::max<std::size_t>(1, recs.size())));

  std::mutex progress_mutex;
  std::atomic<std::size_t> next{0}, done{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::vector<int> recorded(recs.size(), 0);
  auto worker = [&] {
    while (!failed.load()) {
      const std::size_t i = next.fetch_add(1);
      if (i >= recs.size()) return;
      try {
        const auto t0 = std::chrono::steady_clock::now();
        const Scenario& s = recs[i].scenario;
        Recording rec = runScenario(s);
        if (!recs[i].role.empty()) rec.setMeta("role", recs[i].role);
        io::writeRecordingFile(rec, out / (s.name + ".csv"));
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        recorded[i] = std::stoi(rec.meta("contacts").value_or("0"));
        const std::lock_guard<std::mutex> lock(progress_mutex);
        char buf[64];
        std::snprintf(buf, sizeof(buf), "%.2f", wall);
        progress << ++done << '/' << recs.size() << ' ' << s.name << ": " << recorded[i] << " events (intended "
                 << recs[i].contacts << "), " << buf << " s\n";
      } catch (...) {
        const std::lock_guard<std::mutex> lock(progress_mutex);
        if (!failed.exchange(true)) error = std::current_exception();
        return;
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  if (error) {
    try {
      std::rethrow_exception(error);
    } catch (const Error&) {
      throw;
    } catch (const std::exception& e) {
      throw Error(std::string("dataset: ") + e.what());
    }
  }

  DatasetManifest manifest;
  manifest.name = datasetName(kind);
  nlohmann::ordered_json j;
  j["name"] = manifest.name;
  j["seed"] = options.seed;
  j["duration_scale"] = options.duration_scale;
  j["limit"] = options.limit;
  nlohmann::ordered_json counts = nlohmann::ordered_json::object();
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  std::size_t matching = 0;
  for (std::size_t i = 0; i < recs.size(); ++i) {
    const DatasetRecording& r = recs[i];
    DatasetEntry e{r.scenario.name + ".csv", r.scenario.kind, r.scenario.task, r.split,
                   r.scenario.reference,     r.contacts,      r.scenario.seed, r.role};
    manifest.recordings.push_back(e);
    // References with task contacts are counted apart: they are not contact recordings of their own.
    nlohmann::ordered_json& c = counts[r.role == "reference" && e.kind != "free_air" ? "task_reference" : e.kind];
    if (c.is_null()) c = {{"recordings", 0}, {"contacts", 0}, {"train", 0}, {"test", 0}};
    c["recordings"] = c["recordings"].get<std::size_t>() + 1;
    c["contacts"] = c["contacts"].get<std::size_t>() + e.contacts;
    c[e.split] = c[e.split].get<std::size_t>() + 1;
    if (static_cast<std::size_t>(recorded[i]) == r.contacts) ++matching;
    list.push_back({{"file", e.file},
                    {"kind", e.kind},
                    {"task", e.task},
                    {"group", r.group},
                    {"split", e.split},
                    {"reference", e.reference},
                    {"role", e.role},
                    {"contacts", e.contacts},
                    {"recorded_events", recorded[i]},
                    {"seed", e.seed},
                    {"duration_s", r.scenario.duration_s},
                    {"description", r.scenario.description}});
  }
  j["counts"] = counts;
  j["recordings_total"] = recs.size();
  j["recorded_events_match"] = matching;
  j["recordings"] = list;
  writeTextAtomic(out / "manifest.json", j.dump(2) + "\n");
  return manifest;
}

}  // namespace cep::sim
