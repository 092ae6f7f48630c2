#include "cep/trainer/feature_ranking.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "cep/core/error.hpp"

namespace cep::trainer {
namespace {

/// Checks the preconditions shared by both rankings and maps the labels to dense class
/// indices 0..K-1 (in ascending label order). Returns the class index of every row.
std::vector<std::size_t> checkAndEncodeLabels(const char* who, const FeatureMatrix& x, std::span<const int> y,
                                              std::span<const std::string> names, std::size_t& num_classes) {
  const std::string prefix = std::string(who) + ": ";
  if (x.rows() == 0 || x.cols() == 0) {
    throw InvalidArgument(prefix + "empty feature matrix (" + std::to_string(x.rows()) + " x " +
                          std::to_string(x.cols()) + ")");
  }
  if (y.size() != x.rows()) {
    throw InvalidArgument(prefix + "y has " + std::to_string(y.size()) + " labels, x has " + std::to_string(x.rows()) +
                          " rows");
  }
  if (names.size() != x.cols()) {
    throw InvalidArgument(prefix + "names has " + std::to_string(names.size()) + " entries, x has " +
                          std::to_string(x.cols()) + " columns");
  }
  for (const double v : x.data()) {
    if (!std::isfinite(v)) throw InvalidArgument(prefix + "x contains a NaN or infinite value");
  }
  std::map<int, std::size_t> index;
  for (const int label : y) index.emplace(label, 0);
  if (index.size() < 2) {
    throw InvalidArgument(prefix + "need at least 2 classes, got " + std::to_string(index.size()));
  }
  std::size_t next = 0;
  for (auto& [label, idx] : index) idx = next++;
  num_classes = index.size();
  std::vector<std::size_t> encoded(y.size());
  for (std::size_t i = 0; i < y.size(); ++i) encoded[i] = index.at(y[i]);
  return encoded;
}

// ---------------------------------------------------------------- MRMR

/// Discretises one column into equal-frequency bins: the value at sorted position p goes into
/// bin floor(p * bins / n), where tied values all take the bin of their first position (so a
/// value never straddles two bins). Bin indices are then renumbered densely from 0.
/// Returns the number of bins actually used.
std::uint32_t discretise(const std::vector<double>& values, std::size_t bins, std::vector<std::size_t>& order,
                         std::uint32_t* codes) {
  const std::size_t n = values.size();
  order.resize(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return values[a] < values[b] || (values[a] == values[b] && a < b); });
  std::uint32_t used = 0;
  std::size_t last_bin = std::numeric_limits<std::size_t>::max();
  std::size_t p = 0;
  while (p < n) {
    std::size_t q = p;
    while (q < n && values[order[q]] == values[order[p]]) ++q;
    const std::size_t bin = std::min(bins - 1, p * bins / n);
    if (bin != last_bin) {
      last_bin = bin;
      ++used;
    }
    for (std::size_t r = p; r < q; ++r) codes[order[r]] = used - 1;
    p = q;
  }
  return used;
}

/// Mutual information [nats] of two discrete variables from their joint counts (row-major
/// na x nb), with marginals ca, cb, over n samples. Computed as sum c/n ln(c n / (ca cb)) so that
/// an independent-by-construction table (e.g. a constant variable) gives exactly 0.
double mutualInformation(const std::vector<std::size_t>& joint, const std::vector<std::size_t>& ca,
                         const std::vector<std::size_t>& cb, std::size_t n) {
  const double dn = static_cast<double>(n);
  double mi = 0.0;
  const std::size_t nb = cb.size();
  for (std::size_t a = 0; a < ca.size(); ++a) {
    if (ca[a] == 0) continue;
    for (std::size_t b = 0; b < nb; ++b) {
      const std::size_t c = joint[a * nb + b];
      if (c == 0) continue;
      const double dc = static_cast<double>(c);
      mi += dc * std::log(dc * dn / (static_cast<double>(ca[a]) * static_cast<double>(cb[b])));
    }
  }
  return std::max(0.0, mi / dn);
}

}  // namespace

std::vector<FeatureRank> rankMrmr(const FeatureMatrix& x, std::span<const int> y, std::span<const std::string> names,
                                  const MrmrOptions& options) {
  std::size_t num_classes = 0;
  const std::vector<std::size_t> classes = checkAndEncodeLabels("rankMrmr", x, y, names, num_classes);
  if (options.bins < 2) throw InvalidArgument("rankMrmr: bins must be >= 2, got " + std::to_string(options.bins));

  // Even, deterministic subsample: row floor(i * rows / n) for i in [0, n).
  const std::size_t rows = x.rows();
  const std::size_t p = x.cols();
  const std::size_t n = (options.max_rows == 0 || options.max_rows >= rows) ? rows : options.max_rows;
  const std::size_t bins = std::min(options.bins, n);  // more bins than rows cannot be filled
  std::vector<std::size_t> picked(n);
  for (std::size_t i = 0; i < n; ++i) {
    picked[i] = i * rows / n;
  }

  // Discretised columns, column-major so that one feature's codes are contiguous.
  std::vector<std::uint32_t> codes(n * p);
  std::vector<std::uint32_t> used_bins(p);
  {
    std::vector<double> column(n);
    std::vector<std::size_t> order;
    for (std::size_t j = 0; j < p; ++j) {
      for (std::size_t i = 0; i < n; ++i) column[i] = x(picked[i], j);
      used_bins[j] = discretise(column, bins, order, codes.data() + j * n);
    }
  }
  std::vector<std::vector<std::size_t>> marginals(p);
  for (std::size_t j = 0; j < p; ++j) {
    marginals[j].assign(used_bins[j], 0);
    const std::uint32_t* cj = codes.data() + j * n;
    for (std::size_t i = 0; i < n; ++i) ++marginals[j][cj[i]];
  }

  // Relevance I(x_j; y).
  std::vector<std::size_t> class_counts(num_classes, 0);
  for (std::size_t i = 0; i < n; ++i) ++class_counts[classes[picked[i]]];
  std::vector<double> relevance(p, 0.0);
  std::vector<std::size_t> joint;
  for (std::size_t j = 0; j < p; ++j) {
    joint.assign(used_bins[j] * num_classes, 0);
    const std::uint32_t* cj = codes.data() + j * n;
    for (std::size_t i = 0; i < n; ++i) ++joint[cj[i] * num_classes + classes[picked[i]]];
    relevance[j] = mutualInformation(joint, marginals[j], class_counts, n);
  }

  // Greedy selection. Features with relevance 0 (e.g. constant columns) are never selected by
  // the criterion; they come last in column order with score 0, as in fscmrmr.
  std::vector<FeatureRank> result;
  result.reserve(p);
  std::vector<bool> selected(p, false);
  std::vector<double> redundancy_sum(p, 0.0);
  std::vector<std::size_t> candidates;
  for (std::size_t j = 0; j < p; ++j) {
    if (relevance[j] > 0.0) candidates.push_back(j);
  }
  std::size_t num_selected = 0;
  while (!candidates.empty()) {
    // A candidate with mean redundancy 0 has an infinite quotient: it beats every finite one,
    // and among those the relevance decides (fscmrmr). Ties go to the lower column.
    std::size_t best_pos = 0;
    bool best_infinite = false;
    double best_score = -1.0;
    for (std::size_t c = 0; c < candidates.size(); ++c) {
      const std::size_t j = candidates[c];
      const bool infinite = num_selected == 0 || redundancy_sum[j] <= 0.0;
      const double score =
          infinite ? relevance[j] : relevance[j] / (redundancy_sum[j] / static_cast<double>(num_selected));
      if ((infinite && !best_infinite) || (infinite == best_infinite && score > best_score)) {
        best_pos = c;
        best_infinite = infinite;
        best_score = score;
      }
    }
    const std::size_t s = candidates[best_pos];
    candidates.erase(candidates.begin() + static_cast<std::ptrdiff_t>(best_pos));
    selected[s] = true;
    ++num_selected;
    result.push_back({s, names[s], best_score});

    // Add I(x_j; x_s) to the redundancy of every remaining candidate.
    const std::uint32_t* cs = codes.data() + s * n;
    for (const std::size_t j : candidates) {
      const std::size_t nb = used_bins[s];
      joint.assign(used_bins[j] * nb, 0);
      const std::uint32_t* cj = codes.data() + j * n;
      for (std::size_t i = 0; i < n; ++i) ++joint[cj[i] * nb + cs[i]];
      redundancy_sum[j] += mutualInformation(joint, marginals[j], marginals[s], n);
    }
  }
  for (std::size_t j = 0; j < p; ++j) {
    if (!selected[j]) result.push_back({j, names[j], 0.0});
  }
  return result;
}

// ---------------------------------------------------------------- ReliefF

std::vector<FeatureRank> rankReliefF(const FeatureMatrix& x, std::span<const int> y, std::span<const std::string> names,
                                     const ReliefFOptions& options) {
  std::size_t num_classes = 0;
  const std::vector<std::size_t> classes = checkAndEncodeLabels("rankReliefF", x, y, names, num_classes);
  if (options.neighbours == 0) throw InvalidArgument("rankReliefF: neighbours must be >= 1");

  const std::size_t rows = x.rows();
  const std::size_t p = x.cols();

  // Min-max scaling to [0, 1]; constant columns become 0 (they never differ).
  std::vector<double> lo(p, std::numeric_limits<double>::infinity());
  std::vector<double> hi(p, -std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < rows; ++i) {
    const auto r = x.row(i);
    for (std::size_t j = 0; j < p; ++j) {
      lo[j] = std::min(lo[j], r[j]);
      hi[j] = std::max(hi[j], r[j]);
    }
  }
  std::vector<double> scaled(rows * p);
  for (std::size_t i = 0; i < rows; ++i) {
    const auto r = x.row(i);
    double* out = scaled.data() + i * p;
    for (std::size_t j = 0; j < p; ++j) {
      const double range = hi[j] - lo[j];
      out[j] = range > 0.0 ? (r[j] - lo[j]) / range : 0.0;
    }
  }

  std::vector<std::vector<std::size_t>> members(num_classes);
  for (std::size_t i = 0; i < rows; ++i) members[classes[i]].push_back(i);
  std::vector<double> prior(num_classes);
  for (std::size_t c = 0; c < num_classes; ++c) {
    prior[c] = static_cast<double>(members[c].size()) / static_cast<double>(rows);
  }

  // Reference instances: a partial Fisher-Yates shuffle with mt19937_64 and rejection sampling
  // (std::uniform_int_distribution is not the same across standard libraries).
  const std::size_t m = (options.samples == 0 || options.samples >= rows) ? rows : options.samples;
  std::vector<std::size_t> reference(rows);
  std::iota(reference.begin(), reference.end(), std::size_t{0});
  if (m < rows) {
    std::mt19937_64 rng(options.seed);
    for (std::size_t i = 0; i < m; ++i) {
      const std::uint64_t span = rows - i;
      const std::uint64_t limit =
          std::numeric_limits<std::uint64_t>::max() - std::numeric_limits<std::uint64_t>::max() % span;
      std::uint64_t draw = rng();
      while (draw >= limit) draw = rng();
      std::swap(reference[i], reference[i + static_cast<std::size_t>(draw % span)]);
    }
    reference.resize(m);
    std::sort(reference.begin(), reference.end());
  }

  std::vector<double> distance(rows);
  std::vector<std::size_t> candidates;
  candidates.reserve(rows);
  std::vector<double> weight_sum(p, 0.0);  // sum over references of (miss term - hit term)
  std::vector<double> term(p);
  const auto closer = [&distance](std::size_t a, std::size_t b) {
    return distance[a] < distance[b] || (distance[a] == distance[b] && a < b);
  };

  for (const std::size_t r : reference) {
    const double* xr = scaled.data() + r * p;
    for (std::size_t i = 0; i < rows; ++i) {
      const double* xi = scaled.data() + i * p;
      double d = 0.0;
      for (std::size_t j = 0; j < p; ++j) d += std::abs(xr[j] - xi[j]);
      distance[i] = d;
    }
    const std::size_t own = classes[r];
    for (std::size_t c = 0; c < num_classes; ++c) {
      candidates.clear();
      for (const std::size_t i : members[c]) {
        if (i != r) candidates.push_back(i);
      }
      const std::size_t k = std::min(options.neighbours, candidates.size());
      if (k == 0) continue;
      std::partial_sort(candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(k), candidates.end(),
                        closer);
      // Hits pull the weight down, misses push it up (weighted by the prior of their class).
      const double factor =
          c == own ? -1.0 / static_cast<double>(k) : prior[c] / (1.0 - prior[own]) / static_cast<double>(k);
      std::fill(term.begin(), term.end(), 0.0);
      for (std::size_t h = 0; h < k; ++h) {
        const double* xn = scaled.data() + candidates[h] * p;
        for (std::size_t j = 0; j < p; ++j) term[j] += std::abs(xr[j] - xn[j]);
      }
      for (std::size_t j = 0; j < p; ++j) weight_sum[j] += factor * term[j];
    }
  }

  std::vector<FeatureRank> result(p);
  for (std::size_t j = 0; j < p; ++j) result[j] = {j, names[j], weight_sum[j] / static_cast<double>(m)};
  std::stable_sort(result.begin(), result.end(),
                   [](const FeatureRank& a, const FeatureRank& b) { return a.score > b.score; });
  return result;
}

}  // namespace cep::trainer
