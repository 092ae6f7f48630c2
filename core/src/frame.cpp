#include "cep/core/frame.hpp"

#include <cmath>
#include <sstream>

#include "cep/core/error.hpp"

namespace cep {
namespace {

void appendJoined(std::string& out, const std::string& name) {
  if (!out.empty()) out += ",";
  out += name;
}

void requireFinite(double v, const char* field, std::size_t index, std::string_view column, double t) {
  if (!std::isfinite(v)) {
    std::ostringstream msg;
    msg << "frame at t=" << t << " s: " << field << "[" << index << "] (" << column << ") is "
        << (std::isnan(v) ? "NaN" : "infinite");
    throw InvalidArgument(msg.str());
  }
}

}  // namespace

std::vector<std::string> ChannelSet::columnNames() const {
  std::vector<std::string> names;
  if (position) names.insert(names.end(), {"px", "py", "pz"});
  if (orientation) names.insert(names.end(), {"qw", "qx", "qy", "qz"});
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
    if (hasSensor(c)) names.emplace_back(kSensorChannelNames[c]);
  }
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (joint[j]) names.push_back("q" + std::to_string(j + 1));
  }
  return names;
}

std::string ChannelSet::missing(const ChannelSet& needed) const {
  ChannelSet absent;
  absent.position = needed.position && !position;
  absent.orientation = needed.orientation && !orientation;
  absent.tau = needed.tau & ~tau;
  absent.wrench = needed.wrench & ~wrench;
  absent.joint = needed.joint & ~joint;
  std::string out;
  for (const auto& n : absent.columnNames()) appendJoined(out, n);
  return out;
}

void validateFrame(const Frame& f, const ChannelSet& channels) {
  if (!std::isfinite(f.t)) throw InvalidArgument("frame: time t is not finite");
  static constexpr std::string_view kP[] = {"px", "py", "pz"};
  static constexpr std::string_view kO[] = {"qw", "qx", "qy", "qz"};
  static constexpr std::string_view kQ[] = {"q1", "q2", "q3", "q4", "q5", "q6", "q7"};
  if (channels.position) {
    for (std::size_t i = 0; i < 3; ++i) requireFinite(f.p[i], "p", i, kP[i], f.t);
  }
  if (channels.orientation) {
    double n2 = 0.0;
    for (std::size_t i = 0; i < 4; ++i) {
      requireFinite(f.o[i], "o", i, kO[i], f.t);
      n2 += f.o[i] * f.o[i];
    }
    if (std::abs(std::sqrt(n2) - 1.0) > 1e-3) {
      std::ostringstream msg;
      msg << "frame at t=" << f.t << " s: orientation quaternion has norm " << std::sqrt(n2)
          << ", expected a unit quaternion (|1 - norm| <= 1e-3)";
      throw InvalidArgument(msg.str());
    }
  }
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (channels.tau[j]) requireFinite(f.tau_ext[j], "tau_ext", j, kSensorChannelNames[j], f.t);
    if (channels.joint[j]) requireFinite(f.q[j], "q", j, kQ[j], f.t);
  }
  for (std::size_t d = 0; d < kWrenchDim; ++d) {
    if (channels.wrench[d]) requireFinite(f.w[d], "w", d, kSensorChannelNames[kJointCount + d], f.t);
  }
}

}  // namespace cep
