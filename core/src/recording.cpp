#include "cep/core/recording.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>

#include "cep/core/error.hpp"

namespace cep {

std::optional<std::string> Recording::meta(std::string_view key) const {
  for (const auto& [k, v] : metadata) {
    if (k == key) return v;
  }
  return std::nullopt;
}

void Recording::setMeta(const std::string& key, const std::string& value) {
  for (auto& [k, v] : metadata) {
    if (k == key) {
      v = value;
      return;
    }
  }
  metadata.emplace_back(key, value);
}

std::optional<RecordingKind> Recording::kind() const {
  const auto value = meta("kind");
  if (!value) return std::nullopt;
  const auto k = parseRecordingKind(*value);
  if (!k) {
    throw InvalidArgument("recording: metadata kind '" + *value +
                          "' is not one of free_air, task_contact, control_contact, collision, mixed");
  }
  return k;
}

Split Recording::split() const {
  const auto value = meta("split");
  if (!value) return Split::kUnassigned;
  const auto s = parseSplit(*value);
  if (!s) throw InvalidArgument("recording: metadata split '" + *value + "' is not train, test or empty");
  return *s;
}

double Recording::sampleRateHz() const {
  if (auto rate = meta("sample_rate_hz")) {
    double hz = 0.0;
    const char* begin = rate->data();
    const char* end = rate->data() + rate->size();
    auto [ptr, ec] = std::from_chars(begin, end, hz);
    if (ec != std::errc() || ptr != end || !std::isfinite(hz) || hz <= 0.0) {
      throw InvalidArgument("recording: metadata sample_rate_hz '" + *rate + "' is not a positive number");
    }
    return hz;
  }
  if (frames.size() < 2) {
    throw InvalidArgument("recording: cannot infer the sample rate from " + std::to_string(frames.size()) +
                          " frame(s) without metadata sample_rate_hz");
  }
  std::vector<double> dt(frames.size() - 1);
  for (std::size_t i = 1; i < frames.size(); ++i) dt[i - 1] = frames[i].t - frames[i - 1].t;
  const std::size_t mid = dt.size() / 2;
  std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(mid), dt.end());
  double median = dt[mid];
  if (dt.size() % 2 == 0) {
    median = 0.5 * (median + *std::max_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(mid)));
  }
  if (!(median > 0.0)) throw InvalidArgument("recording: median time step is not positive");
  return 1.0 / median;
}

}  // namespace cep
