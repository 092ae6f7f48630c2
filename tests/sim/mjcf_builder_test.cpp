#include "cep/sim/mjcf_builder.hpp"

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <cmath>
#include <memory>

#include "cep/core/error.hpp"

namespace cep::sim {
namespace {

struct ModelFree {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelFree>;

TEST(MjcfBuilder, CompilesSevenHingeJointsWithSpecifiedLimitsAndMotors) {
  const Scenario s;
  ModelPtr m(compileMjcf(buildMjcf(s)));
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->njnt, 7);
  EXPECT_EQ(m->nu, 7);
  EXPECT_DOUBLE_EQ(m->opt.timestep, 1.0 / s.controller.physics_rate_hz);
  const double deg = M_PI / 180.0;
  for (int i = 0; i < 7; ++i) {
    const std::string n = std::to_string(i + 1);
    const int j = mj_name2id(m.get(), mjOBJ_JOINT, ("j" + n).c_str());
    ASSERT_GE(j, 0);
    EXPECT_EQ(m->jnt_type[j], mjJNT_HINGE);
    EXPECT_EQ(m->jnt_limited[j], 1);
    const double lim = (i % 2 == 1 ? 120.0 : 170.0) * deg;
    EXPECT_NEAR(m->jnt_range[2 * j + 1], lim, 1e-9);
    EXPECT_NEAR(m->jnt_range[2 * j], -lim, 1e-9);
    // Axes alternate z, y, z, y, z, y, z.
    EXPECT_DOUBLE_EQ(m->jnt_axis[3 * j + (i % 2 == 1 ? 1 : 2)], 1.0);
    const int a = mj_name2id(m.get(), mjOBJ_ACTUATOR, ("m" + n).c_str());
    ASSERT_GE(a, 0);
    EXPECT_DOUBLE_EQ(m->actuator_ctrlrange[2 * a + 1], kTorqueLimitNm[static_cast<std::size_t>(i)]);
    const int b = mj_name2id(m.get(), mjOBJ_BODY, ("link" + n).c_str());
    ASSERT_GE(b, 0);
    EXPECT_DOUBLE_EQ(m->body_mass[b], s.robot_params.link_mass_kg[static_cast<std::size_t>(i)]);
    EXPECT_GT(m->body_inertia[3 * b], 0.0);
    EXPECT_GE(mj_name2id(m.get(), mjOBJ_GEOM, ("link" + n + "_geom").c_str()), 0);
    EXPECT_GT(m->dof_armature[i], 0.0);
    EXPECT_GT(m->dof_damping[i], 0.0);
  }
  const int g = mj_name2id(m.get(), mjOBJ_BODY, "gripper");
  ASSERT_GE(g, 0);
  EXPECT_DOUBLE_EQ(m->body_mass[g], 1.2);
  const int tool = mj_name2id(m.get(), mjOBJ_BODY, "tool");
  ASSERT_GE(tool, 0);
  EXPECT_DOUBLE_EQ(m->body_mass[tool], s.robot_params.tool.mass_kg);
  EXPECT_GE(mj_name2id(m.get(), mjOBJ_SITE, "ft_site"), 0);
  EXPECT_GE(mj_name2id(m.get(), mjOBJ_SITE, "tool_tip"), 0);
  EXPECT_GE(mj_name2id(m.get(), mjOBJ_SENSOR, "ft_force"), 0);
  EXPECT_GE(mj_name2id(m.get(), mjOBJ_SENSOR, "ft_torque"), 0);
  EXPECT_GE(mj_name2id(m.get(), mjOBJ_BODY, "table"), 0);
}

TEST(MjcfBuilder, ZeroPoseMatchesLwrDhGeometry) {
  Scenario s;
  s.robot_params.tool.length_m = 0.15;
  ModelPtr m(compileMjcf(buildMjcf(s)));
  mjData* d = mj_makeData(m.get());
  mj_kinematics(m.get(), d);
  auto z = [&](const char* body) { return d->xpos[3 * mj_name2id(m.get(), mjOBJ_BODY, body) + 2]; };
  EXPECT_NEAR(z("link2"), 0.31, 1e-12);                  // base to joint 2
  EXPECT_NEAR(z("link4") - z("link2"), 0.40, 1e-12);     // upper arm
  EXPECT_NEAR(z("link6") - z("link4"), 0.39, 1e-12);     // forearm
  EXPECT_NEAR(z("gripper") - z("link6"), 0.078, 1e-12);  // flange
  const int tip = mj_name2id(m.get(), mjOBJ_SITE, "tool_tip");
  EXPECT_NEAR(d->site_xpos[3 * tip + 2] - z("gripper"), 0.15, 1e-12);
  mj_deleteData(d);
}

// The roller's sleeve is a capsule across the tool axis on a free axle after the arm's joints; a
// dynamics model (no world) knows the tool as one rigid payload of the same mass.
TEST(MjcfBuilder, RollerSleeveIsACapsuleAcrossTheToolAxisOnAFreeAxle) {
  Scenario s;
  s.robot_params.tool.kind = ToolKind::kRoller;
  s.robot_params.tool.length_m = 0.2;
  s.robot_params.tool.mass_kg = 0.35;
  ModelPtr m(compileMjcf(buildMjcf(s)));
  const int g = mj_name2id(m.get(), mjOBJ_GEOM, "tool_tip_geom");
  ASSERT_GE(g, 0);
  EXPECT_EQ(m->geom_type[g], mjGEOM_CAPSULE);
  mjData* d = mj_makeData(m.get());
  mj_kinematics(m.get(), d);
  // The capsule's axis (third column of its rotation) is perpendicular to the tool (world z here).
  EXPECT_NEAR(d->geom_xmat[9 * g + 8], 0.0, 1e-12);
  const int tip = mj_name2id(m.get(), mjOBJ_SITE, "tool_tip");
  const int grip = mj_name2id(m.get(), mjOBJ_BODY, "gripper");
  EXPECT_NEAR(d->site_xpos[3 * tip + 2] - d->xpos[3 * grip + 2], 0.2, 1e-12);
  // The roller's rim reaches the tool tip (zero pose: the tool points up).
  EXPECT_NEAR(d->geom_xpos[3 * g + 2] + m->geom_size[3 * g], d->site_xpos[3 * tip + 2], 1e-12);
  mj_deleteData(d);
  // The axle: a hinge along the capsule, after the seven arm joints, with no actuator.
  const int axle = mj_name2id(m.get(), mjOBJ_JOINT, "roller_axle");
  ASSERT_GE(axle, 0);
  EXPECT_EQ(m->jnt_type[axle], mjJNT_HINGE);
  EXPECT_EQ(m->jnt_qposadr[axle], static_cast<int>(kJointCount));
  EXPECT_EQ(m->nu, static_cast<int>(kJointCount));
  const int tool = mj_name2id(m.get(), mjOBJ_BODY, "tool");
  const int sleeve = mj_name2id(m.get(), mjOBJ_BODY, "tool_roller");
  EXPECT_NEAR(m->body_mass[tool] + m->body_mass[sleeve], 0.35, 1e-12);
  EXPECT_GT(m->body_mass[sleeve], 0.0);
  // The dynamics model: no axle, the same payload mass in the tool.
  MjcfOptions arm_only;
  arm_only.with_world = false;
  ModelPtr rigid(compileMjcf(buildMjcf(s, arm_only)));
  EXPECT_LT(mj_name2id(rigid.get(), mjOBJ_JOINT, "roller_axle"), 0);
  EXPECT_EQ(rigid->nv, static_cast<int>(kJointCount));
  const int rigid_tool = mj_name2id(rigid.get(), mjOBJ_BODY, "tool");
  const int rigid_sleeve = mj_name2id(rigid.get(), mjOBJ_BODY, "tool_roller");
  EXPECT_NEAR(rigid->body_mass[rigid_tool] + (rigid_sleeve >= 0 ? rigid->body_mass[rigid_sleeve] : 0.0), 0.35, 1e-12);
}

TEST(MjcfBuilder, ModelErrorsScaleMassesAndShiftCom) {
  Scenario s;
  MjcfOptions o;
  o.with_world = false;
  o.errors.link_mass_scale[3] = 1.05;
  o.errors.link_com_offset_m[3] = {0.004, 0.0, 0.0};
  o.errors.payload_mass_scale = 0.9;
  ModelPtr exact(compileMjcf(buildMjcf(s, {false, {}})));
  ModelPtr wrong(compileMjcf(buildMjcf(s, o)));
  const int b = mj_name2id(wrong.get(), mjOBJ_BODY, "link4");
  EXPECT_NEAR(wrong->body_mass[b], 2.7 * 1.05, 1e-12);
  EXPECT_NEAR(wrong->body_ipos[3 * b] - exact->body_ipos[3 * b], 0.004, 1e-12);
  const int g = mj_name2id(wrong.get(), mjOBJ_BODY, "gripper");
  EXPECT_NEAR(wrong->body_mass[g], 1.2 * 0.9, 1e-12);
  EXPECT_LT(mj_name2id(wrong.get(), mjOBJ_BODY, "table"), 0);  // arm only
}

TEST(MjcfBuilder, WorldObjectsHaveTheirJointsAndBoxesRestOnTheTable) {
  Scenario s;
  BoxSpec box;
  box.name = "b1";
  box.pos_m = {0.6, 0.0, 0.06};
  box.mass_kg = 0.7;
  s.boxes.push_back(box);
  s.dummy.enabled = true;
  s.dummy.mount = DummyMount::kSpring;
  ModelPtr m(compileMjcf(buildMjcf(s)));
  EXPECT_EQ(m->njnt, 7 + 1 + 2);  // arm, box free joint, dummy x/y slides
  const int b = mj_name2id(m.get(), mjOBJ_BODY, "box_b1");
  ASSERT_GE(b, 0);
  EXPECT_NEAR(m->body_mass[b], 0.7, 1e-12);
  for (const char* n : {"dummy_head", "dummy_shoulder", "dummy_arm"}) EXPECT_GE(mj_name2id(m.get(), mjOBJ_BODY, n), 0);
  mjData* d = mj_makeData(m.get());
  for (int k = 0; k < 500; ++k) {
    // Hold the arm up with its actuators off: only the world moves.
    mj_step(m.get(), d);
  }
  // The box fell 2 cm onto the table top (z = 0) and rests there: centre at its half height.
  EXPECT_NEAR(d->xpos[3 * b + 2], 0.04, 0.003);
  mj_deleteData(d);
}

// An error inside MuJoCo (its default handler would exit the process) reaches the caller as a
// ModelError with MuJoCo's message, and MuJoCo keeps working afterwards.
TEST(MjcfBuilder, MujocoErrorsThrowInsteadOfExitingTheProcess) {
  installMujocoErrorHandler();
  try {
    mju_error("deliberate test error");
    FAIL() << "mju_error returned";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("MuJoCo: deliberate test error"), std::string::npos) << e.what();
  }
  installMujocoErrorHandler();  // idempotent
  std::unique_ptr<mjModel, decltype(&mj_deleteModel)> m(compileMjcf(buildMjcf(Scenario{})), mj_deleteModel);
  EXPECT_EQ(m->nu, 7);
}

TEST(MjcfBuilder, RejectsNonPositiveMassesAndBadXml) {
  Scenario s;
  s.robot_params.link_mass_kg[2] = 0.0;
  EXPECT_THROW(buildMjcf(s), InvalidArgument);
  Scenario r;
  r.controller.physics_rate_hz = -1.0;
  EXPECT_THROW(buildMjcf(r), InvalidArgument);
  EXPECT_THROW(compileMjcf("<mujoco><worldbody><body></mujoco>"), ModelError);
}

}  // namespace
}  // namespace cep::sim
