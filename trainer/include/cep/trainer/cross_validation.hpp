#pragma once
/// @file
/// k-fold cross-validation of the RBF C-SVC over a (log2 C, log2 gamma) grid (SPEC §6), in
/// parallel on all cores: every (cell, fold) pair is one libsvm training, so the work spreads
/// evenly over the workers. Folds are assigned here (not by libsvm), deterministically from a
/// seed, either thesis-style by random windows or grouped by recording.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "cep/core/feature_matrix.hpp"
#include "cep/core/svm_model.hpp"

namespace cep::trainer {

/// Fold of every row for thesis-style CV: rows shuffled (seeded) and dealt round-robin within
/// each class, so every fold has each class's share. Throws InvalidArgument if folds < 2 or
/// folds > rows.
std::vector<int> randomFolds(std::span<const int> y, int folds, std::uint64_t seed);

/// Fold of every row for CV grouped by recording: every group (recording) lies in exactly one
/// fold. Groups are dealt per majority class, largest first, each to the fold that has the
/// fewest rows of that class so far (ties by seed-shuffled order), so classes spread over the
/// folds as evenly as whole recordings allow. Throws InvalidArgument if sizes differ, folds < 2,
/// or there are fewer groups than folds.
std::vector<int> groupedFolds(std::span<const int> y, std::span<const std::size_t> group, int folds,
                              std::uint64_t seed);

/// Per-class counts of a prediction: confusion[truth][predicted] in `classes` order.
struct Confusion {
  std::vector<int> classes;                          ///< labels, ascending
  std::vector<std::vector<std::size_t>> counts;
  double accuracy() const noexcept;                  ///< diagonal / total (0 if empty)
  double recall(std::size_t i) const noexcept;       ///< row i's diagonal share (0 for an empty row)
  double meanRecall() const noexcept;                ///< over classes with rows
  /// Mean recall over the classes of `labels` that have rows (classes absent here are skipped).
  double meanRecall(std::span<const int> labels) const noexcept;
};
/// Confusion of `predicted` against `truth` over the labels present in either. Throws
/// InvalidArgument on a size mismatch.
Confusion confusionOf(std::span<const int> truth, std::span<const int> predicted);

/// One grid cell's cross-validated predictions.
struct GridCell {
  double log2_c = 0.0;
  double log2_gamma = 0.0;
  std::vector<int> predicted;   ///< held-out prediction of every row
  Confusion confusion;
};

/// All cells, row-major over log2_c (outer) and log2_gamma (inner), and the best one: highest
/// mean recall (over GridOptions::selection_classes), ties to higher accuracy, then smaller C,
/// then smaller gamma.
struct GridResult {
  std::vector<double> log2_c, log2_gamma;
  std::vector<GridCell> cells;
  std::size_t best = 0;
  const GridCell& bestCell() const { return cells.at(best); }
};

struct GridOptions {
  unsigned threads = 0;                               ///< workers (0 = all cores)
  /// Called after each (cell, fold) training with (done, total); from worker threads, serialised.
  std::function<void(std::size_t done, std::size_t total)> progress;
  /// Polled before each training; once true, no new training starts and gridSearch throws JobCancelled.
  std::function<bool()> cancelled;
  /// Classes whose recalls the selection averages; empty = every class present. (A class with a
  /// handful of rows makes its recall, and so the mean, jump between cells by chance.)
  std::vector<int> selection_classes;
};

/// Classes with at least `min_rows` rows, ascending: the default selection classes.
std::vector<int> classesWithAtLeast(std::span<const int> y, std::size_t min_rows);

/// Cross-validates every (C, gamma) of the grid with the given folds (fold ids 0..k-1, every fold
/// non-empty and every training part with at least two classes). `base` supplies everything but
/// c, gamma and probability (off during CV); when base.class_weights is non-empty, each fold's
/// weights are recomputed with balancedClassWeights() on its training part. Throws InvalidArgument on mismatched sizes, an empty
/// grid, or bad folds; JobCancelled when cancelled; rethrows the first training error.
GridResult gridSearch(const FeatureMatrix& x, std::span<const int> y, std::span<const int> fold,
                      std::span<const double> log2_c, std::span<const double> log2_gamma, const SvmParams& base,
                      const GridOptions& options = {});

/// C multipliers that balance the classes: weight of class c = rows / (classes x rows of c).
std::vector<std::pair<int, double>> balancedClassWeights(std::span<const int> y);

}  // namespace cep::trainer
