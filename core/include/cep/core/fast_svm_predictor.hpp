#pragma once
/// @file
/// The per-frame SVM path (SPEC §6): evaluates an RBF C-SVC probability model like libsvm's
/// svm_predict_probability, with the kernel evaluation vectorised over packed support vectors.

#include <cstddef>
#include <memory>
#include <span>
#include <vector>

#include "cep/core/svm_model.hpp"

namespace cep {

/// Evaluates the same model as SvmModel::predictProbability (same label; probabilities within
/// 1e-9) with vectorised kernels (SVs packed in SIMD-friendly panels, Eigen for exp and dots). Immutable and cheap to copy (copies share the model); thread-safe as
/// long as each thread/stream uses its own Workspace (Pinocchio's Model/Data split).
class FastSvmPredictor {
 public:
  /// Preallocated scratch for one stream: kernel values, decision values and the pairwise-coupling
  /// matrices. Movable and copyable; must not be used by two threads at once.
  class Workspace {
   public:
    Workspace() = default;

   private:
    friend class FastSvmPredictor;
    std::vector<double> kernel_;    // squared distances, then kernel values (l, padded to whole panels)
    std::vector<double> decision_;  // k(k-1)/2 decision values
    std::vector<double> pairwise_;  // k x k pairwise probabilities r, row-major
    std::vector<double> q_;         // k x k matrix Q of the coupling problem, row-major
    std::vector<double> qp_;        // k values Q p
    bool reverse_ = false;          // direction of the next pass over the SV panels (cache reuse)
  };

  /// Builds the predictor from a model description. Throws ModelError if the description is
  /// inconsistent (validateSvmModelData) or has no probability model (prob_a/prob_b empty).
  explicit FastSvmPredictor(const SvmModelData& data);

  /// A workspace sized for this model. Allocates; call once per stream, not per frame.
  Workspace makeWorkspace() const;

  /// Number of features an input vector must have.
  std::size_t featureCount() const noexcept;
  /// Number of classes k.
  int classCount() const noexcept;
  /// Class labels in libsvm's order; probabilities are reported in this order.
  const std::vector<int>& labels() const noexcept;
  /// Total number of support vectors l.
  std::size_t supportVectorCount() const noexcept;

  /// Writes classCount() class probabilities (labels() order) and returns the label of the
  /// largest, as svm_predict_probability does: same label, probabilities within 1e-9. Allocates
  /// nothing. Throws InvalidArgument if x or `probabilities` has the wrong size, x holds a
  /// NaN/infinite value, or `ws` was made by a predictor of a different shape.
  int predictProbability(std::span<const double> x, Workspace& ws, std::span<double> probabilities) const;

  /// The k(k-1)/2 pairwise decision values in libsvm's pair order (as svm_predict_values), for
  /// tests and diagnostics. Allocates nothing; throws like predictProbability.
  void decisionValues(std::span<const double> x, Workspace& ws, std::span<double> out) const;

 private:
  struct Impl;
  void computeDecisionValues(std::span<const double> x, Workspace& ws) const;
  std::shared_ptr<const Impl> impl_;
};

}  // namespace cep
