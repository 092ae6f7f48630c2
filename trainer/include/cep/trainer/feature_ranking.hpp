#pragma once
/// @file
/// Feature rankings of a labelled window set (thesis Fig. 3.5, 3.6): minimum redundancy
/// maximum relevance (MRMR) and ReliefF. Pure functions; deterministic for a given seed.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "cep/core/feature_matrix.hpp"

namespace cep::trainer {

/// One ranked feature.
struct FeatureRank {
  std::size_t feature = 0;   ///< column in the feature matrix
  std::string name;          ///< its name (from `names`)
  double score = 0.0;        ///< method-specific score (see below); higher is better
};

struct MrmrOptions {
  std::size_t bins = 16;       ///< equal-frequency bins per feature for the mutual information (>= 2)
  std::size_t max_rows = 20000; ///< rows used (evenly subsampled, deterministic) to bound the cost; 0 = all
};

/// MRMR with the mutual-information-quotient criterion of MATLAB's fscmrmr (Ding & Peng 2005):
/// the first feature maximises relevance I(x_j; y); each next one maximises
/// I(x_j; y) / mean_{s in selected} I(x_j; x_s) (relevance alone while that mean is 0).
/// As in fscmrmr, a candidate whose mean redundancy is 0 counts as an infinite quotient and
/// beats every finite one (among those, the larger relevance wins); ties go to the lower column.
/// Mutual information [nats] on features discretised into equal-frequency bins (tied values share
/// a bin). Returns all columns in selection order; `score` is the criterion value at the time of
/// selection. Columns with relevance 0 (e.g. constant ones) come last, in column order, score 0.
/// Throws InvalidArgument on mismatched sizes (x rows vs y, names vs columns), an empty matrix,
/// a NaN or infinite value, fewer than 2 classes, or bins < 2.
std::vector<FeatureRank> rankMrmr(const FeatureMatrix& x, std::span<const int> y, std::span<const std::string> names,
                                  const MrmrOptions& options = {});

struct ReliefFOptions {
  std::size_t neighbours = 10;   ///< k nearest hits and misses per class (>= 1)
  std::size_t samples = 2000;    ///< m reference instances drawn without replacement (0 or >= rows: all)
  std::uint64_t seed = 1;        ///< for drawing the reference instances
};

/// ReliefF (Kononenko 1994; Robnik-Šikonja & Kononenko 2003) with Manhattan distance on
/// features min-max scaled to [0, 1] over x, k nearest hits and misses of every other class
/// weighted by the class priors (P(c) / (1 - P(class of the instance))). Returns all columns
/// sorted by weight, best first; `score` is the ReliefF weight in [-1, 1]. Classes with fewer
/// than k + 1 rows use as many neighbours as they have (each class's term is averaged over the
/// neighbours used). Distance ties go to the lower row. Throws InvalidArgument as rankMrmr
/// (and for neighbours 0).
std::vector<FeatureRank> rankReliefF(const FeatureMatrix& x, std::span<const int> y, std::span<const std::string> names,
                                     const ReliefFOptions& options = {});

}  // namespace cep::trainer
