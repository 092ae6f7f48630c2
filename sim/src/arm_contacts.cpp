#include "arm_contacts.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include "cep/core/error.hpp"
#include "cep/core/number_format.hpp"

namespace cep::sim {

std::string mujocoName(const mjModel* m, int type, int id) {
  const char* name = mj_id2name(m, type, id);
  return name != nullptr ? name : "";
}

std::vector<GeomOwner> geomOwners(const mjModel* m) {
  std::vector<GeomOwner> owners(static_cast<std::size_t>(m->ngeom), GeomOwner::kOther);
  for (int g = 0; g < m->ngeom; ++g) {
    const std::string body = mujocoName(m, mjOBJ_BODY, m->geom_bodyid[g]);
    GeomOwner& o = owners[static_cast<std::size_t>(g)];
    if (body.rfind("link", 0) == 0 || body == "gripper" || body.rfind("tool", 0) == 0) {
      o = GeomOwner::kRobot;
    } else if (body == "table" || body.rfind("box_", 0) == 0) {
      o = GeomOwner::kTask;
    } else if (body.rfind("dummy", 0) == 0) {
      o = GeomOwner::kDummy;
    }
  }
  return owners;
}

std::vector<GeomGap> armWorldGaps(const mjData* d, const std::vector<GeomOwner>& owners) {
  std::map<std::pair<int, int>, double> closest;
  for (int c = 0; c < d->ncon; ++c) {
    const mjContact& con = d->contact[c];
    const GeomOwner o1 = owners[static_cast<std::size_t>(con.geom1)];
    const GeomOwner o2 = owners[static_cast<std::size_t>(con.geom2)];
    if ((o1 == GeomOwner::kRobot) == (o2 == GeomOwner::kRobot)) continue;
    if (o1 == GeomOwner::kOther || o2 == GeomOwner::kOther) continue;
    const std::pair<int, int> key =
        o1 == GeomOwner::kRobot ? std::pair{con.geom1, con.geom2} : std::pair{con.geom2, con.geom1};
    const auto [it, fresh] = closest.emplace(key, con.dist);
    if (!fresh) it->second = std::min(it->second, static_cast<double>(con.dist));
  }
  std::vector<GeomGap> gaps;
  for (const auto& [key, dist] : closest) gaps.push_back({key.first, key.second, dist});
  return gaps;
}

void refuseDummyOverlap(const mjModel* m, const mjData* d, const std::vector<GeomOwner>& owners) {
  const GeomGap* deepest = nullptr;
  const std::vector<GeomGap> gaps = armWorldGaps(d, owners);
  for (const GeomGap& g : gaps) {
    if (owners[static_cast<std::size_t>(g.world_geom)] != GeomOwner::kDummy || !(g.distance_m < 0.0)) continue;
    if (deepest == nullptr || g.distance_m < deepest->distance_m) deepest = &g;
  }
  if (deepest == nullptr) return;
  const std::string dummy_body = mujocoName(m, mjOBJ_BODY, m->geom_bodyid[deepest->world_geom]);
  const std::string arm_body = mujocoName(m, mjOBJ_BODY, m->geom_bodyid[deepest->arm_geom]);
  const double depth_mm = std::round(-deepest->distance_m * 1e5) / 100.0;
  throw InvalidArgument("twin: /dummy: the dummy overlaps the arm at t = 0: its " +
                        dummy_body.substr(dummy_body.find('_') + 1) + " (body " + dummy_body + ", geom " +
                        mujocoName(m, mjOBJ_GEOM, deepest->world_geom) + ") is " + toShortest(depth_mm) +
                        " mm inside " + arm_body + " (geom " + mujocoName(m, mjOBJ_GEOM, deepest->arm_geom) +
                        "); move /dummy/pos_m or the first waypoint so that they do not touch at the start "
                        "(`cep-sim pose clearance` lists the distances)");
}

}  // namespace cep::sim
