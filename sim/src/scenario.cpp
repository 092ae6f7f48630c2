#include "cep/sim/scenario.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "cep/core/error.hpp"
#include "cep/core/json_unique.hpp"
#include "cep/core/name_rule.hpp"
#include "cep/core/number_format.hpp"
#include "cep/sim/trajectory.hpp"

namespace cep::sim {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;

constexpr std::array<std::string_view, 3> kToolKindNames{"none", "stylus", "roller"};
constexpr std::array<std::string_view, 2> kMountNames{"fixed", "spring"};
constexpr std::array<std::string_view, 4> kInteractionTypeNames{"push", "pull", "tap", "guide"};

constexpr double kMaxDurationS = 600.0;
constexpr double kDeg = std::numbers::pi / 180.0;
// Relative slack for sums of decimal inputs (e.g. 8.7 + 1.3 > 10 in binary).
constexpr double kSlack = 1e-9;

// ---------------------------------------------------------------------------------------
// Paths and messages

std::string escapePointer(std::string_view key) {
  std::string out;
  for (char c : key) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}

std::string child(const std::string& path, std::string_view key) {
  return path + "/" + escapePointer(key);
}
std::string child(const std::string& path, std::size_t index) {
  return path + "/" + std::to_string(index);
}


template <std::size_t N>
std::string joinNames(const std::array<std::string_view, N>& names) {
  std::string out;
  for (std::size_t i = 0; i < N; ++i) {
    if (i > 0) out += i + 1 == N ? " or " : ", ";
    out += names[i];
  }
  return out;
}

// "free_air, task_contact, control_contact, collision or mixed" (SPEC §3).
std::string kindNames() {
  std::array<std::string_view, kAllRecordingKinds.size()> names{};
  for (std::size_t i = 0; i < names.size(); ++i) names[i] = toString(kAllRecordingKinds[i]);
  return joinNames(names);
}

// Throws the one kind of error this file raises: "<source>: <JSON pointer>: <message>".
[[noreturn]] void throwAt(const std::string& source, const std::string& path, const std::string& message) {
  throw InvalidArgument(source + ": " + (path.empty() ? std::string("/") : path) + ": " + message);
}

std::size_t editDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string typeName(const json& j) {
  if (j.is_number()) return "a number";
  if (j.is_string()) return "a string";
  if (j.is_boolean()) return "a boolean";
  if (j.is_array()) return "an array";
  if (j.is_object()) return "an object";
  return "null";
}

// ---------------------------------------------------------------------------------------
// JSON -> Scenario: shapes and types (ranges are validateScenario's job)

class Reader {
 public:
  explicit Reader(const std::string& source) : source_(source) {}

  [[noreturn]] void fail(const std::string& path, const std::string& message) const { throwAt(source_, path, message); }

  void expectObject(const json& j, const std::string& path) const {
    if (!j.is_object()) fail(path, "must be an object, got " + typeName(j));
  }

  // Unknown keys are errors: a typo must not silently fall back to a default.
  void checkKeys(const json& obj, const std::string& path, std::initializer_list<std::string_view> allowed) const {
    for (const auto& item : obj.items()) {
      const std::string& key = item.key();
      if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
      std::string message = "unknown field";
      std::string_view best;
      std::size_t best_distance = std::max<std::size_t>(2, key.size() / 3) + 1;  // suggest only close matches
      for (std::string_view a : allowed) {
        const std::size_t d = editDistance(key, a);
        if (d < best_distance) best_distance = d, best = a;
      }
      if (!best.empty()) message += " (did you mean '" + std::string(best) + "'?)";
      message += "; allowed here: ";
      bool first = true;
      for (std::string_view a : allowed) {
        message += (first ? "" : ", ") + std::string(a);
        first = false;
      }
      fail(child(path, key), message);
    }
  }

  static const json* member(const json& obj, std::string_view key) {
    const auto it = obj.find(key);
    return it == obj.end() ? nullptr : &*it;
  }

  double number(const json& j, const std::string& path) const {
    if (!j.is_number()) fail(path, "must be a number, got " + typeName(j));
    return j.get<double>();
  }

  void read(const json& obj, std::string_view key, const std::string& path, double& out) const {
    if (const json* j = member(obj, key)) out = number(*j, child(path, key));
  }

  void read(const json& obj, std::string_view key, const std::string& path, bool& out) const {
    if (const json* j = member(obj, key)) {
      if (!j->is_boolean()) fail(child(path, key), "must be true or false, got " + typeName(*j));
      out = j->get<bool>();
    }
  }

  void read(const json& obj, std::string_view key, const std::string& path, std::string& out) const {
    if (const json* j = member(obj, key)) {
      if (!j->is_string()) fail(child(path, key), "must be a string, got " + typeName(*j));
      out = j->get<std::string>();
    }
  }

  void read(const json& obj, std::string_view key, const std::string& path, std::uint64_t& out) const {
    if (const json* j = member(obj, key)) {
      if (j->is_number_unsigned()) {
        out = j->get<std::uint64_t>();
      } else if (j->is_number_integer() && j->get<std::int64_t>() >= 0) {
        out = static_cast<std::uint64_t>(j->get<std::int64_t>());
      } else {
        fail(child(path, key),
             "must be an integer in [0, 18446744073709551615], got " + (j->is_number() ? j->dump() : typeName(*j)));
      }
    }
  }

  template <std::size_t N>
  void read(const json& obj, std::string_view key, const std::string& path, std::array<double, N>& out,
            const char* what) const {
    const json* j = member(obj, key);
    if (j == nullptr) return;
    const std::string p = child(path, key);
    if (!j->is_array() || j->size() != N) {
      fail(p, "must be an array of exactly " + std::to_string(N) + " numbers (" + what + "), got " +
                  (j->is_array() ? std::to_string(j->size()) + " element(s)" : typeName(*j)));
    }
    for (std::size_t i = 0; i < N; ++i) out[i] = number((*j)[i], child(p, i));
  }

  void readJoints(const json& obj, std::string_view key, const std::string& path, Joints& out) const {
    read(obj, key, path, out, "one per joint, joints 1 to 7");
  }
  void readVec3(const json& obj, std::string_view key, const std::string& path, Vec3& out) const {
    read(obj, key, path, out, "x, y, z");
  }

  template <typename Enum, std::size_t N>
  void readEnum(const json& obj, std::string_view key, const std::string& path,
                const std::array<std::string_view, N>& names, Enum& out) const {
    const json* j = member(obj, key);
    if (j == nullptr) return;
    const std::string p = child(path, key);
    if (!j->is_string()) fail(p, "must be one of " + joinNames(names) + ", got " + typeName(*j));
    const std::string value = j->get<std::string>();
    for (std::size_t i = 0; i < N; ++i) {
      if (names[i] == value) {
        out = static_cast<Enum>(i);
        return;
      }
    }
    fail(p, "must be one of " + joinNames(names) + ", got '" + value + "'");
  }

  // The recording kind by its SPEC §3 name.
  void readKind(const json& obj, std::string_view key, const std::string& path, RecordingKind& out) const {
    const json* j = member(obj, key);
    if (j == nullptr) return;
    const std::string p = child(path, key);
    if (!j->is_string()) fail(p, "must be one of " + kindNames() + ", got " + typeName(*j));
    const std::string value = j->get<std::string>();
    const std::optional<RecordingKind> kind = parseRecordingKind(value);
    if (!kind) fail(p, "must be one of " + kindNames() + ", got '" + quoteExcerpt(value) + "'");
    out = *kind;
  }

  template <typename T, typename F>
  void readList(const json& obj, std::string_view key, const std::string& path, std::vector<T>& out,
                F&& readItem) const {
    const json* j = member(obj, key);
    if (j == nullptr) return;
    const std::string p = child(path, key);
    if (!j->is_array()) fail(p, "must be an array, got " + typeName(*j));
    out.clear();
    for (std::size_t i = 0; i < j->size(); ++i) {
      const std::string ip = child(p, i);
      expectObject((*j)[i], ip);
      T item;
      readItem((*j)[i], ip, item);
      out.push_back(std::move(item));
    }
  }

  // Reads an optional nested object with the given keys.
  template <typename F>
  void readObject(const json& obj, std::string_view key, const std::string& path,
                  std::initializer_list<std::string_view> allowed, F&& readFields) const {
    const json* j = member(obj, key);
    if (j == nullptr) return;
    const std::string p = child(path, key);
    expectObject(*j, p);
    checkKeys(*j, p, allowed);
    readFields(*j, p);
  }

 private:
  const std::string& source_;
};

// `robot_params` and `controller`.
void readRobotAndController(const json& root, const Reader& r, Scenario& s) {
  r.readObject(
      root, "robot_params", "", {"link_mass_kg", "gripper_mass_kg", "tool"}, [&](const json& o, const std::string& p) {
        RobotParams& rp = s.robot_params;
        r.readJoints(o, "link_mass_kg", p, rp.link_mass_kg);
        r.read(o, "gripper_mass_kg", p, rp.gripper_mass_kg);
        r.readObject(o, "tool", p, {"kind", "mass_kg", "com_m", "length_m"}, [&](const json& t, const std::string& tp) {
          r.readEnum(t, "kind", tp, kToolKindNames, rp.tool.kind);
          r.read(t, "mass_kg", tp, rp.tool.mass_kg);
          r.readVec3(t, "com_m", tp, rp.tool.com_m);
          r.read(t, "length_m", tp, rp.tool.length_m);
        });
      });

  r.readObject(root, "controller", "", {"stiffness_nm_per_rad", "damping_ratio", "physics_rate_hz"},
               [&](const json& o, const std::string& p) {
                 r.readJoints(o, "stiffness_nm_per_rad", p, s.controller.stiffness_nm_per_rad);
                 r.read(o, "damping_ratio", p, s.controller.damping_ratio);
                 r.read(o, "physics_rate_hz", p, s.controller.physics_rate_hz);
               });
}

// `sensing`.
void readSensing(const json& root, const Reader& r, Scenario& s) {
  r.readObject(
      root, "sensing", "",
      {"sample_rate_hz", "tau_noise_nm", "tau_bias_nm", "model_mass_error", "model_com_error_m", "friction_coulomb_nm",
       "friction_viscous_nms", "tau_filter_hz", "q_noise_rad", "ft_force_noise_n", "ft_torque_noise_nm",
       "ft_force_bias_n", "ft_bias_drift_n_per_s", "tool_mass_error", "tool_com_error_m", "ft_filter_hz"},
      [&](const json& o, const std::string& p) {
        SensingParams& sp = s.sensing;
        r.read(o, "sample_rate_hz", p, sp.sample_rate_hz);
        r.readJoints(o, "tau_noise_nm", p, sp.tau_noise_nm);
        r.readJoints(o, "tau_bias_nm", p, sp.tau_bias_nm);
        r.read(o, "model_mass_error", p, sp.model_mass_error);
        r.read(o, "model_com_error_m", p, sp.model_com_error_m);
        r.readJoints(o, "friction_coulomb_nm", p, sp.friction_coulomb_nm);
        r.readJoints(o, "friction_viscous_nms", p, sp.friction_viscous_nms);
        r.read(o, "tau_filter_hz", p, sp.tau_filter_hz);
        r.read(o, "q_noise_rad", p, sp.q_noise_rad);
        r.read(o, "ft_force_noise_n", p, sp.ft_force_noise_n);
        r.read(o, "ft_torque_noise_nm", p, sp.ft_torque_noise_nm);
        r.readVec3(o, "ft_force_bias_n", p, sp.ft_force_bias_n);
        r.read(o, "ft_bias_drift_n_per_s", p, sp.ft_bias_drift_n_per_s);
        r.read(o, "tool_mass_error", p, sp.tool_mass_error);
        r.read(o, "tool_com_error_m", p, sp.tool_com_error_m);
        r.read(o, "ft_filter_hz", p, sp.ft_filter_hz);
      });
}

// `table`, `boxes` and `dummy`.
void readWorld(const json& root, const Reader& r, Scenario& s) {
  r.readObject(root, "table", "", {"enabled", "center_m", "half_size_m", "friction"},
               [&](const json& o, const std::string& p) {
                 r.read(o, "enabled", p, s.table.enabled);
                 r.readVec3(o, "center_m", p, s.table.center_m);
                 r.readVec3(o, "half_size_m", p, s.table.half_size_m);
                 r.read(o, "friction", p, s.table.friction);
               });

  r.readList(root, "boxes", "", s.boxes, [&](const json& o, const std::string& p, BoxSpec& b) {
    r.checkKeys(o, p, {"name", "pos_m", "half_size_m", "mass_kg", "friction"});
    r.read(o, "name", p, b.name);
    r.readVec3(o, "pos_m", p, b.pos_m);
    r.readVec3(o, "half_size_m", p, b.half_size_m);
    r.read(o, "mass_kg", p, b.mass_kg);
    r.read(o, "friction", p, b.friction);
  });

  r.readObject(root, "dummy", "",
               {"enabled", "pos_m", "yaw_rad", "mount", "spring_n_per_m", "spring_damping_ns_per_m",
                "tissue_stiffness_n_per_m", "tissue_damping_ratio"},
               [&](const json& o, const std::string& p) {
                 DummySpec& d = s.dummy;
                 r.read(o, "enabled", p, d.enabled);
                 r.readVec3(o, "pos_m", p, d.pos_m);
                 r.read(o, "yaw_rad", p, d.yaw_rad);
                 r.readEnum(o, "mount", p, kMountNames, d.mount);
                 r.read(o, "spring_n_per_m", p, d.spring_n_per_m);
                 r.read(o, "spring_damping_ns_per_m", p, d.spring_damping_ns_per_m);
                 r.read(o, "tissue_stiffness_n_per_m", p, d.tissue_stiffness_n_per_m);
                 r.read(o, "tissue_damping_ratio", p, d.tissue_damping_ratio);
               });
}

// `trajectory`.
void readTrajectory(const json& root, const Reader& r, Scenario& s) {
  r.readList(root, "trajectory", "", s.trajectory, [&](const json& o, const std::string& p, Waypoint& w) {
    r.checkKeys(o, p, {"t_s", "q_rad"});
    if (Reader::member(o, "t_s") == nullptr) r.fail(child(p, "t_s"), "is required");
    if (Reader::member(o, "q_rad") == nullptr) r.fail(child(p, "q_rad"), "is required");
    r.read(o, "t_s", p, w.t_s);
    r.readJoints(o, "q_rad", p, w.q_rad);
  });
}

// `interactions`.
void readInteractions(const json& root, const Reader& r, Scenario& s) {
  r.readList(root, "interactions", "", s.interactions, [&](const json& o, const std::string& p, Interaction& i) {
    r.checkKeys(o, p,
                {"type", "body", "point_m", "direction", "start_s", "rise_s", "duration_s", "peak_n", "turn_rad"});
    r.readEnum(o, "type", p, kInteractionTypeNames, i.type);
    r.read(o, "body", p, i.body);
    r.readVec3(o, "point_m", p, i.point_m);
    r.readVec3(o, "direction", p, i.direction);
    r.read(o, "start_s", p, i.start_s);
    r.read(o, "rise_s", p, i.rise_s);
    r.read(o, "duration_s", p, i.duration_s);
    r.read(o, "peak_n", p, i.peak_n);
    r.read(o, "turn_rad", p, i.turn_rad);
  });
}

Scenario fromJson(const json& root, const Reader& r) {
  Scenario s;
  r.expectObject(root, "");
  r.checkKeys(root, "",
              {"name", "robot", "task", "kind", "reference", "role", "description", "seed", "model_seed", "duration_s",
               "robot_params", "controller", "sensing", "trajectory", "table", "boxes", "dummy", "interactions"});
  r.read(root, "name", "", s.name);
  r.read(root, "robot", "", s.robot);
  r.read(root, "task", "", s.task);
  r.readKind(root, "kind", "", s.kind);
  r.read(root, "reference", "", s.reference);
  r.read(root, "role", "", s.role);
  r.read(root, "description", "", s.description);
  r.read(root, "seed", "", s.seed);
  r.read(root, "model_seed", "", s.model_seed);
  r.read(root, "duration_s", "", s.duration_s);
  readRobotAndController(root, r, s);
  readSensing(root, r, s);
  readTrajectory(root, r, s);
  readWorld(root, r, s);
  readInteractions(root, r, s);
  return s;
}

// Parses JSON text, rejecting duplicate keys (nlohmann keeps the last one silently) with the
// JSON pointer of the duplicate.
json parseText(std::string_view text, const std::string& source) {
  const auto pointer = [](const std::vector<JsonStep>& steps) {
    std::string p;
    for (const JsonStep& s : steps) p = s.in_array ? child(p, s.index) : child(p, s.key);
    return p;
  };
  std::vector<JsonStep> where;
  try {
    return parseJsonUniqueKeys(text, &where);
  } catch (const JsonDuplicateKey& e) {
    throwAt(source, pointer(e.path()), "duplicate key");
  } catch (const json::out_of_range& e) {
    // A number beyond double range (e.g. 1e400); `where` points at it.
    std::string what = e.what();
    if (const auto pos = what.find("] "); pos != std::string::npos) what = what.substr(pos + 2);
    throwAt(source, pointer(where), what);
  } catch (const json::parse_error& e) {
    // Report line and column of the byte the parser stopped at (e.byte is 1-based).
    std::size_t line = 1;
    std::size_t column = 1;
    const std::size_t end = std::min<std::size_t>(e.byte > 0 ? e.byte - 1 : 0, text.size());
    for (std::size_t i = 0; i < end; ++i) {
      if (text[i] == '\n')
        ++line, column = 1;
      else
        ++column;
    }
    std::string what = e.what();
    if (const auto pos = what.find(": "); pos != std::string::npos && what.rfind("[json.exception", 0) == 0) {
      what = what.substr(pos + 2);  // drop "[json.exception.parse_error.101] parse error at ...: "
    }
    throw InvalidArgument(source + ": line " + std::to_string(line) + ", column " + std::to_string(column) +
                          ": malformed JSON: " + what);
  }
}

// ---------------------------------------------------------------------------------------
// Validation: ranges and cross-field rules on the struct

struct Range {
  double lo;
  double hi;
  bool lo_open;
  bool hi_open;
  std::string_view unit;
};

constexpr Range closed(double lo, double hi, std::string_view unit = "") {
  return {lo, hi, false, false, unit};
}
constexpr Range leftOpen(double lo, double hi, std::string_view unit = "") {
  return {lo, hi, true, false, unit};
}

class Validator {
 public:
  explicit Validator(const std::string& source) : source_(source) {}

  [[noreturn]] void fail(const std::string& path, const std::string& message) const { throwAt(source_, path, message); }

  static std::string describe(const Range& r) {
    std::string out = (r.lo_open ? "(" : "[") + toShortest(r.lo) + ", " + toShortest(r.hi) + (r.hi_open ? ")" : "]");
    if (!r.unit.empty()) out += " " + std::string(r.unit);
    return out;
  }

  void check(const std::string& path, double v, const Range& r) const {
    const bool ok = std::isfinite(v) && (r.lo_open ? v > r.lo : v >= r.lo) && (r.hi_open ? v < r.hi : v <= r.hi);
    if (!ok) fail(path, "must be in " + describe(r) + ", got " + toShortest(v));
  }

  template <std::size_t N>
  void check(const std::string& path, const std::array<double, N>& v, const Range& r) const {
    for (std::size_t i = 0; i < N; ++i) check(child(path, i), v[i], r);
  }

  void checkText(const std::string& path, const std::string& v, bool allow_empty) const {
    if (!allow_empty && v.empty()) fail(path, "must not be empty");
    for (unsigned char c : v) {
      if (c < 0x20 || c == 0x7f) fail(path, "must not contain control characters (it is written to CSV metadata)");
    }
  }

  // The one name rule of cep::nameProblem, reported at the JSON path.
  void checkName(const std::string& path, const std::string& v, const char* why) const {
    const std::string problem = nameProblem(v);
    if (problem.empty()) return;
    fail(path, "must be 1 to " + std::to_string(kMaxNameLength) +
                   " characters of A-Z a-z 0-9 _ - . and not start with '.' or '-' (" + why + "), got '" +
                   quoteExcerpt(v) + "': " + problem);
  }

 private:
  const std::string& source_;
};

void validateTrajectory(const Scenario& s, const Validator& v) {
  const auto& wps = s.trajectory;
  if (wps.size() < 2) {
    v.fail("/trajectory",
           "needs at least 2 waypoints (a pose held is two equal waypoints), got " + std::to_string(wps.size()));
  }
  for (std::size_t i = 0; i < wps.size(); ++i) {
    const std::string p = child("/trajectory", i);
    const double t = wps[i].t_s;
    if (i == 0) {
      if (t != 0.0) v.fail(child(p, "t_s"), "the first waypoint must be at t = 0, got " + toShortest(t));
    } else {
      v.check(child(p, "t_s"), t, closed(0.0, kMaxDurationS, "s"));
      if (!(t > wps[i - 1].t_s)) {
        v.fail(child(p, "t_s"), "waypoint times must strictly increase: " + toShortest(t) + " s is not after " +
                                    toShortest(wps[i - 1].t_s) + " s of waypoint " + std::to_string(i - 1));
      }
    }
    for (std::size_t j = 0; j < kJointCount; ++j) {
      const double lim = kJointLimitRad[j];
      const double q = wps[i].q_rad[j];
      if (!std::isfinite(q) || std::abs(q) > lim) {
        v.fail(child(child(p, "q_rad"), j), "joint " + std::to_string(j + 1) + " must be in [" + toShortest(-lim) + ", " +
                                                toShortest(lim) + "] rad (±" + (j % 2 == 0 ? "170" : "120") + "°), got " +
                                                toShortest(q));
      }
    }
  }
  // Every segment is monotone per joint (trajectory.hpp), so the path stays inside the joint
  // limits once the waypoints do; the speed peaks inside a segment, so sample it densely.
  const Trajectory traj(wps);
  for (std::size_t k = 0; k + 1 < wps.size(); ++k) {
    constexpr int kSamples = 64;
    const double t0 = wps[k].t_s;
    const double h = wps[k + 1].t_s - t0;
    Joints peak{};
    for (int n = 1; n < kSamples; ++n) {
      const JointState st = traj.at(t0 + h * n / kSamples);
      for (std::size_t j = 0; j < kJointCount; ++j) peak[j] = std::max(peak[j], std::abs(st.qd[j]));
    }
    for (std::size_t j = 0; j < kJointCount; ++j) {
      if (peak[j] > kJointSpeedLimitRadPerS[j]) {
        v.fail(child(child("/trajectory", k + 1), "t_s"),
               "joint " + std::to_string(j + 1) + " would reach " + toShortest(std::round(peak[j] * 1000.0) / 1000.0) +
                   " rad/s between waypoints " + std::to_string(k) + " and " + std::to_string(k + 1) +
                   ", beyond the arm's limit of " + toShortest(std::round(kJointSpeedLimitRadPerS[j] * 1000.0) / 1000.0) +
                   " rad/s: give the segment more time");
      }
    }
  }
}

void validateInteraction(const Scenario& s, const Interaction& in, const std::string& p, const Validator& v) {
  if (static_cast<std::size_t>(in.type) >= kInteractionTypeNames.size()) {
    v.fail(child(p, "type"), "must be one of " + joinNames(kInteractionTypeNames));
  }
  if (std::find(kInteractionBodies.begin(), kInteractionBodies.end(), in.body) == kInteractionBodies.end()) {
    v.fail(child(p, "body"), "must be one of " + joinNames(kInteractionBodies) + ", got '" + in.body + "'");
  }
  if (in.body == "tool" && s.robot_params.tool.kind == ToolKind::kNone) {
    v.fail(child(p, "body"), "is 'tool' but /robot_params/tool/kind is none");
  }
  v.check(child(p, "point_m"), in.point_m, closed(-0.5, 0.5, "m"));
  const std::string dp = child(p, "direction");
  v.check(dp, in.direction, closed(-1e6, 1e6));
  if (!(std::hypot(in.direction[0], in.direction[1], in.direction[2]) > 1e-9)) {
    v.fail(dp, "must be a non-zero vector");
  }
  v.check(child(p, "start_s"), in.start_s, Range{0.0, s.duration_s, false, true, "s (before /duration_s)"});
  v.check(child(p, "peak_n"), in.peak_n, closed(0.0, 200.0, "N"));
  v.check(child(p, "turn_rad"), in.turn_rad, closed(-45.0 * kDeg, 45.0 * kDeg, "rad (±45°)"));
  const std::string durp = child(p, "duration_s");
  if (in.type == InteractionType::kTap) {
    v.check(durp, in.duration_s, closed(0.05, 0.2, "s (a tap)"));
    v.check(child(p, "rise_s"), in.rise_s, leftOpen(0.0, 60.0, "s (unused by a tap)"));
  } else {
    v.check(durp, in.duration_s, leftOpen(0.0, 60.0, "s"));
    v.check(child(p, "rise_s"), in.rise_s, leftOpen(0.0, 0.5 * in.duration_s, "s (at most half of duration_s)"));
  }
  if (in.start_s + in.duration_s > s.duration_s * (1.0 + kSlack)) {
    v.fail(durp, "the interaction ends at " + toShortest(in.start_s + in.duration_s) +
                     " s, after the end of the scenario (/duration_s = " + toShortest(s.duration_s) + " s)");
  }
}


// The top-level fields.
void validateHeader(const Scenario& s, const Validator& v) {
  v.checkName("/name", s.name, "it names files");
  v.checkText("/robot", s.robot, false);
  v.checkName("/task", s.task, "it keys the task's reference in the registry");
  if (toString(s.kind) == "unknown") v.fail("/kind", "must be one of " + kindNames());
  if (!s.reference.empty()) v.checkName("/reference", s.reference, "it names the reference recording");
  if (!s.role.empty() && s.role != kReferenceRole) {
    v.fail("/role", "must be \"" + std::string(kReferenceRole) +
                        "\" (the run its task's executions are compared with) or empty, got '" + quoteExcerpt(s.role) +
                        "'");
  }
  v.checkText("/description", s.description, true);
  v.check("/duration_s", s.duration_s, leftOpen(0.0, kMaxDurationS, "s"));
}

void validateRobot(const Scenario& s, const Validator& v) {
  const RobotParams& rp = s.robot_params;
  v.check("/robot_params/link_mass_kg", rp.link_mass_kg, leftOpen(0.0, 50.0, "kg"));
  v.check("/robot_params/gripper_mass_kg", rp.gripper_mass_kg, leftOpen(0.0, 50.0, "kg"));
  if (static_cast<std::size_t>(rp.tool.kind) >= kToolKindNames.size()) {
    v.fail("/robot_params/tool/kind", "must be one of " + joinNames(kToolKindNames));
  }
  v.check("/robot_params/tool/mass_kg", rp.tool.mass_kg,
          rp.tool.kind == ToolKind::kNone ? closed(0.0, 50.0, "kg") : leftOpen(0.0, 50.0, "kg"));
  v.check("/robot_params/tool/com_m", rp.tool.com_m, closed(-0.5, 0.5, "m"));
  // The tool starts at the end of the 0.07 m gripper and needs some length of its own.
  v.check("/robot_params/tool/length_m", rp.tool.length_m,
          rp.tool.kind == ToolKind::kNone ? closed(0.0, 0.5, "m") : Range{0.1, 0.5, true, false, "m"});
}

// `controller` and `sensing`, whose rates and filters depend on each other.
void validateControlAndSensing(const Scenario& s, const Validator& v) {
  const ControllerParams& c = s.controller;
  v.check("/controller/stiffness_nm_per_rad", c.stiffness_nm_per_rad, closed(0.0, 10000.0, "N·m/rad"));
  v.check("/controller/damping_ratio", c.damping_ratio, closed(0.0, 2.0));
  v.check("/controller/physics_rate_hz", c.physics_rate_hz, closed(1000.0, 10000.0, "Hz"));

  const SensingParams& sp = s.sensing;
  v.check("/sensing/sample_rate_hz", sp.sample_rate_hz,
          leftOpen(0.0, c.physics_rate_hz, "Hz (/controller/physics_rate_hz)"));
  const double ratio = c.physics_rate_hz / sp.sample_rate_hz;
  if (std::abs(ratio - std::round(ratio)) > kSlack * ratio) {
    v.fail("/sensing/sample_rate_hz", "/controller/physics_rate_hz (" + toShortest(c.physics_rate_hz) +
                                          " Hz) must be an integer multiple of it, got " + toShortest(sp.sample_rate_hz) +
                                          " Hz");
  }
  const double nyquist = 0.5 * c.physics_rate_hz;
  v.check("/sensing/tau_noise_nm", sp.tau_noise_nm, closed(0.0, 10.0, "N·m"));
  v.check("/sensing/tau_bias_nm", sp.tau_bias_nm, closed(-20.0, 20.0, "N·m"));
  v.check("/sensing/model_mass_error", sp.model_mass_error, closed(0.0, 0.5));
  v.check("/sensing/model_com_error_m", sp.model_com_error_m, closed(0.0, 0.1, "m"));
  v.check("/sensing/friction_coulomb_nm", sp.friction_coulomb_nm, closed(0.0, 20.0, "N·m"));
  v.check("/sensing/friction_viscous_nms", sp.friction_viscous_nms, closed(0.0, 20.0, "N·m·s/rad"));
  v.check("/sensing/tau_filter_hz", sp.tau_filter_hz, leftOpen(0.0, nyquist, "Hz (half the physics rate)"));
  v.check("/sensing/q_noise_rad", sp.q_noise_rad, closed(0.0, 0.01, "rad"));
  v.check("/sensing/ft_force_noise_n", sp.ft_force_noise_n, closed(0.0, 20.0, "N"));
  v.check("/sensing/ft_torque_noise_nm", sp.ft_torque_noise_nm, closed(0.0, 2.0, "N·m"));
  v.check("/sensing/ft_force_bias_n", sp.ft_force_bias_n, closed(-50.0, 50.0, "N"));
  v.check("/sensing/ft_bias_drift_n_per_s", sp.ft_bias_drift_n_per_s, closed(0.0, 5.0, "N/sqrt(s)"));
  v.check("/sensing/tool_mass_error", sp.tool_mass_error, closed(0.0, 0.5));
  v.check("/sensing/tool_com_error_m", sp.tool_com_error_m, closed(0.0, 0.1, "m"));
  v.check("/sensing/ft_filter_hz", sp.ft_filter_hz, leftOpen(0.0, nyquist, "Hz (half the physics rate)"));
}

// `table`, `boxes` and `dummy`.
void validateWorld(const Scenario& s, const Validator& v) {
  v.check("/table/center_m", s.table.center_m, closed(-2.0, 2.0, "m"));
  v.check("/table/half_size_m", s.table.half_size_m, leftOpen(0.0, 2.0, "m"));
  v.check("/table/friction", s.table.friction, closed(0.0, 2.0));

  std::set<std::string> box_names;
  for (std::size_t i = 0; i < s.boxes.size(); ++i) {
    const BoxSpec& b = s.boxes[i];
    const std::string p = child("/boxes", i);
    v.checkName(child(p, "name"), b.name, "it names the body in the model");
    if (!box_names.insert(b.name).second) v.fail(child(p, "name"), "duplicate box name '" + b.name + "'");
    v.check(child(p, "pos_m"), b.pos_m, closed(-2.0, 2.0, "m"));
    v.check(child(p, "half_size_m"), b.half_size_m, leftOpen(0.0, 0.5, "m"));
    v.check(child(p, "mass_kg"), b.mass_kg, leftOpen(0.0, 50.0, "kg"));
    v.check(child(p, "friction"), b.friction, closed(0.0, 2.0));
  }

  const DummySpec& d = s.dummy;
  v.check("/dummy/pos_m", d.pos_m, closed(-2.0, 2.0, "m"));
  v.check("/dummy/yaw_rad", d.yaw_rad, closed(-std::numbers::pi, std::numbers::pi, "rad"));
  if (static_cast<std::size_t>(d.mount) >= kMountNames.size()) {
    v.fail("/dummy/mount", "must be one of " + joinNames(kMountNames));
  }
  v.check("/dummy/spring_n_per_m", d.spring_n_per_m, leftOpen(0.0, 1e5, "N/m"));
  v.check("/dummy/spring_damping_ns_per_m", d.spring_damping_ns_per_m, closed(0.0, 1e4, "N·s/m"));
  v.check("/dummy/tissue_stiffness_n_per_m", d.tissue_stiffness_n_per_m, leftOpen(0.0, 1e6, "N/m"));
  v.check("/dummy/tissue_damping_ratio", d.tissue_damping_ratio, closed(0.0, 5.0));
}

}  // namespace

void validateScenario(const Scenario& s, const std::string& source) {
  const Validator v(source);
  validateHeader(s, v);
  validateRobot(s, v);
  validateControlAndSensing(s, v);
  validateTrajectory(s, v);
  validateWorld(s, v);
  for (std::size_t i = 0; i < s.interactions.size(); ++i) {
    validateInteraction(s, s.interactions[i], child("/interactions", i), v);
  }
}

Scenario parseScenario(std::string_view json_text, const std::string& source) {
  const json root = parseText(json_text, source);
  Scenario s = fromJson(root, Reader(source));
  validateScenario(s, source);
  for (Interaction& in : s.interactions) {
    // Leave an already unit vector untouched, so that parse(toJson(s)) == s bit for bit.
    const double norm = std::hypot(in.direction[0], in.direction[1], in.direction[2]);
    if (std::abs(norm - 1.0) > 1e-15) {
      for (double& x : in.direction) x /= norm;
    }
  }
  return s;
}

Scenario loadScenario(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InvalidArgument(path.string() + ": cannot open scenario file");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw InvalidArgument(path.string() + ": cannot read scenario file");
  return parseScenario(text.str(), path.string());
}

namespace {

// The JSON name of enum value e, "?" for a value outside the names.
template <std::size_t N, typename Enum>
std::string enumName(const std::array<std::string_view, N>& names, Enum e) {
  const auto i = static_cast<std::size_t>(e);
  return i < names.size() ? std::string(names[i]) : std::string("?");
}

ordered_json sensingJson(const SensingParams& sp) {
  return ordered_json{{"sample_rate_hz", sp.sample_rate_hz},
                              {"tau_noise_nm", sp.tau_noise_nm},
                              {"tau_bias_nm", sp.tau_bias_nm},
                              {"model_mass_error", sp.model_mass_error},
                              {"model_com_error_m", sp.model_com_error_m},
                              {"friction_coulomb_nm", sp.friction_coulomb_nm},
                              {"friction_viscous_nms", sp.friction_viscous_nms},
                              {"tau_filter_hz", sp.tau_filter_hz},
                              {"q_noise_rad", sp.q_noise_rad},
                              {"ft_force_noise_n", sp.ft_force_noise_n},
                              {"ft_torque_noise_nm", sp.ft_torque_noise_nm},
                              {"ft_force_bias_n", sp.ft_force_bias_n},
                              {"ft_bias_drift_n_per_s", sp.ft_bias_drift_n_per_s},
                              {"tool_mass_error", sp.tool_mass_error},
                              {"tool_com_error_m", sp.tool_com_error_m},
                              {"ft_filter_hz", sp.ft_filter_hz}};
}

// `table`, `boxes` and `dummy`.
void addWorldJson(const Scenario& s, ordered_json& j) {
  j["table"] = ordered_json{{"enabled", s.table.enabled},
                            {"center_m", s.table.center_m},
                            {"half_size_m", s.table.half_size_m},
                            {"friction", s.table.friction}};
  ordered_json boxes = ordered_json::array();
  for (const BoxSpec& b : s.boxes) {
    boxes.push_back(ordered_json{{"name", b.name},
                                 {"pos_m", b.pos_m},
                                 {"half_size_m", b.half_size_m},
                                 {"mass_kg", b.mass_kg},
                                 {"friction", b.friction}});
  }
  j["boxes"] = std::move(boxes);
  const DummySpec& d = s.dummy;
  j["dummy"] = ordered_json{{"enabled", d.enabled},
                            {"pos_m", d.pos_m},
                            {"yaw_rad", d.yaw_rad},
                            {"mount", enumName(kMountNames, d.mount)},
                            {"spring_n_per_m", d.spring_n_per_m},
                            {"spring_damping_ns_per_m", d.spring_damping_ns_per_m},
                            {"tissue_stiffness_n_per_m", d.tissue_stiffness_n_per_m},
                            {"tissue_damping_ratio", d.tissue_damping_ratio}};
}

}  // namespace

std::string toJson(const Scenario& s) {
  const ToolParams& tool = s.robot_params.tool;
  ordered_json j;
  j["name"] = s.name;
  j["robot"] = s.robot;
  j["task"] = s.task;
  j["kind"] = std::string(toString(s.kind));
  j["reference"] = s.reference;
  j["role"] = s.role;
  j["description"] = s.description;
  j["seed"] = s.seed;
  j["model_seed"] = s.model_seed;
  j["duration_s"] = s.duration_s;
  j["robot_params"] = ordered_json{{"link_mass_kg", s.robot_params.link_mass_kg},
                                   {"gripper_mass_kg", s.robot_params.gripper_mass_kg},
                                   {"tool", ordered_json{{"kind", enumName(kToolKindNames, tool.kind)},
                                                         {"mass_kg", tool.mass_kg},
                                                         {"com_m", tool.com_m},
                                                         {"length_m", tool.length_m}}}};
  j["controller"] = ordered_json{{"stiffness_nm_per_rad", s.controller.stiffness_nm_per_rad},
                                 {"damping_ratio", s.controller.damping_ratio},
                                 {"physics_rate_hz", s.controller.physics_rate_hz}};
  j["sensing"] = sensingJson(s.sensing);
  ordered_json traj = ordered_json::array();
  for (const Waypoint& w : s.trajectory) traj.push_back(ordered_json{{"t_s", w.t_s}, {"q_rad", w.q_rad}});
  j["trajectory"] = std::move(traj);
  addWorldJson(s, j);
  ordered_json inters = ordered_json::array();
  for (const Interaction& in : s.interactions) {
    inters.push_back(ordered_json{{"type", enumName(kInteractionTypeNames, in.type)},
                                  {"body", in.body},
                                  {"point_m", in.point_m},
                                  {"direction", in.direction},
                                  {"start_s", in.start_s},
                                  {"rise_s", in.rise_s},
                                  {"duration_s", in.duration_s},
                                  {"peak_n", in.peak_n},
                                  {"turn_rad", in.turn_rad}});
  }
  j["interactions"] = std::move(inters);
  return j.dump(2) + "\n";
}

}  // namespace cep::sim
