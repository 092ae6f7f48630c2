#pragma once
/// @file
/// Random classification data for the SVM tests.

#include <random>
#include <vector>

#include "cep/core/feature_matrix.hpp"

namespace cep::test {

struct Dataset {
  FeatureMatrix x;
  std::vector<int> y;
};

/// Gaussian blobs, one per label, centres drawn in offset + [0, separation]^dim; rows are
/// interleaved by class so the first-occurrence order of the labels is `labels`.
inline Dataset blobs(const std::vector<int>& labels, std::size_t per_class, std::size_t dim, double separation,
                     double spread, unsigned seed, double offset = 0.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> centre(offset, offset + separation);
  std::normal_distribution<double> noise(0.0, spread);
  std::vector<std::vector<double>> centres(labels.size(), std::vector<double>(dim));
  for (auto& c : centres) {
    for (double& v : c) v = centre(rng);
  }
  Dataset d;
  d.x = FeatureMatrix(0, dim);
  std::vector<double> row(dim);
  for (std::size_t i = 0; i < per_class; ++i) {
    for (std::size_t c = 0; c < labels.size(); ++c) {
      for (std::size_t j = 0; j < dim; ++j) row[j] = centres[c][j] + noise(rng);
      d.x.appendRow(row);
      d.y.push_back(labels[c]);
    }
  }
  return d;
}

}  // namespace cep::test
