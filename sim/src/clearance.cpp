#include "cep/sim/clearance.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <utility>

#include "arm_contacts.hpp"
#include "cep/core/error.hpp"
#include "cep/core/number_format.hpp"
#include "cep/sim/mjcf_builder.hpp"
#include "cep/sim/trajectory.hpp"

namespace cep::sim {
namespace {

// Room for every arm-world pair within a wide margin (MuJoCo 2.2 sizes its contact list at compile time).
constexpr const char* kContactRoom = "<size nconmax=\"2000\"/>\n";

// The scenario's model with every geom's detection margin widened to the range, so that
// mj_collision reports the distance of every pair closer than that.
class ClearanceProbe {
 public:
  ClearanceProbe(const Scenario& s, double range_m) {
    if (!(range_m > 0.0) || !std::isfinite(range_m)) {
      throw InvalidArgument("clearance: the range must be positive and finite, got " + toShortest(range_m));
    }
    std::string xml = buildMjcf(s);
    const std::string compiler = "<compiler angle=\"radian\"/>\n";
    const std::size_t at = xml.find(compiler);
    if (at == std::string::npos) throw Error("clearance: the arm's MJCF has no <compiler> element to size contacts after");
    xml.insert(at + compiler.size(), kContactRoom);
    model_.reset(compileMjcf(xml));
    data_.reset(mj_makeData(model_.get()));
    if (!data_) throw ModelError("MuJoCo could not allocate its data");
    for (int g = 0; g < model_->ngeom; ++g) model_->geom_margin[g] = range_m;
    owners_ = geomOwners(model_.get());
  }

  // The closest geom pair of every (arm body, world body) pair at joint angles q.
  std::vector<BodyClearance> at(const Joints& q) {
    for (double v : q)
      if (!std::isfinite(v)) throw InvalidArgument("clearance: the joint angles must be finite");
    const mjModel* m = model_.get();
    mjData* d = data_.get();
    for (std::size_t i = 0; i < kJointCount; ++i) d->qpos[i] = q[i];
    mj_kinematics(m, d);
    mj_collision(m, d);
    std::map<std::pair<int, int>, BodyClearance> by_body;
    for (const GeomGap& g : armWorldGaps(d, owners_)) {
      const std::pair<int, int> key{m->geom_bodyid[g.arm_geom], m->geom_bodyid[g.world_geom]};
      const auto it = by_body.find(key);
      if (it != by_body.end() && it->second.distance_m <= g.distance_m) continue;
      by_body[key] = {mujocoName(m, mjOBJ_BODY, key.first),
                      mujocoName(m, mjOBJ_BODY, key.second),
                      mujocoName(m, mjOBJ_GEOM, g.arm_geom),
                      mujocoName(m, mjOBJ_GEOM, g.world_geom),
                      g.distance_m,
                      0.0};
    }
    std::vector<BodyClearance> out;
    for (auto& [key, c] : by_body) out.push_back(std::move(c));
    return out;
  }

 private:
  struct ModelDeleter {
    void operator()(mjModel* m) const noexcept { mj_deleteModel(m); }
  };
  struct DataDeleter {
    void operator()(mjData* d) const noexcept { mj_deleteData(d); }
  };
  std::unique_ptr<mjModel, ModelDeleter> model_;
  std::unique_ptr<mjData, DataDeleter> data_;
  std::vector<GeomOwner> owners_;
};

void sortByDistance(std::vector<BodyClearance>& v) {
  std::stable_sort(v.begin(), v.end(),
                   [](const BodyClearance& a, const BodyClearance& b) { return a.distance_m < b.distance_m; });
}

}  // namespace

std::vector<BodyClearance> armClearance(const Scenario& scenario, const Joints& q, double range_m) {
  ClearanceProbe probe(scenario, range_m);
  std::vector<BodyClearance> out = probe.at(q);
  sortByDistance(out);
  return out;
}

std::vector<BodyClearance> trajectoryClearance(const Scenario& scenario, double step_s, double range_m) {
  if (!(step_s > 0.0) || !std::isfinite(step_s)) {
    throw InvalidArgument("clearance: the time step must be positive and finite, got " + toShortest(step_s));
  }
  ClearanceProbe probe(scenario, range_m);
  const Trajectory traj(scenario.trajectory);
  std::map<std::pair<std::string, std::string>, BodyClearance> closest;
  const auto steps = static_cast<long>(std::ceil(scenario.duration_s / step_s - 1e-9));
  for (long k = 0; k <= steps; ++k) {
    const double t = std::min(static_cast<double>(k) * step_s, scenario.duration_s);
    for (BodyClearance& c : probe.at(traj.at(t).q)) {
      c.t_s = t;
      const std::pair<std::string, std::string> key{c.arm_body, c.world_body};
      const auto it = closest.find(key);
      if (it == closest.end() || c.distance_m < it->second.distance_m) closest[key] = c;
    }
  }
  std::vector<BodyClearance> out;
  for (auto& [key, c] : closest) out.push_back(std::move(c));
  sortByDistance(out);
  return out;
}

}  // namespace cep::sim
