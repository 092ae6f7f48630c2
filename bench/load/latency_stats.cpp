#include "latency_stats.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

#include "cep/core/error.hpp"

namespace cep::load {

std::int64_t percentile(std::span<std::int64_t> values, double p) {
  if (values.empty()) throw InvalidArgument("percentile of no values");
  if (!(p > 0.0 && p <= 100.0)) {
    std::ostringstream msg;
    msg << "percentile " << p << " is outside (0, 100]";
    throw InvalidArgument(msg.str());
  }
  const double n = static_cast<double>(values.size());
  // p = 99.9 is not exact in binary: without the tolerance ceil(99.9/100 · 1000) could give 1000.
  const double exact = p / 100.0 * n;
  const double rank = std::ceil(exact - 1e-9 * std::max(1.0, exact));
  const auto index = static_cast<std::size_t>(std::clamp(rank, 1.0, n)) - 1;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(index), values.end());
  return values[index];
}

LatencySummary summarize(std::vector<std::int64_t>& latencies_ns) {
  LatencySummary s;
  s.count = latencies_ns.size();
  if (latencies_ns.empty()) return s;
  const auto us = [](std::int64_t ns) { return static_cast<double>(ns) / 1000.0; };
  s.p50_us = us(percentile(latencies_ns, 50.0));
  s.p99_us = us(percentile(latencies_ns, 99.0));
  s.p999_us = us(percentile(latencies_ns, 99.9));
  s.max_us = us(*std::max_element(latencies_ns.begin(), latencies_ns.end()));
  const long double sum = std::accumulate(latencies_ns.begin(), latencies_ns.end(), 0.0L);
  s.mean_us = static_cast<double>(sum / static_cast<long double>(latencies_ns.size())) / 1000.0;
  return s;
}

}  // namespace cep::load
