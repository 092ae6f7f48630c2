#include "cep/sim/twin.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/number_format.hpp"
#include "cep/sim/arm_geometry.hpp"
#include "cep/sim/mjcf_builder.hpp"
#include "cep/sim/sensing.hpp"
#include "cep/sim/trajectory.hpp"
#include "arm_contacts.hpp"

namespace cep::sim {
namespace {

struct ModelDeleter {
  void operator()(mjModel* m) const noexcept { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const noexcept { mj_deleteData(d); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

int requireId(const mjModel* m, int type, const std::string& name) {
  const int id = mj_name2id(m, type, name.c_str());
  if (id < 0) throw ModelError("twin model lacks '" + name + "'");
  return id;
}


Vec3 unitRandom(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vec3 v{n(rng), n(rng), n(rng)};
  const double norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  for (double& x : v) x = norm > 0 ? x / norm : 0.0;
  return v;
}

double randomSign(std::mt19937_64& rng) {
  return (rng() & 1U) != 0 ? 1.0 : -1.0;
}

}  // namespace

struct Twin::Impl {
  Scenario s;
  Trajectory trajectory;
  std::mt19937_64 rng;
  std::normal_distribution<double> normal{0.0, 1.0};
  ModelPtr plant_model, est_model;
  DataPtr plant, est;
  ReactionGovernor governor;
  LowPass<kJointCount> tau_filter;
  LowPass<kWrenchDim> ft_filter;
  int steps_per_sample = 1;
  double dt = 0.001;
  double sample_dt = 0.002;
  std::vector<GeomOwner> geom_owner;
  std::vector<int> interaction_body;
  int ft_site = -1, tip_site = -1, ft_force_adr = -1, ft_torque_adr = -1;
  double payload_mass_id = 0.0;  // identified gripper + tool mass [kg]
  Vec3 payload_com_id{};         // identified COM in the sensor frame [m]
  Vec3 ft_bias{};                // drifting force bias [N]
  std::array<double, 4> last_quat{1, 0, 0, 0};
  GroundTruth truth;
  long frame_count = 0;
  long frame_total = 0;  // frames in the scenario's duration
  // Event bookkeeping.
  int event_count = 0;
  int current_event = 0;
  bool in_event = false;
  double last_active_t = -1e9;
  double collision_start_t = -1.0;  // < 0: this event has had no collision
  // Per-step ground-truth inputs of the last step.
  Vec3 contact_force_world{};
  double hand_force_n = 0.0;
  bool touch_task = false, touch_dummy = false;

  explicit Impl(const Scenario& scenario)
      : s(scenario),
        trajectory(scenario.trajectory),
        rng(scenario.seed),
        tau_filter(scenario.sensing.tau_filter_hz, 1.0 / scenario.controller.physics_rate_hz),
        ft_filter(scenario.sensing.ft_filter_hz, 1.0 / scenario.controller.physics_rate_hz) {
    setRates();
    const ModelErrors errors = drawModelErrors();
    compileModels(errors);
    findModelIds();
    identifyPayload(errors);
    ft_bias = s.sensing.ft_force_bias_n;
    const JointState start = trajectory.at(0.0);
    const mjModel* m = plant_model.get();
    for (std::size_t i = 0; i < kJointCount; ++i) plant->qpos[i] = start.q[i];
    mj_forward(m, plant.get());
    // A dummy inside the arm at the start would push it apart with kilonewtons from the first
    // frame: a placing mistake, not a collision.
    refuseDummyOverlap(m, plant.get(), geom_owner);
  }

  void setRates() {
    const double rate = s.controller.physics_rate_hz;
    const double srate = s.sensing.sample_rate_hz;
    if (!(rate > 0.0) || !(srate > 0.0) || !std::isfinite(rate) || !std::isfinite(srate)) {
      throw InvalidArgument("twin: physics and sample rates must be positive");
    }
    const double ratio = rate / srate;
    steps_per_sample = static_cast<int>(std::lround(ratio));
    if (steps_per_sample < 1 || std::abs(ratio - steps_per_sample) > 1e-9) {
      throw InvalidArgument("twin: controller.physics_rate_hz must be an integer multiple of sensing.sample_rate_hz");
    }
    if (!(s.duration_s > 0.0) || !std::isfinite(s.duration_s))
      throw InvalidArgument("twin: duration_s must be positive");
    dt = 1.0 / rate;
    sample_dt = dt * steps_per_sample;
    frame_total = std::lround(s.duration_s / sample_dt);
  }

  // The controller's and estimator's own model: per-seed mass errors, COM offsets, and the
  // imperfectly identified payload (gripper + tool), which the wrist sensor compensation shares.
  // With a model_seed they come from their own generator; without, from the run's generator,
  // before any other draw of the run.
  ModelErrors drawModelErrors() {
    ModelErrors e;
    std::mt19937_64 model_rng(s.model_seed);
    std::mt19937_64& mrng = s.model_seed != 0 ? model_rng : rng;
    for (std::size_t i = 0; i < kJointCount; ++i) {
      e.link_mass_scale[i] = 1.0 + randomSign(mrng) * s.sensing.model_mass_error;
      const Vec3 dir = unitRandom(mrng);
      for (int k = 0; k < 3; ++k) e.link_com_offset_m[i][k] = dir[k] * s.sensing.model_com_error_m;
    }
    e.payload_mass_scale = 1.0 + randomSign(mrng) * s.sensing.tool_mass_error;
    const Vec3 payload_dir = unitRandom(mrng);
    for (int k = 0; k < 3; ++k) e.payload_com_offset_m[k] = payload_dir[k] * s.sensing.tool_com_error_m;
    return e;
  }

  void compileModels(const ModelErrors& errors) {
    MjcfOptions est_options;
    est_options.with_world = false;
    est_options.errors = errors;
    plant_model.reset(compileMjcf(buildMjcf(s)));
    est_model.reset(compileMjcf(buildMjcf(s, est_options)));
    plant.reset(mj_makeData(plant_model.get()));
    est.reset(mj_makeData(est_model.get()));
    if (!plant || !est) throw ModelError("MuJoCo could not allocate its data");
  }

  void findModelIds() {
    const mjModel* m = plant_model.get();
    for (std::size_t i = 0; i < kJointCount; ++i) {
      const int j = requireId(m, mjOBJ_JOINT, "j" + std::to_string(i + 1));
      if (m->jnt_qposadr[j] != static_cast<int>(i) || m->jnt_dofadr[j] != static_cast<int>(i)) {
        throw ModelError("twin model: arm joints must come first");
      }
    }
    ft_site = requireId(m, mjOBJ_SITE, "ft_site");
    tip_site = requireId(m, mjOBJ_SITE, "tool_tip");
    ft_force_adr = m->sensor_adr[requireId(m, mjOBJ_SENSOR, "ft_force")];
    ft_torque_adr = m->sensor_adr[requireId(m, mjOBJ_SENSOR, "ft_torque")];
    // Who owns each geom: the arm (link1..7, gripper, tool and its roller), the task world, the dummy.
    geom_owner = geomOwners(m);
    for (std::size_t k = 0; k < s.interactions.size(); ++k) {
      const int b = mj_name2id(m, mjOBJ_BODY, s.interactions[k].body.c_str());
      if (b < 0) {
        throw InvalidArgument("twin: /interactions/" + std::to_string(k) + "/body: the model has no body '" +
                              s.interactions[k].body + "'");
      }
      interaction_body.push_back(b);
    }
  }

  // Identified payload as the wrist sensor's compensation knows it (sensor frame = gripper frame).
  void identifyPayload(const ModelErrors& e) {
    const double mg = s.robot_params.gripper_mass_kg;
    const bool has_tool = s.robot_params.tool.kind != ToolKind::kNone;
    const double mt = has_tool ? s.robot_params.tool.mass_kg : 0.0;
    const Vec3 cg{0.0, 0.0, 0.5 * kGripperLengthM};
    for (std::size_t k = 0; k < 3; ++k) {
      payload_com_id[k] = (mg * cg[k] + mt * s.robot_params.tool.com_m[k]) / (mg + mt) + e.payload_com_offset_m[k];
    }
    payload_mass_id = (mg + mt) * e.payload_mass_scale;
  }

  // One control and physics cycle.
  void physicsStep() {
    mjData* d = plant.get();
    mjData* ed = est.get();
    mj_step1(plant_model.get(), d);
    Joints q{}, qd{};
    for (std::size_t i = 0; i < kJointCount; ++i) {
      q[i] = d->qpos[i];
      qd[i] = d->qvel[i];
      ed->qpos[i] = q[i];
      ed->qvel[i] = qd[i];
    }
    mj_fwdPosition(est_model.get(), ed);
    mj_fwdVelocity(est_model.get(), ed);
    const Joints tau = controlTorque(q, qd);
    // Unmodelled joint friction acts in the plant only.
    const SensingParams& sp = s.sensing;
    for (std::size_t i = 0; i < kJointCount; ++i) {
      d->ctrl[i] = tau[i];
      d->qfrc_applied[i] = -(sp.friction_coulomb_nm[i] * std::tanh(qd[i] / 0.01) + sp.friction_viscous_nms[i] * qd[i]);
    }
    applyHandForces();
    mj_step2(plant_model.get(), d);
    estimateTauExt(tau, qd);
    measureWrench();
    collectContacts();
  }

  // The joint impedance controller's torque from the estimator's model at state (q, qd).
  Joints controlTorque(const Joints& q, const Joints& qd) {
    const mjModel* em = est_model.get();
    mjData* ed = est.get();
    const JointState js = trajectory.at(governor.trajectoryTime());
    const JointTarget target = governor.step({js.q, js.qd, js.qdd}, q, qd, dt);
    Joints ff{}, mdiag{}, stiffness{};
    mj_mulM(em, ed, ff.data(), target.qdd.data());
    for (std::size_t i = 0; i < kJointCount; ++i) {
      ff[i] += ed->qfrc_bias[i];
      mdiag[i] = ed->qM[em->dof_Madr[i]];
      stiffness[i] = s.controller.stiffness_nm_per_rad[i] * governor.stiffnessScale();
    }
    // Holding brakes with (at least) critical damping, as a stop should not ring.
    const double zeta = governor.mode() == MotionMode::kTracking ? s.controller.damping_ratio
                                                                 : std::max(1.0, s.controller.damping_ratio);
    const Joints damping = impedanceDamping(stiffness, zeta, mdiag);
    return impedanceTorque(stiffness, damping, target.q, target.qd, q, qd, ff, kTorqueLimitNm);
  }

  // Hand forces at points of robot bodies, as force + torque at the body's COM.
  void applyHandForces() {
    const mjModel* m = plant_model.get();
    mjData* d = plant.get();
    mju_zero(d->xfrc_applied, 6 * m->nbody);
    hand_force_n = 0.0;
    for (std::size_t k = 0; k < s.interactions.size(); ++k) {
      const Vec3 f = interactionForce(s.interactions[k], d->time);
      const double mag = std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
      if (mag <= 0.0) continue;
      hand_force_n += mag;
      const int b = interaction_body[k];
      const mjtNum* xp = d->xpos + 3 * b;
      const mjtNum* xr = d->xmat + 9 * b;
      const mjtNum* com = d->xipos + 3 * b;
      const Vec3& pl = s.interactions[k].point_m;
      Vec3 r{};
      for (int a = 0; a < 3; ++a)
        r[a] = xp[a] + xr[3 * a] * pl[0] + xr[3 * a + 1] * pl[1] + xr[3 * a + 2] * pl[2] - com[a];
      mjtNum* x = d->xfrc_applied + 6 * b;
      x[0] += f[0];
      x[1] += f[1];
      x[2] += f[2];
      x[3] += r[1] * f[2] - r[2] * f[1];
      x[4] += r[2] * f[0] - r[0] * f[2];
      x[5] += r[0] * f[1] - r[1] * f[0];
    }
  }

  // tau_ext the way a real controller estimates it: measured joint torque minus the model's
  // dynamics, tau_ext = M~ qdd + c~ + g~ - passive~ - tau_m, qdd from the encoder velocities
  // (qd: those before the step).
  void estimateTauExt(const Joints& tau, const Joints& qd) {
    const mjData* d = plant.get();
    mjData* ed = est.get();
    Joints qdd{}, mqdd{}, residual{};
    for (std::size_t i = 0; i < kJointCount; ++i) qdd[i] = (d->qvel[i] - qd[i]) / dt;
    mj_mulM(est_model.get(), ed, mqdd.data(), qdd.data());
    for (std::size_t i = 0; i < kJointCount; ++i) {
      const double tau_measured = tau[i] + s.sensing.tau_noise_nm[i] * normal(rng);
      residual[i] = mqdd[i] + ed->qfrc_bias[i] - ed->qfrc_passive[i] - tau_measured;
    }
    tau_filter.update(residual);
  }

  // Wrist F/T: MuJoCo reports the force/torque the gripper receives from link7 in the sensor
  // frame; the environment's wrench on the payload is its negative minus the payload's gravity
  // (quasi-static). The compensation uses the identified payload.
  void measureWrench() {
    const mjData* d = plant.get();
    std::array<double, 9> r_sensor{};
    for (int a = 0; a < 9; ++a) r_sensor[static_cast<std::size_t>(a)] = d->site_xmat[9 * ft_site + a];
    const Wrench g_id = payloadGravityWrench(payload_mass_id, payload_com_id, r_sensor);
    Wrench w{};
    for (std::size_t a = 0; a < 3; ++a) {
      w[a] = -d->sensordata[ft_force_adr + static_cast<int>(a)] - g_id[a];
      w[a + 3] = -d->sensordata[ft_torque_adr + static_cast<int>(a)] - g_id[a + 3];
    }
    ft_filter.update(w);
  }

  // Robot–environment contacts of the last step: who touches, and the total force on the robot.
  void collectContacts() {
    const mjModel* m = plant_model.get();
    const mjData* d = plant.get();
    contact_force_world = {0, 0, 0};
    double task_n = 0.0, dummy_n = 0.0;
    for (int c = 0; c < d->ncon; ++c) {
      const mjContact& con = d->contact[c];
      const GeomOwner o1 = geom_owner[static_cast<std::size_t>(con.geom1)];
      const GeomOwner o2 = geom_owner[static_cast<std::size_t>(con.geom2)];
      if ((o1 == GeomOwner::kRobot) == (o2 == GeomOwner::kRobot)) continue;
      const GeomOwner other = o1 == GeomOwner::kRobot ? o2 : o1;
      mjtNum f[6];
      mj_contactForce(m, d, c, f);
      // f is in the contact frame (rows of con.frame), acting on geom2; make it the force on the robot.
      const double sign = o2 == GeomOwner::kRobot ? 1.0 : -1.0;
      for (int a = 0; a < 3; ++a) {
        contact_force_world[static_cast<std::size_t>(a)] +=
            sign * (con.frame[a] * f[0] + con.frame[3 + a] * f[1] + con.frame[6 + a] * f[2]);
      }
      if (other == GeomOwner::kDummy) dummy_n += f[0];
      if (other == GeomOwner::kTask) task_n += f[0];
    }
    touch_dummy = dummy_n > kContactActiveN;
    touch_task = task_n > kContactActiveN;
  }

  void updateTruth(double t) {
    const bool control = hand_force_n > 0.0;
    const bool active = touch_dummy || touch_task || control;
    const Vec3& f = contact_force_world;
    truth.contact_force_n = std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]) + hand_force_n;
    if (!active) {
      in_event = false;
      truth.label = ContactClass::kNone;
      truth.event = 0;
      return;
    }
    if (!in_event) {
      if (current_event == 0 || t - last_active_t > kEventGapS + 1e-9) {
        current_event = ++event_count;
        collision_start_t = -1.0;
      }
      in_event = true;
    }
    last_active_t = t;
    truth.event = current_event;
    if (touch_dummy && collision_start_t < 0.0) collision_start_t = t;
    if (collision_start_t >= 0.0) {
      truth.label =
          t - collision_start_t < kCollisionLabelS - 1e-9 ? std::optional(ContactClass::kCollision) : std::nullopt;
    } else {
      truth.label = control ? ContactClass::kControlContact : ContactClass::kTaskContact;
    }
  }

  Frame readFrame() {
    for (int k = 0; k < steps_per_sample; ++k) physicsStep();
    const mjModel* m = plant_model.get();
    mjData* d = plant.get();
    // MuJoCo resets the state itself when the accelerations blow up; report that as divergence.
    bool diverged = d->warning[mjWARN_BADQACC].number > 0 || d->warning[mjWARN_BADQVEL].number > 0 ||
                    d->warning[mjWARN_BADQPOS].number > 0;
    for (int i = 0; i < m->nq; ++i) diverged = diverged || !std::isfinite(d->qpos[i]);
    if (diverged) throw Error("twin: the simulation diverged at t = " + toShortest(d->time) + " s");
    mj_kinematics(m, d);
    Frame fr;
    fr.t = static_cast<double>(++frame_count) / s.sensing.sample_rate_hz;  // no accumulated rounding
    const SensingParams& sp = s.sensing;
    for (std::size_t a = 0; a < 3; ++a) fr.p[a] = d->site_xpos[3 * tip_site + static_cast<int>(a)];
    std::array<double, 9> r{};
    for (int a = 0; a < 9; ++a) r[static_cast<std::size_t>(a)] = d->site_xmat[9 * tip_site + a];
    fr.o = continuousQuaternion(r, last_quat);
    last_quat = fr.o;
    const Joints& tau = tau_filter.value();
    for (std::size_t i = 0; i < kJointCount; ++i) {
      fr.tau_ext[i] = tau[i] + sp.tau_bias_nm[i] + sp.tau_noise_nm[i] * normal(rng);
      fr.q[i] = d->qpos[i] + sp.q_noise_rad * normal(rng);
    }
    const double drift = sp.ft_bias_drift_n_per_s * std::sqrt(sample_dt);
    for (double& b : ft_bias) b += drift * normal(rng);
    const Wrench& w = ft_filter.value();
    for (std::size_t a = 0; a < 3; ++a) {
      fr.w[a] = w[a] + ft_bias[a] + sp.ft_force_noise_n * normal(rng);
      fr.w[a + 3] = w[a + 3] + sp.ft_torque_noise_nm * normal(rng);
    }
    updateTruth(fr.t);
    return fr;
  }
};

Twin::Twin(const Scenario& scenario) : impl_(std::make_unique<Impl>(scenario)) {}
Twin::~Twin() = default;

ChannelSet Twin::channels() const {
  return ChannelSet::all();
}
double Twin::sampleRateHz() const {
  return impl_->s.sensing.sample_rate_hz;
}
Frame Twin::readFrame() {
  return impl_->readFrame();
}

void Twin::apply(const ReactionCommand& command) {
  Joints q{};
  for (std::size_t i = 0; i < kJointCount; ++i) q[i] = impl_->plant->qpos[i];
  impl_->governor.apply(command, q);
}

bool Twin::running() const {
  return impl_->frame_count < impl_->frame_total;
}
std::optional<double> Twin::taskProgress() const {
  const double total = impl_->trajectory.duration();
  if (!(total > 0.0)) return std::nullopt;
  return std::clamp(impl_->governor.trajectoryTime() / total, 0.0, 1.0);
}
const GroundTruth& Twin::groundTruth() const noexcept {
  return impl_->truth;
}
const ReactionGovernor& Twin::governor() const noexcept {
  return impl_->governor;
}

Joints Twin::jointVelocity() const noexcept {
  Joints v{};
  for (std::size_t i = 0; i < kJointCount; ++i) v[i] = impl_->plant->qvel[i];
  return v;
}

Vec3 Twin::toolTipPosition() const noexcept {
  const mjtNum* p = impl_->plant->site_xpos + 3 * impl_->tip_site;
  return {p[0], p[1], p[2]};
}

void bridgeEventGaps(Recording& rec) {
  // The streaming ground truth keeps an event's id across contact gaps shorter than
  // kEventGapS but must write 0 while the gap is open; offline the gap is known to be
  // part of the event, so it gets the id (and the label, when both sides agree).
  std::size_t i = 0;
  const std::size_t n = rec.events.size();
  while (i < n) {
    if (rec.events[i] == 0 || i + 1 >= n || rec.events[i + 1] != 0) {
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    while (j < n && rec.events[j] == 0) ++j;
    if (j < n && rec.events[j] == rec.events[i]) {
      const bool same_label = rec.labels.empty() || rec.labels[i] == rec.labels[j];
      for (std::size_t k = i + 1; k < j; ++k) {
        rec.events[k] = rec.events[i];
        if (same_label && !rec.labels.empty()) rec.labels[k] = rec.labels[i];
      }
    }
    i = j;
  }
}

std::vector<ContactEpisode> contactEpisodes(const Recording& rec) {
  std::map<int, ContactEpisode> by_id;
  for (std::size_t i = 0; i < rec.events.size() && i < rec.frames.size(); ++i) {
    const int id = rec.events[i];
    if (id == 0) continue;
    const double t = rec.frames[i].t;
    auto [it, fresh] = by_id.try_emplace(id);
    ContactEpisode& e = it->second;
    if (fresh) {
      e.event = id;
      e.start_s = t;
    }
    e.end_s = t;
    if (i < rec.contact_force.size()) e.peak_force_n = std::max(e.peak_force_n, rec.contact_force[i]);
    if (i < rec.labels.size() && rec.labels[i] && *rec.labels[i] != ContactClass::kNone &&
        std::find(e.classes.begin(), e.classes.end(), *rec.labels[i]) == e.classes.end()) {
      e.classes.push_back(*rec.labels[i]);
    }
  }
  std::vector<ContactEpisode> out;
  for (auto& [id, e] : by_id) out.push_back(std::move(e));
  return out;
}

Recording runScenario(const Scenario& scenario) {
  Twin twin(scenario);
  Recording rec;
  rec.channels = twin.channels();
  const auto n = static_cast<std::size_t>(std::ceil(scenario.duration_s * twin.sampleRateHz()));
  rec.frames.reserve(n);
  rec.labels.reserve(n);
  rec.events.reserve(n);
  rec.contact_force.reserve(n);
  int contacts = 0;
  while (twin.running()) {
    rec.frames.push_back(twin.readFrame());
    const GroundTruth& gt = twin.groundTruth();
    rec.labels.push_back(gt.label);
    rec.events.push_back(gt.event);
    rec.contact_force.push_back(gt.contact_force_n);
    contacts = std::max(contacts, gt.event);
  }
  bridgeEventGaps(rec);
  rec.setMeta("robot", scenario.robot);
  rec.setMeta("task", scenario.task);
  rec.setMeta("kind", std::string(toString(scenario.kind)));
  rec.setMeta("sample_rate_hz", toShortest(twin.sampleRateHz()));
  rec.setMeta("contacts", std::to_string(contacts));
  // Events in which a person touches the robot (a control contact or a collision): the events a
  // reference run with the task's own contacts does not explain (DBM labelling).
  std::set<int> human;
  for (std::size_t i = 0; i < rec.events.size(); ++i) {
    if (rec.events[i] != 0 && rec.labels[i] &&
        (*rec.labels[i] == ContactClass::kControlContact || *rec.labels[i] == ContactClass::kCollision)) {
      human.insert(rec.events[i]);
    }
  }
  rec.setMeta("interactions", std::to_string(human.size()));
  if (!scenario.reference.empty()) rec.setMeta("reference", scenario.reference);
  rec.setMeta("seed", std::to_string(scenario.seed));
  rec.setMeta("duration_s", toShortest(scenario.duration_s));
  rec.setMeta("scenario", scenario.name);
  if (!scenario.role.empty()) rec.setMeta("role", scenario.role);
  return rec;
}

}  // namespace cep::sim
