#include "cep/sim/twin.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "cep/core/error.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/sim/arm_geometry.hpp"
#include "cep/sim/kinematics.hpp"
#include "cep/sim/trajectory.hpp"
#include "cep/io/recording_file.hpp"

namespace cep::sim {
namespace {

// A 1.5-2 s move from the home pose (tool pointing down over the table): joints 1, 2, 4.
Scenario freeAir(double duration) {
  Scenario s;
  s.duration_s = duration;
  s.trajectory = {{0.0, kHomeQ}, {duration, kHomeQ}};
  s.trajectory[1].q_rad[0] = 0.6;
  s.trajectory[1].q_rad[1] = 0.3;
  s.trajectory[1].q_rad[3] = 1.2;
  return s;
}

// Holds the home pose; a hand pushes the gripper along world +y.
Scenario handPush(double duration, double peak_n) {
  Scenario s;
  s.duration_s = duration;
  s.trajectory = {{0.0, kHomeQ}, {duration, kHomeQ}};
  Interaction push;
  push.body = "gripper";
  push.point_m = {0.0, 0.0, 0.035};
  push.direction = {0.0, 1.0, 0.0};
  push.start_s = 0.5;
  push.rise_s = 0.3;
  push.duration_s = duration - 0.8;
  push.peak_n = peak_n;
  s.interactions.push_back(push);
  return s;
}

double rms(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x * x;
  return std::sqrt(s / static_cast<double>(v.size()));
}

// Mean of sensor channel c (tau_ext 0..6, then w) over the frames with t in [t0, t1).
double meanChannel(const Recording& r, std::size_t c, double t0, double t1) {
  double sum = 0.0;
  int n = 0;
  for (const Frame& f : r.frames) {
    if (f.t >= t0 && f.t < t1) {
      sum += sensorChannel(f, c);
      ++n;
    }
  }
  return sum / n;
}

double norm(const Joints& v) {
  double s = 0.0;
  for (double x : v) s += x * x;
  return std::sqrt(s);
}

TEST(TwinFreeAir, FollowsTheTrajectoryWithSmallButNonZeroResiduals) {
  const Scenario s = freeAir(2.0);
  const Trajectory traj(s.trajectory);
  Twin twin(s);
  EXPECT_EQ(twin.channels(), ChannelSet::all());
  EXPECT_DOUBLE_EQ(twin.sampleRateHz(), 500.0);
  std::array<std::vector<double>, kJointCount> tau;
  std::array<std::vector<double>, 3> force;
  double max_err = 0.0;
  std::size_t frames = 0;
  const auto start = std::chrono::steady_clock::now();
  while (twin.running()) {
    const Frame f = twin.readFrame();
    ++frames;
    EXPECT_NEAR(f.t, static_cast<double>(frames) * 0.002, 1e-9);
    validateFrame(f, twin.channels());
    const JointState js = traj.at(f.t);
    for (std::size_t i = 0; i < kJointCount; ++i) {
      max_err = std::max(max_err, std::abs(f.q[i] - js.q[i]));
      tau[i].push_back(f.tau_ext[i]);
    }
    for (std::size_t a = 0; a < 3; ++a) force[a].push_back(f.w[a]);
    EXPECT_EQ(twin.groundTruth().event, 0);
    EXPECT_EQ(twin.groundTruth().label, ContactClass::kNone);
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(frames, 1000U);
  EXPECT_LT(max_err, 0.01);  // rad
  std::cout << "[figures] free-air max tracking error " << max_err << " rad; real-time factor " << 2.0 / wall
            << "\n[figures] tau_ext residual RMS [Nm]:";
  for (std::size_t i = 0; i < kJointCount; ++i) {
    const double r = rms(tau[i]);
    std::cout << ' ' << r;
    EXPECT_GT(r, 0.005) << "joint " << i + 1;  // noise, bias, model errors: never exactly zero
    EXPECT_LT(r, 3.0) << "joint " << i + 1;
  }
  std::cout << "\n[figures] F/T force residual RMS [N]:";
  for (std::size_t a = 0; a < 3; ++a) {
    const double r = rms(force[a]);
    std::cout << ' ' << r;
    EXPECT_GT(r, 0.05);
    EXPECT_LT(r, 2.5);
  }
  std::cout << "\n";
}

TEST(TwinDeterminism, SameScenarioAndSeedGiveIdenticalRecordings) {
  Scenario s = handPush(1.5, 15.0);
  const Recording a = runScenario(s);
  const Recording b = runScenario(s);
  EXPECT_EQ(a, b);
  s.seed = 2;
  const Recording c = runScenario(s);
  ASSERT_EQ(c.frames.size(), a.frames.size());
  EXPECT_NE(c.frames[100].tau_ext, a.frames[100].tau_ext);
}

TEST(TwinHandPush, GivesPositiveTauOnThePushedJointsAndControlContactLabels) {
  const Scenario s = handPush(2.0, 20.0);
  const Recording r = runScenario(s);
  ASSERT_EQ(r.frames.size(), 1000U);
  EXPECT_EQ(r.meta("contacts"), "1");
  EXPECT_EQ(r.meta("sample_rate_hz"), "500");
  EXPECT_EQ(r.meta("seed"), "1");
  // Baseline before the push (0.1-0.45 s) and plateau (0.9-1.3 s).
  const double dtau1 = meanChannel(r, 0, 0.9, 1.3) - meanChannel(r, 0, 0.1, 0.45);
  // Independent check: a +y force F at horizontal distance x from the joint-1 axis gives
  // tau1 = x F. x from the frame's tool tip (the gripper point lies 0.085 m above it).
  const Frame& mid = r.frames[550];
  const double expected = mid.p[0] * 20.0;
  std::cout << "[figures] hand push 20 N: delta tau1 " << dtau1 << " Nm (expected x F = " << expected << ")\n";
  EXPECT_GT(dtau1, 0.0);
  EXPECT_NEAR(dtau1, expected, 0.2 * expected);
  // The wrist sensor reports the hand force on the gripper in its own frame (the tool-tip
  // frame has the same orientation): F_s = R^T F_world, torque about the sensor origin
  // (0.035 m below the point) m = r x F_s, with R from the frame's quaternion.
  const auto& o = mid.o;
  const double w = o[0], x = o[1], y = o[2], z = o[3];
  const std::array<double, 9> rot{1 - 2 * (y * y + z * z), 2 * (x * y - w * z),     2 * (x * z + w * y),
                                  2 * (x * y + w * z),     1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                                  2 * (x * z - w * y),     2 * (y * z + w * x),     1 - 2 * (x * x + y * y)};
  const Vec3 fs{rot[3] * 20.0, rot[4] * 20.0, rot[5] * 20.0};  // R^T (0, 20, 0)
  const Vec3 ms{-0.035 * fs[1], 0.035 * fs[0], 0.0};
  auto meanW = [&](std::size_t c, double t0, double t1) { return meanChannel(r, kJointCount + c, t0, t1); };
  for (std::size_t c = 0; c < 3; ++c) {
    EXPECT_NEAR(meanW(c, 0.9, 1.3) - meanW(c, 0.1, 0.45), fs[c], 0.5) << "force axis " << c;
    EXPECT_NEAR(meanW(c + 3, 0.9, 1.3) - meanW(c + 3, 0.1, 0.45), ms[c], 0.05) << "torque axis " << c;
  }
  for (std::size_t k = 0; k < r.frames.size(); ++k) {
    const double t = r.frames[k].t;
    if (t < 0.5 - 1e-9 || t > 1.7 + 1e-9) {
      EXPECT_EQ(r.labels[k], ContactClass::kNone) << t;
      EXPECT_EQ(r.events[k], 0) << t;
    } else if (t > 0.52 && t < 1.68) {
      EXPECT_EQ(r.labels[k], ContactClass::kControlContact) << t;
      EXPECT_EQ(r.events[k], 1) << t;
      if (t > 0.82 && t < 1.4) {
        EXPECT_NEAR(r.contact_force[k], 20.0, 1e-9);
      }
    }
  }
}

// A hand on the base link: a force through the joint-1 axis loads no joint; the same force
// tangential at the surface gives tau1 = r F (r = 0.07 m, the capsule radius), and the other
// joints, above link1, feel nothing.
TEST(TwinHandPush, BaseLinkFeelsOnlyTheTangentialForceThroughJoint1) {
  auto plateau = [](const Recording& r, std::size_t j) {
    return meanChannel(r, j, 0.9, 1.3) - meanChannel(r, j, 0.1, 0.45);
  };
  Scenario radial = handPush(2.0, 30.0);
  radial.interactions[0].body = "link1";
  radial.interactions[0].point_m = {0.07, 0.0, 0.15};
  radial.interactions[0].direction = {-1.0, 0.0, 0.0};  // at q1 = 0 the point is at +x: towards the axis
  Scenario tangential = radial;
  tangential.interactions[0].direction = {0.0, 1.0, 0.0};
  const Recording a = runScenario(radial), b = runScenario(tangential);
  std::cout << "[figures] base link 30 N: radial delta tau1 " << plateau(a, 0) << " Nm, tangential " << plateau(b, 0)
            << " Nm (expected r F = 2.1)\n";
  EXPECT_NEAR(plateau(a, 0), 0.0, 0.15);
  EXPECT_NEAR(plateau(b, 0), 0.07 * 30.0, 0.25);
  for (std::size_t j = 1; j < kJointCount; ++j) EXPECT_NEAR(plateau(b, j), 0.0, 0.3) << "joint " << j + 1;
}

TEST(TwinClosedLoop, CollisionWithDummyIsSensedAndStopHaltsTheArm) {
  // Joint 1 sweeps the gripper through the dummy's shoulder.
  Scenario s;
  s.kind = RecordingKind::kCollision;
  s.duration_s = 2.0;
  s.trajectory = {{0.0, kHomeQ}, {2.0, kHomeQ}};
  s.trajectory[1].q_rad[0] = 0.8;
  const double a = 0.45, radius = 0.56;
  s.dummy.enabled = true;
  s.dummy.pos_m = {radius * std::cos(a), radius * std::sin(a), 0.43};
  s.dummy.yaw_rad = a + M_PI / 2;  // head and arm away from the arm's path
  Twin twin(s);
  double onset_t = -1.0, detect_t = -1.0, stopped_t = -1.0, peak = 0.0, peak_t = -1.0;
  Joints base{};
  int collision_labels = 0, unlabelled = 0;
  while (twin.running()) {
    const Frame f = twin.readFrame();
    const GroundTruth& gt = twin.groundTruth();
    if (f.t < 0.1) base = f.tau_ext;
    if (gt.contact_force_n > 1.0 && onset_t < 0) onset_t = f.t;
    if (gt.contact_force_n > peak) {
      peak = gt.contact_force_n;
      peak_t = f.t;
    }
    if (gt.label == ContactClass::kCollision) ++collision_labels;
    if (!gt.label) ++unlabelled;
    if (gt.label == ContactClass::kTaskContact || gt.label == ContactClass::kControlContact) ADD_FAILURE() << f.t;
    // The monitor: tau_ext of joint 1 departs from its free-air level by > 3 Nm.
    if (detect_t < 0 && std::abs(f.tau_ext[0] - base[0]) > 3.0) {
      detect_t = f.t;
      ReactionCommand stop;
      stop.reaction = Reaction::kStop;
      twin.apply(stop);
    }
    // Stopped: the joint speed stays below 0.01 rad/s from here on.
    if (detect_t >= 0 && norm(twin.jointVelocity()) >= 0.01) stopped_t = -1.0;
    if (detect_t >= 0 && stopped_t < 0 && norm(twin.jointVelocity()) < 0.01) stopped_t = f.t;
  }
  ASSERT_GT(onset_t, 0.0) << "the arm never touched the dummy";
  ASSERT_GE(detect_t, onset_t);
  ASSERT_GT(stopped_t, 0.0) << "the arm never stopped";
  EXPECT_EQ(twin.governor().mode(), MotionMode::kHolding);
  std::cout << "[figures] collision: onset " << onset_t << " s, sensed +" << detect_t - onset_t << " s, peak force "
            << peak << " N at +" << peak_t - onset_t << " s, stopped (|qd| < 0.01) " << stopped_t - detect_t
            << " s after the stop command; collision-labelled samples " << collision_labels << ", unlabelled "
            << unlabelled << "\n";
  EXPECT_LT(detect_t - onset_t, 0.1);
  EXPECT_LT(stopped_t - detect_t, 0.2);
  EXPECT_LE(collision_labels, 100);  // only the first 200 ms at 500 Hz
  EXPECT_GT(collision_labels, 0);
}

TEST(TwinClosedLoop, RetractBacksOffAlongTheDirectionThenStopHolds) {
  Twin twin(freeAir(1.2));
  Frame f;
  while (f.t < 0.3 - 1e-9) f = twin.readFrame();
  const double q1_start = f.q[0];
  ReactionCommand r;
  r.reaction = Reaction::kRetract;
  r.retract_direction = {-1, 0, 0, 0, 0, 0, 0};
  r.retract_speed_rad_s = 0.1;
  while (f.t < 0.5 - 1e-9) {  // the policy repeats kRetract for its retract duration (0.2 s)
    twin.apply(r);
    f = twin.readFrame();
  }
  EXPECT_EQ(twin.governor().mode(), MotionMode::kRetracting);
  ReactionCommand stop;
  stop.reaction = Reaction::kStop;
  twin.apply(stop);
  while (twin.running()) f = twin.readFrame();
  EXPECT_EQ(twin.governor().mode(), MotionMode::kHolding);
  // The trajectory moves joint 1 positively; the retract took it back ~0.02 rad from where it was.
  EXPECT_NEAR(f.q[0] - q1_start, -0.02, 0.006);
  EXPECT_LT(norm(twin.jointVelocity()), 0.01);
  EXPECT_NEAR(twin.governor().trajectoryTime(), 0.3, 0.003);
}

TEST(TwinGroundTruth, SustainedDummyContactLabelsOnlyTheFirst200msAndSpringMountYields) {
  // Open loop (no stop): joint 1 keeps pushing the gripper into the dummy's shoulder.
  auto run = [](DummyMount mount) {
    Scenario s;
    s.duration_s = 1.6;
    s.trajectory = {{0.0, kHomeQ}, {1.6, kHomeQ}};
    s.trajectory[1].q_rad[0] = 0.8;
    const double a = 0.45, radius = 0.56;
    s.dummy.enabled = true;
    s.dummy.mount = mount;
    s.dummy.pos_m = {radius * std::cos(a), radius * std::sin(a), 0.43};
    s.dummy.yaw_rad = a + M_PI / 2;
    const Recording r = runScenario(s);
    EXPECT_EQ(r.meta("contacts"), "1");
    int labelled = 0, unlabelled = 0;
    for (std::size_t k = 0; k < r.frames.size(); ++k) {
      labelled += r.labels[k] == ContactClass::kCollision ? 1 : 0;
      unlabelled += r.labels[k] ? 0 : 1;
      if (r.events[k] == 0) {
        EXPECT_EQ(r.labels[k], ContactClass::kNone);
      }
    }
    EXPECT_EQ(labelled, 100);  // exactly the first 200 ms at 500 Hz
    EXPECT_GT(unlabelled, 100);
    const Frame& last = r.frames.back();
    return std::atan2(last.p[1], last.p[0]);  // how far the tool got along its sweep [rad]
  };
  const double fixed = run(DummyMount::kFixed);
  const double spring = run(DummyMount::kSpring);
  std::cout << "[figures] open-loop sweep into the dummy: tool azimuth at the end, fixed " << fixed
            << " rad, spring-mounted " << spring << " rad\n";
  EXPECT_GT(spring, fixed + 0.03);  // the spring-mounted dummy steps back and lets the arm go on
}

TEST(TwinClosedLoop, CompliantCommandLowersTheFeltStiffness) {
  const Scenario s = handPush(1.8, 20.0);
  auto deflection = [&](double scale) {
    Twin twin(s);
    ReactionCommand c;
    c.reaction = Reaction::kCompliant;
    c.stiffness_scale = scale;
    twin.apply(c);
    double y0 = 0.0, y1 = 0.0;
    while (twin.running()) {
      const Frame f = twin.readFrame();
      if (f.t <= 0.4) y0 = f.p[1];
      if (f.t <= 1.2) y1 = f.p[1];
    }
    return y1 - y0;
  };
  const double nominal = deflection(1.0);
  const double compliant = deflection(0.2);
  std::cout << "[figures] 20 N push at the gripper: deflection nominal " << nominal << " m, compliant(0.2) "
            << compliant << " m, stiffness ratio " << nominal / compliant << "\n";
  EXPECT_GT(nominal, 0.0);
  EXPECT_NEAR(compliant / nominal, 5.0, 1.0);
}

TEST(TwinGroundTruth, TablePressIsTaskContact) {
  Scenario s;
  s.kind = RecordingKind::kTaskContact;
  s.duration_s = 2.0;
  s.trajectory = {{0.0, kHomeQ}, {1.0, kHomeQ}, {2.0, kHomeQ}};
  s.trajectory[1].q_rad[1] += 0.08;  // tilts forward: the stylus goes down onto the table
  s.table.center_m = {0.55, 0.0, 0.31};
  const Recording r = runScenario(s);
  double peak = 0.0;
  int task = 0;
  for (std::size_t k = 0; k < r.frames.size(); ++k) {
    peak = std::max(peak, r.contact_force[k]);
    if (r.labels[k] == ContactClass::kTaskContact) {
      ++task;
      EXPECT_EQ(r.events[k], 1);
    } else {
      EXPECT_EQ(r.labels[k], ContactClass::kNone);
    }
  }
  std::cout << "[figures] table press: peak contact force " << peak << " N, task-contact samples " << task << "\n";
  EXPECT_EQ(r.meta("contacts"), "1");
  EXPECT_GT(task, 100);
  EXPECT_GT(peak, 5.0);
}

TEST(TwinGroundTruth, ControlContactDuringTaskContactIsLabelledControlInTheSameEvent) {
  Scenario s;
  s.kind = RecordingKind::kMixed;
  s.duration_s = 2.4;
  s.trajectory = {{0.0, kHomeQ}, {1.0, kHomeQ}, {2.4, kHomeQ}};
  s.trajectory[1].q_rad[1] += 0.08;
  s.trajectory[2].q_rad[1] += 0.08;  // keeps pressing on the table
  s.table.center_m = {0.55, 0.0, 0.31};
  Interaction push;
  push.body = "link4";
  push.direction = {0.0, 1.0, 0.0};
  push.start_s = 1.4;
  push.rise_s = 0.2;
  push.duration_s = 0.6;
  push.peak_n = 15.0;
  s.interactions.push_back(push);
  const Recording r = runScenario(s);
  int task = 0, control = 0;
  for (std::size_t k = 0; k < r.frames.size(); ++k) {
    const double t = r.frames[k].t;
    if (t > 1.2 && t < 1.39) {
      EXPECT_EQ(r.labels[k], ContactClass::kTaskContact) << t;
      ++task;
    }
    if (t > 1.41 && t < 1.99) {
      EXPECT_EQ(r.labels[k], ContactClass::kControlContact) << t;
      ++control;
    }
    if (t > 1.2) {
      EXPECT_EQ(r.events[k], 1) << t;
    }
  }
  EXPECT_GT(task, 0);
  EXPECT_GT(control, 0);
  EXPECT_EQ(r.meta("contacts"), "1");
  EXPECT_EQ(r.meta("interactions"), "1");  // the event has a human in it
  s.interactions.clear();
  EXPECT_EQ(runScenario(s).meta("interactions"), "0");  // the press alone: the task's own contact
}

// model_seed fixes the estimator's model errors apart from the run: two runs of one robot (same
// model_seed, other seeds) differ in tau_ext by noise only, two robots by their model errors too.
TEST(TwinDeterminism, ModelSeedSharesTheModelErrorsAcrossRuns) {
  Scenario a = freeAir(1.0);
  a.seed = 1;
  a.model_seed = 77;
  Scenario b = a;
  b.seed = 2;
  Scenario c = b;
  c.model_seed = 78;
  const Recording ra = runScenario(a), rb = runScenario(b), rc = runScenario(c);
  // Largest mean tau_ext difference of a joint over the second half: the noise averages out, a
  // model error does not.
  auto meanDiff = [](const Recording& x, const Recording& y) {
    double worst = 0.0;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      double sum = 0.0;
      for (std::size_t k = x.frames.size() / 2; k < x.frames.size(); ++k) sum += x.frames[k].tau_ext[j] - y.frames[k].tau_ext[j];
      worst = std::max(worst, std::abs(sum) / static_cast<double>(x.frames.size() - x.frames.size() / 2));
    }
    return worst;
  };
  const double same_robot = meanDiff(ra, rb), other_robot = meanDiff(rb, rc);
  EXPECT_GT(same_robot, 0.0);  // other noise
  EXPECT_LT(4.0 * same_robot, other_robot) << same_robot << " vs " << other_robot;
  // Without a model_seed the errors are the first draws of the run's seed: a run of seed 77
  // has the robot of model_seed 77.
  Scenario d = a;
  d.model_seed = 0;
  d.seed = 77;
  EXPECT_LT(4.0 * meanDiff(runScenario(d), ra), other_robot);
}

TEST(Twin, RejectsScenariosItCannotRun) {
  Scenario s = freeAir(1.0);
  s.sensing.sample_rate_hz = 300.0;  // 1000 / 300 is not an integer
  EXPECT_THROW(Twin{s}, InvalidArgument);
  Scenario b = handPush(1.0, 5.0);
  b.robot_params.tool.kind = ToolKind::kNone;
  b.interactions[0].body = "tool";
  EXPECT_THROW(Twin{b}, InvalidArgument);
  Twin ok(freeAir(1.0));
  ReactionCommand bad;
  bad.stiffness_scale = 2.0;
  EXPECT_THROW(ok.apply(bad), InvalidArgument);
}

TEST(TwinCli, RunWritesAReadableRecordingAndRejectsBadScenariosWithExitCode2) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "cep_twin_cli_test";
  std::filesystem::create_directories(dir);
  const std::string bin = std::string(CEP_BIN_DIR) + "/cep-sim";
  const std::filesystem::path scenario = dir / "s.json";
  {
    std::ofstream(scenario) << R"({"name": "cli", "seed": 3, "duration_s": 0.5,
      "trajectory": [{"t_s": 0, "q_rad": [0, 0.5, 0, 1.4, 0, 1.2, 0]}, {"t_s": 0.5, "q_rad": [0.1, 0.5, 0, 1.4, 0, 1.2, 0]}]})";
  }
  const std::filesystem::path out = dir / "r.csv";
  ASSERT_EQ(std::system((bin + " run " + scenario.string() + " --out " + out.string() + " > /dev/null").c_str()), 0);
  const Recording r = cep::io::readRecordingFile(out);
  EXPECT_EQ(r.frames.size(), 250U);
  EXPECT_EQ(r.meta("seed"), "3");
  EXPECT_EQ(r.labels.size(), 250U);
  { std::ofstream(scenario) << R"({"duration_s": "long"})"; }
  const int rc = std::system((bin + " run " + scenario.string() + " --out " + out.string() + " 2> /dev/null").c_str());
  EXPECT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 2);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cep::sim

namespace cep::sim {
namespace {

TEST(TwinGroundTruth, BridgeEventGapsJoinsShortBreaksOfOneEvent) {
  Recording r;
  r.frames.resize(12);
  r.events = {0, 1, 1, 0, 0, 1, 0, 2, 0, 3, 0, 0};
  r.labels.assign(12, ContactClass::kNone);
  for (std::size_t i : {1u, 2u, 5u}) r.labels[i] = ContactClass::kTaskContact;
  r.labels[7] = ContactClass::kCollision;
  r.labels[9] = ContactClass::kControlContact;
  bridgeEventGaps(r);
  const std::vector<int> expected{0, 1, 1, 1, 1, 1, 0, 2, 0, 3, 0, 0};
  EXPECT_EQ(r.events, expected);                       // 1's gap bridged; 2 -> 3 is a new event
  EXPECT_EQ(r.labels[3], ContactClass::kTaskContact);  // the gap takes the event's label
  EXPECT_EQ(r.labels[8], ContactClass::kNone);
}

// The dummy's shoulder beside the gripper at the home pose, `gap_m` from touching it (negative:
// inside it), the rest of the dummy turned away from the arm.
Scenario dummyBesideTheGripper(double gap_m) {
  Scenario s;
  s.kind = RecordingKind::kCollision;
  s.duration_s = 0.2;
  s.trajectory = {{0.0, kHomeQ}, {0.2, kHomeQ}};
  const ArmPoints a = armPoints(kHomeQ, s.robot_params.tool.length_m);
  s.dummy.enabled = true;
  s.dummy.yaw_rad = 3.14159 / 2;
  s.dummy.pos_m = {a.gripper[0] + kGripperRadiusM + 0.08 + gap_m, a.gripper[1], a.gripper[2]};
  return s;
}

TEST(Twin, RefusesADummyThatOverlapsTheArmAtTheStart) {
  std::string msg;
  try {
    Twin twin(dummyBesideTheGripper(-0.012));
  } catch (const InvalidArgument& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find("/dummy: the dummy overlaps the arm at t = 0"), std::string::npos) << msg;
  EXPECT_NE(msg.find("shoulder (body dummy_shoulder, geom dummy_shoulder_geom)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("12 mm inside gripper (geom gripper_geom)"), std::string::npos) << msg;
  EXPECT_THROW(runScenario(dummyBesideTheGripper(-0.0005)), InvalidArgument);
}

TEST(Twin, AcceptsADummyThatComesCloseWithoutTouching) {
  const Recording rec = runScenario(dummyBesideTheGripper(0.003));
  ASSERT_FALSE(rec.frames.empty());
  EXPECT_LT(*std::max_element(rec.contact_force.begin(), rec.contact_force.end()), 1.0);
  EXPECT_EQ(rec.meta("contacts"), "0");
}

TEST(RunScenario, WritesTheRoleMetadataOnlyWhenTheScenarioSetsIt) {
  Scenario s;
  s.duration_s = 0.1;
  EXPECT_FALSE(runScenario(s).meta("role").has_value());
  s.role = std::string(kReferenceRole);
  const Recording ref = runScenario(s);
  EXPECT_EQ(ref.meta("role"), "reference");
  EXPECT_TRUE(ref.hasReferenceRole());
  EXPECT_EQ(ref.metadata.back().first, "role");  // after every other key, which keep their order
}

TEST(ContactEpisodes, GivesEachEventsClassesTimesAndPeakForce) {
  Recording r;
  r.frames.resize(8);
  for (std::size_t i = 0; i < r.frames.size(); ++i) r.frames[i].t = 0.5 * static_cast<double>(i + 1);
  r.events = {0, 1, 1, 1, 0, 2, 2, 0};
  r.labels = {ContactClass::kNone,           ContactClass::kTaskContact, ContactClass::kControlContact,
              ContactClass::kTaskContact,    ContactClass::kNone,        ContactClass::kCollision,
              std::nullopt,                  ContactClass::kNone};
  r.contact_force = {0, 3, 9, 4, 0, 80, 120, 0};
  const std::vector<ContactEpisode> e = contactEpisodes(r);
  ASSERT_EQ(e.size(), 2U);
  EXPECT_EQ(e[0].event, 1);
  EXPECT_EQ(e[0].classes, (std::vector<ContactClass>{ContactClass::kTaskContact, ContactClass::kControlContact}));
  EXPECT_DOUBLE_EQ(e[0].start_s, 1.0);
  EXPECT_DOUBLE_EQ(e[0].end_s, 2.0);
  EXPECT_DOUBLE_EQ(e[0].peak_force_n, 9.0);
  EXPECT_EQ(e[1].classes, std::vector<ContactClass>{ContactClass::kCollision});
  EXPECT_DOUBLE_EQ(e[1].start_s, 3.0);
  EXPECT_DOUBLE_EQ(e[1].end_s, 3.5);
  EXPECT_DOUBLE_EQ(e[1].peak_force_n, 120.0);
  EXPECT_TRUE(contactEpisodes(Recording{}).empty());
}

}  // namespace
}  // namespace cep::sim
