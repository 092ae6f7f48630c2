#pragma once
/// @file
/// Models shared by the benchmarks, built once per process.

#include <map>
#include <memory>
#include <random>
#include <vector>

#include "cep/core/fast_svm_predictor.hpp"
#include "cep/core/svm_model.hpp"

namespace cep::bench {

inline constexpr std::size_t kBenchFeatures = 184;
inline constexpr int kBenchClasses = 4;

/// The benchmark SVM: a 4-class RBF C-SVC with probabilities over 184 features, trained on
/// heavily overlapping classes (uniform [0,1]^184 with a small class-dependent shift) with a
/// small C, so (nearly) every training row becomes a support vector — a worst-case-sized model.
struct SvmBenchModel {
  SvmModel model;
  FastSvmPredictor fast;
  std::vector<std::vector<double>> inputs;  ///< 64 random inputs in [0, 1]^184
};

inline SvmBenchModel makeSvmBenchModel(std::size_t rows) {
  const std::size_t kTrainingRows = rows;
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  FeatureMatrix x(kTrainingRows, kBenchFeatures);
  std::vector<int> y(kTrainingRows);
  for (std::size_t i = 0; i < kTrainingRows; ++i) {
    y[i] = static_cast<int>(i % kBenchClasses);
    for (std::size_t j = 0; j < kBenchFeatures; ++j) {
      x(i, j) = u(rng) + (j % kBenchClasses == static_cast<std::size_t>(y[i]) ? 0.05 : 0.0);
    }
  }
  SvmParams params;
  params.c = 0.1;
  params.gamma = 1.0 / kBenchFeatures;
  SvmModel model = SvmModel::train(x, y, params);
  FastSvmPredictor fast(model.data());
  std::vector<std::vector<double>> inputs(64, std::vector<double>(kBenchFeatures));
  for (auto& in : inputs) {
    for (double& v : in) v = u(rng);
  }
  return SvmBenchModel{std::move(model), std::move(fast), std::move(inputs)};
}

/// The process-wide benchmark SVM trained on `rows` rows (1 000 rows -> about 1 000 support
/// vectors), trained once per size on first use (a few seconds). Not thread-safe.
inline const SvmBenchModel& svmBenchModel(std::size_t rows = 1000) {
  static std::map<std::size_t, std::unique_ptr<SvmBenchModel>> models;
  auto& m = models[rows];
  if (!m) m = std::make_unique<SvmBenchModel>(makeSvmBenchModel(rows));
  return *m;
}

}  // namespace cep::bench
