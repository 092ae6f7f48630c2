#pragma once
/// @file
/// The contact type classifier's SVM (SPEC §6): an RBF C-SVC with Platt probabilities,
/// trained and evaluated by libsvm (the reference implementation). libsvm stays out of this
/// header; FastSvmPredictor evaluates the same model on the per-frame path.

#include <cstddef>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include "cep/core/feature_matrix.hpp"

namespace cep {

/// Training parameters of the RBF C-SVC.
struct SvmParams {
  double c = 1.0;             ///< cost C (> 0)
  double gamma = 1.0 / 184;   ///< RBF width: k(x, y) = exp(-gamma * ||x - y||^2), > 0 [1 / feature unit^2]
  double eps = 1e-3;          ///< solver stopping tolerance (> 0)
  double cache_mb = 200;      ///< kernel cache [MB] (> 0)
  bool shrinking = true;      ///< libsvm's shrinking heuristic
  bool probability = true;    ///< fit Platt sigmoids (libsvm's internal 5-fold CV) for probability outputs
  /// Label -> multiplier of C for that class (libsvm -wi). Weights of labels absent from the data are ignored.
  std::vector<std::pair<int, double>> class_weights;
  /// Seed of the random folds of the Platt fit (train() with probability) and of crossValidate().
  /// Each call draws them from a generator of its own that replays glibc's rand() after
  /// srand(seed): a model equals the one libsvm trains after srand(seed), equal data and params
  /// give equal models in any thread, and the C library's process-wide rand() is neither read
  /// nor reseeded. (1 is the state of a fresh process.)
  unsigned seed = 1;
};

/// Plain description of a trained C-SVC RBF model, as libsvm stores it (used by the model
/// artifact and by FastSvmPredictor). Classes are in libsvm's order (first occurrence in the
/// training labels, except that a two-class {-1, +1} problem puts +1 first).
struct SvmModelData {
  int nr_class = 0;                            ///< number of classes k (>= 2)
  double gamma = 0.0;                          ///< RBF width (> 0)
  std::vector<int> label;                      ///< class labels, k values, libsvm order
  std::vector<int> n_sv;                       ///< support vectors per class, k values; SVs are grouped by class
  FeatureMatrix support_vectors;               ///< l x n_features, dense (absent sparse entries are 0)
  std::vector<std::vector<double>> sv_coef;    ///< (k - 1) x l dual coefficients, libsvm layout
  std::vector<double> rho;                     ///< k(k-1)/2 offsets, pair order (0,1), (0,2), ..., (k-2,k-1)
  std::vector<double> prob_a;                  ///< k(k-1)/2 Platt slopes; empty without a probability model
  std::vector<double> prob_b;                  ///< k(k-1)/2 Platt offsets; empty without a probability model

  bool operator==(const SvmModelData&) const = default;
};

/// Throws ModelError naming the first inconsistency: k < 2, gamma not > 0, sizes that disagree
/// (label, n_sv, sv_coef, rho, prob_a/prob_b, sum of n_sv vs rows), duplicate labels, no
/// feature columns, or a NaN/infinite value.
void validateSvmModelData(const SvmModelData& data);

/// RAII wrapper of a libsvm model. Immutable after construction; copies share the model, and
/// predictions may run concurrently from several threads.
class SvmModel {
 public:
  /// Trains a C-SVC with the RBF kernel on rows of `x` with labels `y`. Throws InvalidArgument on
  /// mismatched sizes, an empty matrix, fewer than 2 distinct labels, NaN/infinite features, or bad
  /// parameters (non-finite, gamma <= 0, a weight <= 0 or given twice, or the message of libsvm's
  /// svm_check_parameter). libsvm's console output is silenced. Deterministic for a seed and
  /// safe to call from several threads at once (see SvmParams::seed).
  static SvmModel train(const FeatureMatrix& x, std::span<const int> y, const SvmParams& params);

  /// Rebuilds a libsvm model in memory from its plain description (the model owns all its memory).
  /// Throws ModelError if the description is inconsistent (see validateSvmModelData).
  static SvmModel fromData(const SvmModelData& data);

  /// The plain description of this model (support vectors dense).
  const SvmModelData& data() const noexcept;
  /// Number of features an input vector must have.
  std::size_t featureCount() const noexcept;
  /// Total number of support vectors l.
  std::size_t supportVectorCount() const noexcept;
  /// Number of classes k.
  int classCount() const noexcept;
  /// Class labels in libsvm's order; probabilities are reported in this order.
  const std::vector<int>& labels() const noexcept;
  /// True when the model has Platt parameters, i.e. predictProbability() is available.
  bool hasProbability() const noexcept;

  /// libsvm's svm_predict (one-vs-one voting). Throws InvalidArgument if x.size() != featureCount()
  /// or x holds a NaN/infinite value. Allocates (libsvm does); not meant for the per-frame path.
  int predict(std::span<const double> x) const;

  /// libsvm's svm_predict_probability: writes classCount() probabilities in labels() order and
  /// returns the label of the largest. Throws InvalidArgument on a wrong size of x or
  /// `probabilities` or a NaN/infinite input, ModelError if the model has no probability model.
  int predictProbability(std::span<const double> x, std::span<double> probabilities) const;

  /// libsvm's svm_predict_values: the k(k-1)/2 pairwise decision values in libsvm's pair order
  /// (positive favours the first class of the pair). Throws InvalidArgument on wrong sizes or non-finite input.
  void decisionValues(std::span<const double> x, std::span<double> out) const;

 private:
  struct Impl;
  explicit SvmModel(std::shared_ptr<const Impl> impl) noexcept;
  std::shared_ptr<const Impl> impl_;
};

/// libsvm's svm_cross_validation: `folds`-fold cross-validation with libsvm's own fold assignment
/// (stratified by class when folds < rows, shuffled by the generator of params.seed, see
/// SvmParams::seed; rows are assigned individually, so overlapping windows leak between folds);
/// returns the predicted label of every row (by svm_predict_probability when params.probability,
/// else svm_predict), as libsvm after srand(params.seed). Thread-safe like SvmModel::train.
/// Throws InvalidArgument like SvmModel::train, and if folds < 2 or folds > x.rows().
std::vector<int> crossValidate(const FeatureMatrix& x, std::span<const int> y, const SvmParams& params, int folds);

}  // namespace cep
