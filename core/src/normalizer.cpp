#include "cep/core/normalizer.hpp"

#include <cmath>
#include <string>
#include <utility>

#include "cep/core/error.hpp"

namespace cep {

Normalizer::Normalizer(std::vector<double> min, std::vector<double> max) : min_(std::move(min)), max_(std::move(max)) {
  if (min_.size() != max_.size()) {
    throw InvalidArgument("Normalizer: " + std::to_string(min_.size()) + " minima but " +
                          std::to_string(max_.size()) + " maxima");
  }
  for (std::size_t j = 0; j < min_.size(); ++j) {
    if (!std::isfinite(min_[j]) || !std::isfinite(max_[j])) {
      throw InvalidArgument("Normalizer: feature " + std::to_string(j) + " has a NaN or infinite bound");
    }
    if (max_[j] < min_[j]) {
      throw InvalidArgument("Normalizer: feature " + std::to_string(j) + " has max " + std::to_string(max_[j]) +
                            " < min " + std::to_string(min_[j]));
    }
  }
}

Normalizer Normalizer::fit(const FeatureMatrix& x) {
  if (x.rows() == 0 || x.cols() == 0) {
    throw InvalidArgument("Normalizer::fit: empty feature matrix (" + std::to_string(x.rows()) + " x " +
                          std::to_string(x.cols()) + ")");
  }
  std::vector<double> lo(x.row(0).begin(), x.row(0).end());
  std::vector<double> hi = lo;
  for (std::size_t i = 0; i < x.rows(); ++i) {
    const auto r = x.row(i);
    for (std::size_t j = 0; j < r.size(); ++j) {
      const double v = r[j];
      if (!std::isfinite(v)) {
        throw InvalidArgument("Normalizer::fit: non-finite value at row " + std::to_string(i) + ", column " +
                              std::to_string(j));
      }
      if (v < lo[j]) lo[j] = v;
      if (v > hi[j]) hi[j] = v;
    }
  }
  return Normalizer(std::move(lo), std::move(hi));
}

Normalizer Normalizer::weighted(std::size_t first, double weight) const {
  if (first > size()) {
    throw InvalidArgument("Normalizer::weighted: first feature " + std::to_string(first) + " is past the " +
                          std::to_string(size()) + " features");
  }
  if (!std::isfinite(weight) || !(weight >= 1.0)) {
    throw InvalidArgument("Normalizer::weighted: weight must be finite and >= 1, got " + std::to_string(weight));
  }
  std::vector<double> max = max_;
  for (std::size_t j = first; j < max.size(); ++j) max[j] = min_[j] + (max_[j] - min_[j]) / weight;
  return Normalizer(min_, std::move(max));
}

void Normalizer::apply(std::span<double> x) const {
  if (x.size() != min_.size()) {
    throw InvalidArgument("Normalizer::apply: vector has " + std::to_string(x.size()) + " features, expected " +
                          std::to_string(min_.size()));
  }
  for (std::size_t j = 0; j < x.size(); ++j) {
    const double range = max_[j] - min_[j];
    x[j] = range > 0.0 ? (x[j] - min_[j]) / range : 0.0;
  }
}

void Normalizer::apply(FeatureMatrix& x) const {
  if (x.rows() == 0) return;
  if (x.cols() != min_.size()) {
    throw InvalidArgument("Normalizer::apply: matrix has " + std::to_string(x.cols()) + " columns, expected " +
                          std::to_string(min_.size()));
  }
  for (std::size_t i = 0; i < x.rows(); ++i) apply(x.row(i));
}

}  // namespace cep
