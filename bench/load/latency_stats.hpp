#pragma once
/// @file
/// Percentiles of the frame → verdict latencies the load generator collects.

#include <cstdint>
#include <span>
#include <vector>

namespace cep::load {

/// Nearest-rank percentile: the smallest value v of `values` such that at least p % of the
/// values are <= v (rank ceil(p/100 · n), 1-based). Reorders `values` (nth_element, O(n)).
/// Throws InvalidArgument for an empty span or p outside (0, 100].
std::int64_t percentile(std::span<std::int64_t> values, double p);

/// The distribution of a run's latencies [µs]; every figure 0 when `count` is 0.
struct LatencySummary {
  std::uint64_t count = 0;
  double p50_us = 0.0;
  double p99_us = 0.0;
  double p999_us = 0.0;  ///< 99.9th percentile
  double max_us = 0.0;
  double mean_us = 0.0;
};

/// Summary of `latencies_ns` [ns] (reordered in place).
LatencySummary summarize(std::vector<std::int64_t>& latencies_ns);

}  // namespace cep::load
