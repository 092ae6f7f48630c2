#include "cep/sim/mjcf_builder.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <locale>
#include <memory>
#include <mutex>
#include <sstream>

#include "cep/core/error.hpp"
#include "cep/sim/arm_geometry.hpp"

namespace cep::sim {
namespace {

constexpr Joints kArmature{0.20, 0.20, 0.10, 0.10, 0.05, 0.02, 0.02};  // reflected rotor inertia [kg m^2]
constexpr Joints kJointDamping{0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05};    // modelled viscous damping [N m s/rad]
constexpr double kRollerSleeveMass = 0.05;                             // paint roller sleeve, turning on its axle [kg]
constexpr double kRollerAxleDamping = 5e-4;                            // its bearing [N·m·s/rad]
constexpr double kTissueReferenceMass = 4.0;  // effective robot mass at a dummy contact, for solref [kg]
// The tissue's impedance (solimp) grows from 0.01 at the first touch to 0.95 at 8 mm of
// penetration: the contact stiffens as it is compressed (Hunt-Crossley-like), so the damping
// force does not jump at the touch.
constexpr double kTissueImpedanceMax = 0.95;

void requirePositive(double v, const char* what) {
  if (!(v > 0.0) || !std::isfinite(v))
    throw InvalidArgument(std::string("MJCF: ") + what + " must be positive and finite");
}

// Solid-cylinder inertia about the COM, axis along z.
void writeInertial(std::ostream& o, double mass, double cx, double cy, double cz, double r, double len) {
  const double ixy = mass * (3.0 * r * r + len * len) / 12.0;
  const double iz = mass * r * r / 2.0;
  o << "<inertial pos=\"" << cx << ' ' << cy << ' ' << cz << "\" mass=\"" << mass << "\" diaginertia=\"" << ixy << ' '
    << ixy << ' ' << iz << "\"/>\n";
}

// `turning_sleeve`: a roller's sleeve turns on its axle (the plant); false: the tool is one rigid
// payload, as a controller's dynamics model knows it.
void writeTool(std::ostream& o, const Scenario& s, const ModelErrors& e, bool turning_sleeve) {
  const ToolParams& tool = s.robot_params.tool;
  const double len = tool.length_m;
  if (tool.kind == ToolKind::kNone) {
    o << "<site name=\"tool_tip\" pos=\"0 0 " << kGripperLengthM << "\" size=\"0.005\"/>\n";
    return;
  }
  requirePositive(tool.mass_kg, "tool mass");
  if (!(len > kGripperLengthM + 0.03)) throw InvalidArgument("MJCF: tool length must exceed 0.10 m");
  o << "<body name=\"tool\" pos=\"0 0 0\">\n";
  const Vec3& c = tool.com_m;
  const Vec3& dc = e.payload_com_offset_m;
  // A roller's sleeve turns on its axle (body tool_roller); the rest of the tool's mass is here.
  const double sleeve =
      tool.kind == ToolKind::kRoller && turning_sleeve ? std::min(kRollerSleeveMass, 0.5 * tool.mass_kg) : 0.0;
  writeInertial(o, (tool.mass_kg - sleeve) * e.payload_mass_scale, c[0] + dc[0], c[1] + dc[1], c[2] + dc[2], 0.02,
                len - kGripperLengthM);
  const char* cls = " contype=\"1\" conaffinity=\"2\" condim=\"4\"";
  if (tool.kind == ToolKind::kStylus) {
    o << "<geom name=\"tool_geom\" type=\"capsule\" fromto=\"0 0 " << kGripperLengthM << " 0 0 " << len - 0.012
      << "\" size=\"0.008\" mass=\"0\"" << cls << "/>\n";
    o << "<geom name=\"tool_tip_geom\" type=\"sphere\" pos=\"0 0 " << len - 0.012 << "\" size=\"0.012\" mass=\"0\""
      << cls << "/>\n";
  } else {
    // Paint roller: a handle and a sleeve of radius r on an axle along the tool's x. The sleeve
    // is a capsule (MuJoCo's capsule-box collision keeps a line contact steady where a cylinder's
    // single contact point jumps along the axle). In the plant it turns freely on its bearing, so
    // along a stroke it rolls, as a paint roller does, instead of being dragged with sliding
    // friction; a dynamics model (turning_sleeve false) knows the tool as one rigid payload.
    const double r = 0.03;
    o << "<geom name=\"tool_geom\" type=\"capsule\" fromto=\"0 0 " << kGripperLengthM << " 0 0 " << len - r
      << "\" size=\"0.01\" mass=\"0\"" << cls << "/>\n";
    o << "<body name=\"tool_roller\" pos=\"0 0 " << len - r << "\">\n";
    if (turning_sleeve) {
      const double ix = sleeve * r * r / 2.0, iyz = sleeve * (3.0 * r * r + 0.12 * 0.12) / 12.0;
      o << "<joint name=\"roller_axle\" type=\"hinge\" axis=\"1 0 0\" damping=\"" << kRollerAxleDamping << "\"/>\n"
        << "<inertial pos=\"0 0 0\" mass=\"" << sleeve * e.payload_mass_scale << "\" diaginertia=\"" << ix << ' ' << iyz
        << ' ' << iyz << "\"/>\n";
    }
    o << "<geom name=\"tool_tip_geom\" type=\"capsule\" fromto=\"-0.045 0 0 0.045 0 0\" size=\"" << r << "\" mass=\"0\""
      << cls << "/>\n</body>\n";
  }
  o << "<site name=\"tool_tip\" pos=\"0 0 " << len << "\" size=\"0.005\"/>\n";
  o << "</body>\n";
}

void writeWorld(std::ostream& o, const Scenario& s) {
  const TableSpec& t = s.table;
  if (t.enabled) {
    for (double h : t.half_size_m) requirePositive(h, "table half size");
    o << "<body name=\"table\" pos=\"" << t.center_m[0] << ' ' << t.center_m[1] << ' ' << t.center_m[2] << "\">\n"
      << "<geom name=\"table_geom\" type=\"box\" pos=\"0 0 " << -t.half_size_m[2] << "\" size=\"" << t.half_size_m[0]
      << ' ' << t.half_size_m[1] << ' ' << t.half_size_m[2] << "\" friction=\"" << t.friction
      << " 0.005 0.0001\" contype=\"2\" conaffinity=\"5\" solref=\"0.008 1\" solimp=\"0.05 0.95 0.004 0.5 2\" "
         "priority=\"1\"/>\n</body>\n";
  }
  for (const BoxSpec& b : s.boxes) {
    requirePositive(b.mass_kg, "box mass");
    for (double h : b.half_size_m) requirePositive(h, "box half size");
    o << "<body name=\"box_" << b.name << "\" pos=\"" << b.pos_m[0] << ' ' << b.pos_m[1] << ' ' << b.pos_m[2] << "\">\n"
      << "<freejoint/>\n<geom name=\"box_" << b.name << "_geom\" type=\"box\" size=\"" << b.half_size_m[0] << ' '
      << b.half_size_m[1] << ' ' << b.half_size_m[2] << "\" mass=\"" << b.mass_kg << "\" friction=\"" << b.friction
      << " 0.005 0.0001\" contype=\"4\" conaffinity=\"7\"/>\n</body>\n";
  }
  const DummySpec& d = s.dummy;
  if (d.enabled) {
    requirePositive(d.tissue_stiffness_n_per_m, "dummy tissue stiffness");
    requirePositive(d.tissue_damping_ratio, "dummy tissue damping ratio");
    // MuJoCo's (timeconst, dampratio) contact: stiffness ~ m_eff / timeconst^2 for the effective
    // mass m_eff at the contact; kTissueReferenceMass stands for the arm's.
    // MuJoCo's reference dynamics are a' = -b v - k r with k = 1/(dmax tc zeta)^2, b = 2/(dmax tc):
    // tc = sqrt(m_eff / K) / (dmax zeta) gives the stiffness K and damping ratio zeta asked for.
    const double tc = std::max(0.002, std::sqrt(kTissueReferenceMass / d.tissue_stiffness_n_per_m) /
                                          (kTissueImpedanceMax * d.tissue_damping_ratio));
    std::ostringstream soft;
    soft.imbue(std::locale::classic());
    soft << " solref=\"" << tc << ' ' << d.tissue_damping_ratio
         << "\" solimp=\"0.01 0.95 0.008 0.5 2\" priority=\"2\" contype=\"2\" conaffinity=\"1\" friction=\"0.8 0.005 "
            "0.0001\"";
    o << "<body name=\"dummy\" pos=\"" << d.pos_m[0] << ' ' << d.pos_m[1] << ' ' << d.pos_m[2] << "\" euler=\"0 0 "
      << d.yaw_rad << "\">\n";
    if (d.mount == DummyMount::kSpring) {
      requirePositive(d.spring_n_per_m, "dummy spring stiffness");
      o << "<joint name=\"dummy_x\" type=\"slide\" axis=\"1 0 0\" stiffness=\"" << d.spring_n_per_m << "\" damping=\""
        << d.spring_damping_ns_per_m << "\"/>\n"
        << "<joint name=\"dummy_y\" type=\"slide\" axis=\"0 1 0\" stiffness=\"" << d.spring_n_per_m << "\" damping=\""
        << d.spring_damping_ns_per_m << "\"/>\n"
        << "<inertial pos=\"0 0 0\" mass=\"25\" diaginertia=\"1 1 1\"/>\n";
    }
    o << "<body name=\"dummy_shoulder\"><geom name=\"dummy_shoulder_geom\" type=\"sphere\" size=\"0.08\" mass=\"3\""
      << soft.str() << "/></body>\n"
      << "<body name=\"dummy_head\" pos=\"0 -0.19 0.24\"><geom name=\"dummy_head_geom\" type=\"sphere\" size=\"0.1\" "
         "mass=\"5\""
      << soft.str() << "/></body>\n"
      << "<body name=\"dummy_arm\"><geom name=\"dummy_arm_geom\" type=\"capsule\" fromto=\"0 0 -0.02 0 0 -0.30\" "
         "size=\"0.05\" "
         "mass=\"2\""
      << soft.str() << "/></body>\n</body>\n";
  }
}

}  // namespace

std::string buildMjcf(const Scenario& s, const MjcfOptions& options) {
  const double rate = s.controller.physics_rate_hz;
  requirePositive(rate, "physics rate");
  const RobotParams& rp = s.robot_params;
  const ModelErrors& e = options.errors;
  requirePositive(rp.gripper_mass_kg, "gripper mass");
  std::ostringstream o;
  o.imbue(std::locale::classic());
  o.precision(17);
  o << "<mujoco model=\"cep-lwr4-twin\">\n<compiler angle=\"radian\"/>\n"
    << "<option timestep=\"" << 1.0 / rate << "\" integrator=\"Euler\" gravity=\"0 0 -9.81\" cone=\"pyramidal\"/>\n"
    << "<worldbody>\n";
  o << "<geom name=\"base_geom\" type=\"cylinder\" pos=\"0 0 0.03\" size=\"0.09 0.03\" contype=\"0\" "
       "conaffinity=\"0\"/>\n";
  for (std::size_t i = 0; i < kJointCount; ++i) {
    const LinkGeometry& g = kArmLinks[i];
    const double mass = rp.link_mass_kg[i] * e.link_mass_scale[i];
    requirePositive(mass, "link mass");
    const double z_parent = i == 0 ? 0.0 : kArmLinks[i - 1].next_z_m;
    const int n = static_cast<int>(i) + 1;
    o << "<body name=\"link" << n << "\" pos=\"0 0 " << z_parent << "\">\n"
      << "<joint name=\"j" << n << "\" type=\"hinge\" axis=\"" << (g.axis == JointAxis::kZ ? "0 0 1" : "0 1 0") << "\" limited=\"true\" range=\""
      << -kJointLimitRad[i] << ' ' << kJointLimitRad[i] << "\" armature=\"" << kArmature[i] << "\" damping=\""
      << kJointDamping[i] << "\"/>\n";
    const Vec3& dc = e.link_com_offset_m[i];
    const double len = std::max(g.capsule_z1_m - g.capsule_z0_m, 0.06);
    writeInertial(o, mass, dc[0], dc[1], 0.5 * (g.capsule_z0_m + g.capsule_z1_m) + dc[2], g.radius_m, len);
    o << "<geom name=\"link" << n << "_geom\" type=\"capsule\" fromto=\"0 0 " << g.capsule_z0_m << " 0 0 " << g.capsule_z1_m
      << "\" size=\"" << g.radius_m << "\" mass=\"0\" contype=\"1\" conaffinity=\"2\" condim=\"4\"/>\n";
  }
  // Gripper on the flange; the F/T sensor measures between link7 and the gripper.
  const Vec3& dc = e.payload_com_offset_m;
  o << "<body name=\"gripper\" pos=\"0 0 " << kArmLinks[kJointCount - 1].next_z_m << "\">\n";
  writeInertial(o, rp.gripper_mass_kg * e.payload_mass_scale, dc[0], dc[1], 0.5 * kGripperLengthM + dc[2], kGripperRadiusM,
                kGripperLengthM);
  o << "<site name=\"ft_site\" pos=\"0 0 0\" size=\"0.01\"/>\n"
    << "<geom name=\"gripper_geom\" type=\"capsule\" fromto=\"0 0 " << kGripperCapsuleInsetM << " 0 0 "
    << kGripperLengthM - kGripperCapsuleInsetM << "\" size=\""
    << kGripperRadiusM << "\" mass=\"0\" contype=\"1\" conaffinity=\"2\" condim=\"4\"/>\n";
  writeTool(o, s, e, options.with_world);
  o << "</body>\n";
  for (std::size_t i = 0; i < kJointCount; ++i) o << "</body>\n";
  if (options.with_world) writeWorld(o, s);
  o << "</worldbody>\n<actuator>\n";
  for (std::size_t i = 0; i < kJointCount; ++i) {
    o << "<motor name=\"m" << i + 1 << "\" joint=\"j" << i + 1 << "\" gear=\"1\" ctrllimited=\"true\" ctrlrange=\""
      << -kTorqueLimitNm[i] << ' ' << kTorqueLimitNm[i] << "\"/>\n";
  }
  o << "</actuator>\n<sensor>\n<force name=\"ft_force\" site=\"ft_site\"/>\n<torque name=\"ft_torque\" "
       "site=\"ft_site\"/>\n"
    << "</sensor>\n</mujoco>\n";
  return o.str();
}

namespace {

// MuJoCo's default error handler prints and exits the process; this one throws, so an error
// inside MuJoCo reaches the caller as a ModelError (the twin that hit it is discarded).
[[noreturn]] void throwMujocoError(const char* message) {
  throw ModelError(std::string("MuJoCo: ") + (message != nullptr ? message : "unknown error"));
}

}  // namespace

void installMujocoErrorHandler() {
  static std::once_flag once;
  std::call_once(once, [] { mju_user_error = throwMujocoError; });
}

mjModel_* compileMjcf(const std::string& xml) {
  installMujocoErrorHandler();
  // MuJoCo 2.2 does not promise that its XML compiler is reentrant; datasets build twins
  // on several threads, so compilation is serialised here (stepping is per mjData, safe).
  static std::mutex compile_mutex;
  const std::lock_guard<std::mutex> lock(compile_mutex);
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  struct VfsRelease {
    mjVFS* vfs;
    ~VfsRelease() { mj_deleteVFS(vfs); }
  } release{vfs.get()};
  const char* name = "cep_twin.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), name, static_cast<int>(xml.size())) != 0) {
    throw ModelError("MuJoCo: cannot create the in-memory MJCF file");
  }
  const int idx = mj_findFileVFS(vfs.get(), name);
  std::memcpy(vfs->filedata[idx], xml.data(), xml.size());
  char error[1000] = "";
  mjModel* m = mj_loadXML(name, vfs.get(), error, sizeof(error));
  if (m == nullptr) throw ModelError(std::string("MuJoCo rejected the MJCF: ") + error);
  return m;
}

}  // namespace cep::sim
