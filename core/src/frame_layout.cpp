#include "cep/core/frame_layout.hpp"

#include <string_view>

#include "cep/core/error.hpp"
#include "cep/core/name_rule.hpp"

namespace cep {
namespace {

// Field ids, in the canonical column order of ChannelSet::columnNames():
// 0-2 p, 3-6 o, 7-13 tau_ext, 14-19 w, 20-26 q.
constexpr std::array<std::string_view, FrameLayout::kMaxColumns> kFieldNames = {
    "px",   "py",   "pz",   "qw",   "qx", "qy", "qz", "tau1", "tau2", "tau3", "tau4", "tau5", "tau6", "tau7",
    "fx",   "fy",   "fz",   "mx",   "my", "mz", "q1", "q2",   "q3",   "q4",   "q5",   "q6",   "q7"};
constexpr std::size_t kPosition = 0, kOrientation = 3, kTau = 7, kWrench = 14, kJoint = 20;

int fieldOf(std::string_view name) {
  for (std::size_t i = 0; i < kFieldNames.size(); ++i) {
    if (kFieldNames[i] == name) return static_cast<int>(i);
  }
  return -1;
}

}  // namespace

FrameLayout FrameLayout::parse(std::span<const std::string> columns) {
  if (columns.empty()) throw InvalidArgument("channels: no columns given");
  FrameLayout layout;
  std::array<bool, kMaxColumns> seen{};
  for (std::size_t i = 0; i < columns.size(); ++i) {
    const int field = fieldOf(columns[i]);
    if (field < 0) {
      throw InvalidArgument("channels: unknown column '" + quoteExcerpt(columns[i], 40) +
                            "' (known: px py pz qw qx qy qz tau1..tau7 fx fy fz mx my mz q1..q7)");
    }
    if (seen[static_cast<std::size_t>(field)]) throw InvalidArgument("channels: column '" + columns[i] + "' repeated");
    seen[static_cast<std::size_t>(field)] = true;
    layout.field_[i] = static_cast<unsigned char>(field);  // i < kMaxColumns: the names so far are distinct
  }
  layout.size_ = columns.size();
  const auto group = [&](std::size_t first, std::size_t count, const char* names) {
    std::size_t present = 0;
    for (std::size_t f = first; f < first + count; ++f) present += seen[f] ? 1 : 0;
    if (present != 0 && present != count) throw InvalidArgument(std::string("channels: ") + names + " must come together");
    return present == count;
  };
  ChannelSet& c = layout.channels_;
  c.position = group(kPosition, 3, "px, py, pz");
  c.orientation = group(kOrientation, 4, "qw, qx, qy, qz");
  group(kWrench, 6, "fx, fy, fz, mx, my, mz");
  for (std::size_t j = 0; j < kJointCount; ++j) {
    c.tau[j] = seen[kTau + j];
    c.joint[j] = seen[kJoint + j];
  }
  for (std::size_t k = 0; k < kWrenchDim; ++k) c.wrench[k] = seen[kWrench + k];
  return layout;
}

std::vector<std::string> FrameLayout::columnNames() const {
  std::vector<std::string> names;
  names.reserve(size_);
  for (std::size_t i = 0; i < size_; ++i) names.emplace_back(kFieldNames[field_[i]]);
  return names;
}

void FrameLayout::fill(double t, std::span<const double> values, Frame& frame) const {
  if (values.size() != size_) {
    throw InvalidArgument("frame: " + std::to_string(values.size()) + " values, the stream declared " +
                          std::to_string(size_) + " columns");
  }
  frame.t = t;
  for (std::size_t i = 0; i < size_; ++i) {
    const std::size_t f = field_[i];
    const double v = values[i];
    if (f < kOrientation) frame.p[f - kPosition] = v;
    else if (f < kTau) frame.o[f - kOrientation] = v;
    else if (f < kWrench) frame.tau_ext[f - kTau] = v;
    else if (f < kJoint) frame.w[f - kWrench] = v;
    else frame.q[f - kJoint] = v;
  }
}

void FrameLayout::extract(const Frame& frame, std::span<double> values) const {
  if (values.size() != size_) {
    throw InvalidArgument("frame: room for " + std::to_string(values.size()) + " values, the layout has " +
                          std::to_string(size_) + " columns");
  }
  for (std::size_t i = 0; i < size_; ++i) {
    const std::size_t f = field_[i];
    double v;
    if (f < kOrientation) v = frame.p[f - kPosition];
    else if (f < kTau) v = frame.o[f - kOrientation];
    else if (f < kWrench) v = frame.tau_ext[f - kTau];
    else if (f < kJoint) v = frame.w[f - kWrench];
    else v = frame.q[f - kJoint];
    values[i] = v;
  }
}

FrameLayout FrameLayout::of(const ChannelSet& channels) {
  const std::vector<std::string> names = channels.columnNames();
  return parse(names);
}

}  // namespace cep
