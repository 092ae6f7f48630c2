#include "cep/sim/dataset.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "cep/core/error.hpp"
#include "dataset_plan.hpp"

namespace cep::sim {
namespace planning {

Scenario base(const std::string& name, const std::string& task, RecordingKind kind, std::uint64_t seed) {
  Scenario s;
  s.name = name;
  s.task = task;
  s.kind = kind;
  s.seed = seed;
  return s;
}

void finish(Scenario& s, const Path& p, double tail) {
  s.trajectory = p.waypoints();
  s.duration_s = std::ceil((p.now() + tail) * 10.0) / 10.0;
}

// A free-air reference of a contact scenario: same trajectory, no dummy, no boxes, no hand
// forces, the table lowered out of reach; another seed (another run of the same robot).
Plan referenceOf(const Plan& p, std::uint64_t seed) {
  Plan r;
  r.s = p.s;
  r.s.name = p.s.name + "_ref";
  r.s.kind = RecordingKind::kFreeAir;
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
  r.s.kind = RecordingKind::kTaskContact;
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

}  // namespace planning

namespace {

using planning::Interval;
using planning::Plan;

std::vector<Plan> plan(DatasetKind kind, const DatasetOptions& options) {
  if (!(options.duration_scale > 0.0) || !(options.duration_scale <= 1.0)) {
    throw InvalidArgument("dataset: duration_scale must be in (0, 1], got " + std::to_string(options.duration_scale));
  }
  std::vector<Plan> all;
  if (kind == DatasetKind::kPaper) {
    planning::paperSet(options.seed, all);
  } else {
    planning::paintingSet(options.seed, all);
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

// Splits by recording; a generated reference follows its recording.
std::vector<DatasetRecording> toRecordings(const std::vector<Plan>& plans) {
  std::map<RecordingKind, std::size_t> seen;
  std::map<std::string, Split> split_of;
  std::set<std::string> references;
  for (const Plan& p : plans)
    if (!p.s.reference.empty()) references.insert(p.s.reference);
  std::vector<DatasetRecording> out;
  for (const Plan& p : plans) {
    DatasetRecording r;
    r.scenario = p.s;
    r.group = p.group;
    r.contacts = countEpisodes(p.contacts, p.s.duration_s);
    if (references.count(p.s.name) != 0) r.scenario.role = kReferenceRole;
    if (p.ref_of.empty()) {
      // Counting per kind (continuing across its groups, e.g. press, slide, push) with the
      // pattern TSTS STST TSTS ...: every kind is split half/half (every block of 4 is 2/2), and
      // variants that cycle with period 2 or 4 (painting trials) land on both sides.
      const std::size_t n = seen[p.s.kind]++;
      r.split = (n + n / 4) % 2 == 0 ? Split::kTrain : Split::kTest;
      split_of[p.s.name] = r.split;
    } else {
      r.split = split_of.count(p.ref_of) != 0 ? split_of[p.ref_of] : Split::kTrain;
    }
    out.push_back(std::move(r));
  }
  return out;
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

}  // namespace cep::sim
