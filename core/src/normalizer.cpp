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
