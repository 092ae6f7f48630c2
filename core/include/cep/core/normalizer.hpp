#pragma once
/// @file
/// Min-max feature normalisation (SPEC §4): the affine map fitted on the training set,
/// applied unchanged (not re-clipped) at run time and stored in the model.

#include <cstddef>
#include <span>
#include <vector>

#include "cep/core/feature_matrix.hpp"

namespace cep {

/// Per-feature min-max normalisation to [0, 1] over the training set. At run time the same
/// affine map x' = (x - min) / (max - min) is applied and NOT re-clipped, so values outside the
/// training range map outside [0, 1]. A constant feature (max == min) maps to 0.
/// An immutable value type: safe to share between threads.
class Normalizer {
 public:
  /// The empty normaliser (size 0); apply() accepts only empty vectors.
  Normalizer() = default;

  /// From stored per-feature bounds. Throws InvalidArgument if the sizes differ, a bound is NaN
  /// or infinite, or max < min for some feature (the message names the feature index).
  Normalizer(std::vector<double> min, std::vector<double> max);

  /// Fits the bounds to the column minima and maxima of `x` (rows = instances). Throws
  /// InvalidArgument if `x` has no rows or no columns, or holds a NaN/infinite value (naming row and column).
  static Normalizer fit(const FeatureMatrix& x);

  /// Number of features.
  std::size_t size() const noexcept { return min_.size(); }
  /// Per-feature minimum of the training set.
  const std::vector<double>& min() const noexcept { return min_; }
  /// Per-feature maximum of the training set.
  const std::vector<double>& max() const noexcept { return max_; }

  /// The same map with the features from index `first` on stretched to [0, weight] over the
  /// training range (their max becomes min + (max - min) / weight): in an RBF kernel's squared
  /// distance their terms then count weight² times as much as before. Throws InvalidArgument
  /// if first > size() or weight is not finite and >= 1.
  Normalizer weighted(std::size_t first, double weight) const;

  /// Normalises one feature vector in place; allocates nothing. Throws InvalidArgument if
  /// x.size() != size(). Input values are not checked for finiteness.
  void apply(std::span<double> x) const;

  /// Normalises every row in place. Throws InvalidArgument if x.cols() != size() (and x has rows).
  void apply(FeatureMatrix& x) const;

  bool operator==(const Normalizer&) const = default;

 private:
  std::vector<double> min_;
  std::vector<double> max_;
};

}  // namespace cep
