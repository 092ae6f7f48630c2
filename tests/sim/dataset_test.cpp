#include "cep/sim/dataset.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <string>

#include "cep/core/error.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/sim/trajectory.hpp"
#include "cep/sim/twin.hpp"
#include "cep/io/recording_file.hpp"

namespace cep::sim {
namespace {

namespace fs = std::filesystem;

struct KindCount {
  std::size_t recordings = 0;
  std::size_t contacts = 0;
  std::size_t train = 0;
  std::size_t test = 0;
};

std::map<std::string, KindCount> countByKind(const std::vector<DatasetRecording>& plan) {
  std::map<std::string, KindCount> c;
  for (const DatasetRecording& r : plan) {
    // A reference with the task's contacts is the task's nominal run, not a contact recording.
    const bool task_reference = r.scenario.role == kReferenceRole && r.scenario.kind != RecordingKind::kFreeAir;
    KindCount& k = c[task_reference ? "task_reference" : std::string(toString(r.scenario.kind))];
    ++k.recordings;
    k.contacts += r.contacts;
    (r.split == Split::kTrain ? k.train : k.test) += 1;
  }
  return c;
}

std::string readFile(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("cep_dataset_test_" + name);
  fs::remove_all(d);
  return d;
}

TEST(DatasetPlan, PaperHasTheThesisCounts) {
  const std::vector<DatasetRecording> plan = datasetPlan(DatasetKind::kPaper, {});
  const auto c = countByKind(plan);
  EXPECT_GE(c.at("collision").recordings, 12U);
  EXPECT_GE(c.at("collision").contacts, 35U);
  EXPECT_GE(c.at("control_contact").recordings, 9U);
  EXPECT_GE(c.at("control_contact").contacts, 33U);
  EXPECT_GE(c.at("task_contact").recordings, 8U);
  EXPECT_GE(c.at("task_contact").contacts, 22U);
  EXPECT_GE(c.at("mixed").recordings, 2U);
  // 14 distinct free-air motions (the base motions, not the generated references).
  std::set<std::string> tasks;
  std::set<std::vector<double>> paths;
  for (const DatasetRecording& r : plan) {
    if (r.group != "free_air") continue;
    tasks.insert(r.scenario.task);
    std::vector<double> flat;
    for (const Waypoint& w : r.scenario.trajectory) {
      flat.push_back(w.t_s);
      flat.insert(flat.end(), w.q_rad.begin(), w.q_rad.end());
    }
    paths.insert(flat);
    EXPECT_EQ(r.contacts, 0U);
    EXPECT_TRUE(r.scenario.interactions.empty());
    EXPECT_FALSE(r.scenario.dummy.enabled);
  }
  EXPECT_EQ(tasks.size(), 14U);
  EXPECT_EQ(paths.size(), 14U);
}

TEST(DatasetPlan, PaperMotionsMoveEveryJoint) {
  // Every joint turns by at least 0.2 rad in some free-air motion.
  Joints range{};
  for (const DatasetRecording& r : datasetPlan(DatasetKind::kPaper, {})) {
    if (r.group != "free_air") continue;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      double lo = 1e9, hi = -1e9;
      for (const Waypoint& w : r.scenario.trajectory) {
        lo = std::min(lo, w.q_rad[j]);
        hi = std::max(hi, w.q_rad[j]);
      }
      range[j] = std::max(range[j], hi - lo);
    }
  }
  for (std::size_t j = 0; j < kJointCount; ++j) EXPECT_GE(range[j], 0.2) << "joint " << j + 1;
}

TEST(DatasetPlan, PaintingHasTwentyTrialsPerContactTypeAndOneReference) {
  const std::vector<DatasetRecording> plan = datasetPlan(DatasetKind::kPainting, {});
  const auto c = countByKind(plan);
  EXPECT_EQ(c.at("task_contact").recordings, 20U);
  EXPECT_EQ(c.at("control_contact").recordings, 20U);
  EXPECT_EQ(c.at("collision").recordings, 20U);
  EXPECT_EQ(c.at("free_air").recordings, 1U);
  EXPECT_EQ(c.at("task_reference").recordings, 1U);
  for (const DatasetRecording& r : plan) {
    EXPECT_EQ(r.scenario.task, "painting");
    EXPECT_EQ(r.scenario.robot_params.tool.kind, ToolKind::kRoller);
    if (r.scenario.kind != RecordingKind::kFreeAir && r.scenario.role.empty()) {
      EXPECT_EQ(r.scenario.reference, "painting_reference");
      EXPECT_GE(r.contacts, 2U) << r.scenario.name;  // two strokes at least
    }
  }
}

TEST(DatasetPlan, EveryScenarioValidatesAndIsShort) {
  for (DatasetKind kind : {DatasetKind::kPaper, DatasetKind::kPainting}) {
    std::set<std::string> names;
    for (const Scenario& s : datasetScenarios(kind, {})) {
      EXPECT_NO_THROW(validateScenario(s, s.name));
      EXPECT_TRUE(names.insert(s.name).second) << "duplicate " << s.name;
      EXPECT_GE(s.duration_s, 6.0) << s.name;
      EXPECT_LE(s.duration_s, 20.0) << s.name;
      EXPECT_GE(s.duration_s, s.trajectory.back().t_s) << s.name;
      for (const Interaction& i : s.interactions) {
        EXPECT_GE(i.peak_n, 5.0);
        EXPECT_LE(i.peak_n, 40.0);
        if (i.type == InteractionType::kTap) {
          EXPECT_GE(i.duration_s, 0.05);
          EXPECT_LE(i.duration_s, 0.2);
        } else {
          EXPECT_GE(i.duration_s, 0.3 - 1e-9) << s.name;
          EXPECT_LE(i.duration_s, 3.0 + 1e-9) << s.name;
          EXPECT_LE(i.rise_s, 0.6 + 1e-9) << s.name;
        }
      }
    }
  }
}

// Control contacts and collisions are compared with a free-air run of the same trajectory; a task
// with contacts of its own with a run of the task without human interaction (thesis §2.2), its
// table and boxes set up again. Either is another run of the same robot: another seed, the same
// model errors (model_seed).
TEST(DatasetPlan, EveryContactRecordingHasAReferenceOfTheSameTrajectoryAndRobot) {
  for (DatasetKind kind : {DatasetKind::kPaper, DatasetKind::kPainting}) {
    const std::vector<DatasetRecording> plan = datasetPlan(kind, {});
    std::map<std::string, const DatasetRecording*> by_name;
    for (const DatasetRecording& r : plan) by_name[r.scenario.name] = &r;
    std::size_t task_references = 0;
    for (const DatasetRecording& r : plan) {
      if (r.scenario.kind == RecordingKind::kFreeAir || !r.scenario.role.empty()) {
        EXPECT_TRUE(r.scenario.interactions.empty()) << r.scenario.name;
        EXPECT_FALSE(r.scenario.dummy.enabled) << r.scenario.name;
        EXPECT_TRUE(r.scenario.reference.empty()) << r.scenario.name;
        if (r.scenario.kind == RecordingKind::kFreeAir) {
          EXPECT_TRUE(r.scenario.boxes.empty()) << r.scenario.name;
        }
        continue;
      }
      ASSERT_TRUE(by_name.count(r.scenario.reference) != 0) << r.scenario.name << " -> " << r.scenario.reference;
      const DatasetRecording& ref_rec = *by_name[r.scenario.reference];
      const Scenario& ref = ref_rec.scenario;
      EXPECT_EQ(ref_rec.scenario.role, kReferenceRole);
      EXPECT_NE(ref.seed, r.scenario.seed);
      EXPECT_NE(r.scenario.model_seed, 0U) << r.scenario.name;
      EXPECT_EQ(ref.model_seed, r.scenario.model_seed) << r.scenario.name;
      // Every painting trial paints (its strokes are task contacts), so its reference is the task's.
      const bool task =
          kind == DatasetKind::kPainting || r.scenario.kind == RecordingKind::kTaskContact || r.scenario.kind == RecordingKind::kMixed;
      if (!task) {
        EXPECT_EQ(ref.kind, RecordingKind::kFreeAir) << r.scenario.name;
        EXPECT_LT(ref.table.center_m[2], -0.05) << r.scenario.name;  // lowered out of reach
      } else {
        ++task_references;
        EXPECT_EQ(ref.kind, RecordingKind::kTaskContact) << r.scenario.name;
        EXPECT_GE(ref_rec.contacts, 2U) << r.scenario.name;
        EXPECT_NEAR(ref.table.center_m[2], r.scenario.table.center_m[2], 0.0002 + 1e-12) << r.scenario.name;
        EXPECT_NEAR(ref.table.friction, r.scenario.table.friction, 0.05 * r.scenario.table.friction + 1e-12);
        ASSERT_EQ(ref.boxes.size(), r.scenario.boxes.size()) << r.scenario.name;
        for (std::size_t b = 0; b < ref.boxes.size(); ++b) {
          EXPECT_NEAR(ref.boxes[b].pos_m[0], r.scenario.boxes[b].pos_m[0], 0.003 + 1e-12);
          EXPECT_NEAR(ref.boxes[b].pos_m[1], r.scenario.boxes[b].pos_m[1], 0.003 + 1e-12);
          EXPECT_EQ(ref.boxes[b].pos_m[2], r.scenario.boxes[b].pos_m[2]);
          EXPECT_EQ(ref.boxes[b].mass_kg, r.scenario.boxes[b].mass_kg);
        }
      }
      if (kind == DatasetKind::kPaper) {
        EXPECT_EQ(ref.trajectory, r.scenario.trajectory) << r.scenario.name;
      } else {
        // Painting trials differ from the reference only in the press depth (4-8 mm).
        ASSERT_EQ(ref.trajectory.size(), r.scenario.trajectory.size());
        for (std::size_t w = 0; w < ref.trajectory.size(); ++w) {
          EXPECT_EQ(ref.trajectory[w].t_s, r.scenario.trajectory[w].t_s);
          for (std::size_t j = 0; j < kJointCount; ++j)
            EXPECT_NEAR(ref.trajectory[w].q_rad[j], r.scenario.trajectory[w].q_rad[j], 0.02);
        }
      }
    }
    EXPECT_GE(task_references, kind == DatasetKind::kPaper ? 10U : 20U);
  }
}

// Task tools are tilted up to 0.25 rad from the vertical (joint 6 off the straight-down pose
// pi - q2 - q4), towards or away from the base, both ways across the set, the elbow within
// 2.0 rad; and the elbow is swung out of the vertical plane through the base by up to 0.6 rad
// (joint 3) as a person teaching a 7-DoF arm leaves it, so that a press straight down loads
// joints 1 and 3 too. Checked with MuJoCo's own kinematics, not the planner's: at every task
// waypoint the tool points down and its axis leans only within the vertical plane through the
// base axis and the tool tip.
TEST(DatasetPlan, TaskToolsAreTiltedInTheirPlaneAndTheElbowSwungBothWays) {
  double lowest_tilt = 0.0, highest_tilt = 0.0, lowest_swing = 0.0, highest_swing = 0.0;
  std::size_t checked = 0;
  for (const DatasetRecording& r : datasetPlan(DatasetKind::kPaper, {})) {
    if (r.group.rfind("task_contact/", 0) != 0 || r.scenario.role == kReferenceRole) continue;
    for (const Waypoint& w : r.scenario.trajectory) {
      if (w.q_rad == kHomeQ) continue;
      EXPECT_LE(w.q_rad[3], 2.0 + 1e-9) << r.scenario.name << " t = " << w.t_s;
      EXPECT_LE(std::abs(w.q_rad[2]), 0.6) << r.scenario.name << " t = " << w.t_s;
      lowest_swing = std::min(lowest_swing, w.q_rad[2]);
      highest_swing = std::max(highest_swing, w.q_rad[2]);
      Scenario at = r.scenario;  // the arm standing at this waypoint
      at.trajectory = {Waypoint{0.0, w.q_rad}, Waypoint{1.0, w.q_rad}};
      at.interactions.clear();
      at.boxes.clear();
      at.duration_s = 1.0;
      Twin twin(at);
      const Vec3 tip = twin.toolTipPosition();
      const auto o = twin.readFrame().o;  // (w, x, y, z); the tool points along the flange's z
      const Vec3 axis{2 * (o[1] * o[3] + o[0] * o[2]), 2 * (o[2] * o[3] - o[0] * o[1]),
                      1 - 2 * (o[1] * o[1] + o[2] * o[2])};
      ASSERT_LT(axis[2], -0.95) << r.scenario.name << " t = " << w.t_s << ": the tool does not point down";
      // Horizontal lean of the tool against the tip's azimuth: along it, never across.
      const double radial = (axis[0] * tip[0] + axis[1] * tip[1]) / std::hypot(tip[0], tip[1]);
      const double across = (axis[1] * tip[0] - axis[0] * tip[1]) / std::hypot(tip[0], tip[1]);
      EXPECT_NEAR(across, 0.0, 1e-3) << r.scenario.name << " t = " << w.t_s;
      const double tilt = std::asin(std::clamp(-radial, -1.0, 1.0));  // positive: leaning back
      EXPECT_LE(std::abs(tilt), 0.25 + 1e-3) << r.scenario.name << " t = " << w.t_s;
      lowest_tilt = std::min(lowest_tilt, tilt);
      highest_tilt = std::max(highest_tilt, tilt);
      ++checked;
    }
  }
  EXPECT_GT(checked, 100U);
  EXPECT_LT(lowest_tilt, -0.1);
  EXPECT_GT(highest_tilt, 0.1);
  EXPECT_LT(lowest_swing, -0.3);
  EXPECT_GT(highest_swing, 0.3);
}

// A hand on link1 (the base link) is on its surface and pushes tangentially at the force's
// peak, so joint 1 feels it; a force through the axis would load no joint.
TEST(DatasetPlan, BaseLinkHandsPushTangentiallyOnTheSurface) {
  std::size_t seen = 0;
  for (std::uint64_t seed : {2026ULL, 7ULL, 11ULL}) {
    DatasetOptions o;
    o.seed = seed;
    for (const DatasetRecording& r : datasetPlan(DatasetKind::kPaper, o)) {
      const Trajectory traj(r.scenario.trajectory);
      for (const Interaction& i : r.scenario.interactions) {
        if (i.body != "link1") continue;
        ++seen;
        EXPECT_NEAR(std::hypot(i.point_m[0], i.point_m[1]), 0.07, 1e-3) << r.scenario.name;
        EXPECT_GE(i.point_m[2], 0.10);
        EXPECT_LE(i.point_m[2], 0.22);
        EXPECT_EQ(i.direction[2], 0.0);
        const double q1 = traj.at(i.start_s + i.rise_s).q[0];
        const double rx = std::cos(q1) * i.point_m[0] - std::sin(q1) * i.point_m[1];
        const double ry = std::sin(q1) * i.point_m[0] + std::cos(q1) * i.point_m[1];
        const double torque = rx * i.direction[1] - ry * i.direction[0];  // z of r x unit force
        EXPECT_NEAR(std::abs(torque), 0.07, 2e-3) << r.scenario.name << ": not tangential";
      }
    }
  }
  EXPECT_GE(seen, 3U);
}

// Runs the recordings of plan group `group` (not their references) of the paper sets of `seeds`
// through the twin: f(seed, planned recording, recorded run).
template <class F>
void runGroup(const std::string& group, std::initializer_list<std::uint64_t> seeds, F f) {
  for (std::uint64_t seed : seeds) {
    DatasetOptions o;
    o.seed = seed;
    for (const DatasetRecording& r : datasetPlan(DatasetKind::kPaper, o)) {
      if (r.group == group && r.scenario.role != kReferenceRole) f(seed, r, runScenario(r.scenario));
    }
  }
}

// Box pushes, run in the twin: each touches only its box (three events of a light push, no
// landing on a box that an earlier push moved), and side boxes are pushed sideways too, which
// loads the vertical base joint as a hand's push does. Seed 3's push_01 lands diagonally next
// to its box: the tool must clear the box's edge there (no fourth, heavy event).
TEST(DatasetRun, BoxPushesTouchOnlyTheirBoxAndGoSidewaysToo) {
  std::size_t sideways = 0, events = 0;
  runGroup("task_contact/push", {3, 19}, [&](std::uint64_t seed, const DatasetRecording& r, const Recording& rec) {
    std::set<int> ids(rec.events.begin(), rec.events.end());
    ids.erase(0);
    EXPECT_EQ(ids.size(), r.contacts) << r.scenario.name << " seed " << seed;
    for (int id : ids) {
      ++events;
      double peak = 0.0;
      std::size_t first = rec.frames.size(), last = 0;
      for (std::size_t i = 0; i < rec.frames.size(); ++i) {
        if (rec.events[i] != id) continue;
        peak = std::max(peak, rec.contact_force[i]);
        first = std::min(first, i);
        last = i;
      }
      EXPECT_LT(peak, 30.0) << r.scenario.name << " seed " << seed << " event " << id;
      // The tool's way during the event against the direction away from the base.
      const auto& a = rec.frames[first].p;
      const auto& b = rec.frames[last].p;
      const double moved = std::atan2(b[1] - a[1], b[0] - a[0]), radial = std::atan2(a[1], a[0]);
      const double off = std::remainder(moved - radial, 2.0 * std::numbers::pi);
      if (std::abs(off) > 0.7) ++sideways;
    }
  });
  EXPECT_EQ(events, 12U);
  EXPECT_GE(sideways, 2U);
}

// A mixed recording's hand joins a task contact that is under way: the event begins as the
// task's, with at least 0.5 s of task_contact before the hand's control_contact, so the verdict
// at onset + 300 ms is about the task (a hand at or before the touch would make the "task"
// event a person's from its start).
TEST(DatasetRun, MixedRecordingsHandJoinsATaskContactUnderWay) {
  std::size_t joined = 0;
  runGroup("mixed", {19, 7}, [&](std::uint64_t seed, const DatasetRecording& r, const Recording& rec) {
    // Per event: time of its first sample, and of its first control_contact sample.
    std::map<int, std::pair<double, double>> first;
    for (std::size_t i = 0; i < rec.frames.size(); ++i) {
      const int id = rec.events[i];
      if (id == 0) continue;
      auto it = first.try_emplace(id, rec.frames[i].t, -1.0).first;
      if (rec.labels[i] == ContactClass::kControlContact && it->second.second < 0.0)
        it->second.second = rec.frames[i].t;
    }
    for (const auto& [id, times] : first) {
      const auto [start, control] = times;
      if (control <= start) continue;  // no hand, or a hand from the start (the free-air push)
      ++joined;
      EXPECT_GE(control - start, 0.5) << r.scenario.name << " seed " << seed << " event " << id;
    }
  });
  EXPECT_EQ(joined, 4U);  // two mixed recordings per seed, one joined contact each
}

// The planned recording called `name`, or null.
const DatasetRecording* byName(const std::vector<DatasetRecording>& plan, const std::string& name) {
  const auto it =
      std::find_if(plan.begin(), plan.end(), [&](const DatasetRecording& r) { return r.scenario.name == name; });
  return it == plan.end() ? nullptr : &*it;
}

// Painting trials replay the reference's taught strokes; only the world differs, as on another
// run: the bolted table's top within ±0.2 mm, the commanded press depth the reference's.
TEST(DatasetPlan, PaintingTrialsReplayTheReferenceStrokesOnTheTableAsItWas) {
  const std::vector<DatasetRecording> plan = datasetPlan(DatasetKind::kPainting, {});
  const DatasetRecording* ref = byName(plan, "painting_reference");
  ASSERT_NE(ref, nullptr);
  double lowest = 0.0, highest = 0.0;
  std::size_t trials = 0;
  for (const DatasetRecording& r : plan) {
    if (r.scenario.reference != "painting_reference") continue;
    ++trials;
    ASSERT_EQ(r.scenario.trajectory.size(), ref->scenario.trajectory.size()) << r.scenario.name;
    for (std::size_t i = 0; i < r.scenario.trajectory.size(); ++i) {
      EXPECT_EQ(r.scenario.trajectory[i].q_rad, ref->scenario.trajectory[i].q_rad) << r.scenario.name << " " << i;
    }
    const double dz = r.scenario.table.center_m[2] - ref->scenario.table.center_m[2];
    EXPECT_LE(std::abs(dz), 0.0002) << r.scenario.name;
    lowest = std::min(lowest, dz);
    highest = std::max(highest, dz);
  }
  EXPECT_EQ(trials, 60U);
  EXPECT_LT(lowest, -0.0001);
  EXPECT_GT(highest, 0.0001);
}

// The paint roller rolls along its strokes: its sleeve turns on a free axle across the stroke,
// so the table's tangential force on it is the bearing's and the rolling resistance, a few % of
// the press force (a roller dragged with sliding friction would see a third of it and more).
TEST(DatasetRun, PaintRollerRollsAlongItsStrokes) {
  const std::vector<DatasetRecording> plan = datasetPlan(DatasetKind::kPainting, {});
  const DatasetRecording* ref = byName(plan, "painting_reference");
  ASSERT_NE(ref, nullptr);
  const Recording rec = runScenario(ref->scenario);
  std::vector<double> ratio;
  for (std::size_t i = 1; i + 1 < rec.frames.size(); ++i) {
    const auto& a = rec.frames[i - 1].p;
    const auto& b = rec.frames[i + 1].p;
    const double speed = std::hypot(b[0] - a[0], b[1] - a[1]) / (rec.frames[i + 1].t - rec.frames[i - 1].t);
    if (rec.contact_force[i] < 20.0 || speed < 0.05) continue;  // pressed and moving along the stroke
    const auto& w = rec.frames[i].w;  // the tool points down: the sensor's z is the press direction
    ratio.push_back(std::hypot(w[0], w[1]) / std::abs(w[2]));
  }
  ASSERT_GT(ratio.size(), 100U);
  std::sort(ratio.begin(), ratio.end());
  EXPECT_LT(ratio[ratio.size() / 2], 0.06);
  EXPECT_LT(ratio[ratio.size() * 9 / 10], 0.1);
}

TEST(DatasetPlan, SplitIsHalfHalfWithEveryMotionTypeOnBothSides) {
  for (DatasetKind kind : {DatasetKind::kPaper, DatasetKind::kPainting}) {
    const std::vector<DatasetRecording> plan = datasetPlan(kind, {});
    std::map<std::string, std::set<std::string>> sides;
    std::map<std::string, int> balance;  // train - test among non-reference recordings, per kind
    for (const DatasetRecording& r : plan) {
      ASSERT_TRUE(r.split == Split::kTrain || r.split == Split::kTest) << toString(r.split);
      if (r.group == "reference") continue;
      sides[r.group].insert(std::string(toString(r.split)));
      balance[std::string(toString(r.scenario.kind))] += r.split == Split::kTrain ? 1 : -1;
    }
    for (const auto& [group, s] : sides) {
      if (group == "free_air" && kind == DatasetKind::kPainting) continue;  // a single reference
      EXPECT_EQ(s.size(), 2U) << "group " << group << " only on one side";
    }
    for (const auto& [k, b] : balance) EXPECT_LE(std::abs(b), 1) << k;
  }
  // Painting: every control variant (trial % 4) and both collision places (trial % 2) on both sides.
  std::map<std::string, std::set<std::string>> variant;
  for (const DatasetRecording& r : datasetPlan(DatasetKind::kPainting, {})) {
    if (r.scenario.kind == RecordingKind::kFreeAir || !r.scenario.role.empty()) continue;
    const int trial = std::stoi(r.scenario.name.substr(r.scenario.name.size() - 2)) - 1;
    const int v = r.scenario.kind == RecordingKind::kControlContact ? trial % 4 : trial % 2;
    variant[std::string(toString(r.scenario.kind)) + std::to_string(v)].insert(std::string(toString(r.split)));
  }
  for (const auto& [v, s] : variant) EXPECT_EQ(s.size(), 2U) << v;
}

TEST(DatasetPlan, IsDeterministicAndSeedDependent) {
  const auto a = datasetScenarios(DatasetKind::kPaper, {});
  const auto b = datasetScenarios(DatasetKind::kPaper, {});
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(toJson(a[i]), toJson(b[i]));
  DatasetOptions other;
  other.seed = 7;
  const auto c = datasetScenarios(DatasetKind::kPaper, other);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < a.size(); ++i) differ += toJson(a[i]) != toJson(c[i]) ? 1 : 0;
  EXPECT_EQ(differ, a.size());  // every recording has its own seed
}

TEST(DatasetPlan, ManySeedsGiveValidPlans) {
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    DatasetOptions o;
    o.seed = seed * 7919;
    EXPECT_NO_THROW(datasetPlan(DatasetKind::kPaper, o)) << "seed " << o.seed;
    EXPECT_NO_THROW(datasetPlan(DatasetKind::kPainting, o)) << "seed " << o.seed;
  }
}

TEST(DatasetPlan, LimitAndDurationScaleShrinkThePlan) {
  DatasetOptions o;
  o.limit = 1;
  o.duration_scale = 0.5;
  const auto full = datasetPlan(DatasetKind::kPaper, {});
  const auto small = datasetPlan(DatasetKind::kPaper, o);
  EXPECT_LT(small.size(), full.size());
  std::set<std::string> names;
  for (const auto& r : small) names.insert(r.scenario.name);
  std::map<std::string, int> groups;
  for (const auto& r : small) {
    if (r.group != "reference") ++groups[r.group];
    if (!r.scenario.reference.empty()) {
      EXPECT_EQ(names.count(r.scenario.reference), 1U);
    }
    for (const Interaction& i : r.scenario.interactions) EXPECT_LE(i.start_s + i.duration_s, r.scenario.duration_s);
  }
  for (const auto& [g, n] : groups) EXPECT_EQ(n, g == "free_air" ? n : 1) << g;
  EXPECT_GE(groups.size(), 7U);  // free air, control, collision, press, slide, push, mixed
  DatasetOptions bad;
  bad.duration_scale = 0.0;
  EXPECT_THROW(datasetPlan(DatasetKind::kPaper, bad), InvalidArgument);
  bad.duration_scale = 1.5;
  EXPECT_THROW(datasetPlan(DatasetKind::kPaper, bad), InvalidArgument);
}

// One full-length recording of every group: the recorded events are the intended contacts,
// the files are readable and the manifest lists exactly them.
TEST(BuildDataset, RecordsTheIntendedContactsAndAConsistentManifest) {
  const fs::path dir = freshDir("paper_limit1");
  DatasetOptions o;
  o.limit = 1;
  o.threads = 2;
  std::ostringstream progress;
  const DatasetManifest m = buildDataset(DatasetKind::kPaper, dir, o, progress);
  EXPECT_EQ(m.name, "paper");
  const auto plan = datasetPlan(DatasetKind::kPaper, o);
  ASSERT_EQ(m.recordings.size(), plan.size());
  std::set<RecordingKind> kinds;
  for (const DatasetEntry& e : m.recordings) {
    const Recording rec = cep::io::readRecordingFile(dir / e.file);
    ASSERT_FALSE(rec.events.empty()) << e.file;
    const int events = *std::max_element(rec.events.begin(), rec.events.end());
    EXPECT_EQ(static_cast<std::size_t>(events), e.contacts) << e.file;
    EXPECT_EQ(rec.meta("kind").value_or(""), toString(e.kind));
    EXPECT_EQ(rec.meta("task").value_or(""), e.task);
    EXPECT_EQ(rec.meta("reference").value_or(""), e.reference);
    EXPECT_EQ(rec.meta("seed").value_or(""), std::to_string(e.seed));
    EXPECT_EQ(rec.meta("role").value_or(""), e.role);
    // Human interactions: every event of a control or collision recording, none of a task's own.
    const std::string interactions = rec.meta("interactions").value_or("?");
    if (e.kind == RecordingKind::kControlContact || e.kind == RecordingKind::kCollision) {
      EXPECT_EQ(interactions, std::to_string(events)) << e.file;
    }
    if (e.kind == RecordingKind::kTaskContact || e.kind == RecordingKind::kFreeAir) {
      EXPECT_EQ(interactions, "0") << e.file;
    }
    if (e.kind == RecordingKind::kMixed) {
      EXPECT_EQ(interactions, "2") << e.file;  // a hand during a task contact, a push in free air
    }
    if (e.kind == RecordingKind::kFreeAir) {
      EXPECT_EQ(events, 0);
    }
    if (e.kind == RecordingKind::kFreeAir && e.file.find("_ref.csv") == std::string::npos) {
      // A free-air motion (not a reference with the table lowered): the tool tip stays above the table.
      EXPECT_EQ(events, 0);
      for (const Frame& f : rec.frames) ASSERT_GT(f.p[2], 0.02) << e.file << " t = " << f.t;
    }
    kinds.insert(e.kind);
  }
  EXPECT_EQ(kinds.size(), 5U);
  // manifest.json lists the same recordings, and nothing else was written but CSVs.
  const nlohmann::json j = nlohmann::json::parse(readFile(dir / "manifest.json"));
  EXPECT_EQ(j["name"], "paper");
  ASSERT_EQ(j["recordings"].size(), m.recordings.size());
  for (std::size_t i = 0; i < m.recordings.size(); ++i) {
    EXPECT_EQ(j["recordings"][i]["file"], m.recordings[i].file);
    EXPECT_EQ(j["recordings"][i]["split"], std::string(toString(m.recordings[i].split)));
    EXPECT_EQ(j["recordings"][i]["contacts"], m.recordings[i].contacts);
  }
  std::size_t files = 0;
  for (const auto& f : fs::directory_iterator(dir)) {
    const std::string ext = f.path().extension().string();
    EXPECT_TRUE(ext == ".csv" || f.path().filename() == "manifest.json") << f.path();
    files += ext == ".csv" ? 1 : 0;
  }
  EXPECT_EQ(files, m.recordings.size());
  // One progress line per recording.
  const std::string p = progress.str();
  EXPECT_EQ(static_cast<std::size_t>(std::count(p.begin(), p.end(), '\n')), m.recordings.size());
  fs::remove_all(dir);
}

TEST(BuildDataset, SameSeedGivesIdenticalBytes) {
  const fs::path a = freshDir("det_a"), b = freshDir("det_b");
  DatasetOptions o;
  o.limit = 1;
  o.duration_scale = 0.25;
  o.threads = 2;
  std::ostringstream sink;
  const DatasetManifest ma = buildDataset(DatasetKind::kPainting, a, o, sink);
  o.threads = 1;  // a different thread count must not matter
  const DatasetManifest mb = buildDataset(DatasetKind::kPainting, b, o, sink);
  ASSERT_EQ(ma.recordings.size(), mb.recordings.size());
  ASSERT_GE(ma.recordings.size(), 4U);
  for (const DatasetEntry& e : ma.recordings) {
    const std::string x = readFile(a / e.file);
    EXPECT_FALSE(x.empty());
    EXPECT_EQ(x, readFile(b / e.file)) << e.file;
    const Recording rec = cep::io::readRecordingFile(a / e.file);
    EXPECT_NEAR(rec.frames.back().t, rec.sampleRateHz() > 0 ? std::stod(rec.meta("duration_s").value()) : 0, 0.01);
  }
  EXPECT_EQ(readFile(a / "manifest.json"), readFile(b / "manifest.json"));
  // The parallel runner writes exactly what runScenario gives for the same scenario.
  const auto plan = datasetPlan(DatasetKind::kPainting, o);
  std::ostringstream direct;
  writeRecordingCsv(runScenario(plan.back().scenario), direct);
  EXPECT_EQ(readFile(a / (plan.back().scenario.name + ".csv")), direct.str());
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(BuildDataset, FailsWithErrorWhenTheDirectoryCannotBeCreated) {
  const fs::path file = freshDir("not_a_dir");
  std::ofstream(file) << "x";
  DatasetOptions o;
  o.limit = 1;
  o.duration_scale = 0.05;
  std::ostringstream sink;
  EXPECT_THROW(buildDataset(DatasetKind::kPaper, file / "sub", o, sink), Error);
  fs::remove_all(file);
}

TEST(DatasetCli, ScenariosWritesThePlanAsJsonThatRunsToTheSameRecording) {
  const fs::path dir = freshDir("scenarios_cli");
  const std::string bin = std::string(CEP_BIN_DIR) + "/cep-sim";
  ASSERT_EQ(std::system((bin + " scenarios painting --seed 5 --out " + dir.string() + " > /dev/null").c_str()), 0);
  DatasetOptions o;
  o.seed = 5;
  const std::vector<Scenario> plan = datasetScenarios(DatasetKind::kPainting, o);
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.path().extension() == ".json" ? 1 : 0;
  EXPECT_EQ(files, plan.size());
  for (const Scenario& s : plan) EXPECT_EQ(loadScenario((dir / (s.name + ".json")).string()), s) << s.name;
  // `cep-sim run` of a written scenario records what the dataset records for it, byte for byte.
  const Scenario& last = plan.back();
  const fs::path out = dir / "run.csv";
  ASSERT_EQ(
      std::system(
          (bin + " run " + (dir / (last.name + ".json")).string() + " --out " + out.string() + " > /dev/null").c_str()),
      0);
  std::ostringstream direct;
  writeRecordingCsv(runScenario(last), direct);
  EXPECT_EQ(readFile(out), direct.str());
  const int rc = std::system((bin + " scenarios kitchen --out " + dir.string() + " 2> /dev/null").c_str());
  EXPECT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 2);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cep::sim
