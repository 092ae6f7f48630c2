#pragma once
/// @file
/// Offline changepoint search on a distance series (SPEC §5): piecewise-constant variance
/// with zero mean, the "RMS level" statistic of MATLAB `findchangepts(...,'Statistic','rms')`.
///
/// Cost of a segment [a, b) of length L = b - a:  C(a, b) = L · ln(max(ε, Σ_{i∈[a,b)} d_i² / L)).
/// A segmentation's cost is the sum over its segments; every segment has at least
/// `min_length` samples. A changepoint is the 0-based index of the first sample of a new
/// segment; lists are strictly ascending.
///
/// Algorithms and guarantees
/// -------------------------
/// * findChangepointsPenalized — optimal partitioning F(t) = min_s F(s) + C(s, t) + β, exact,
///   with pruning that never discards a candidate that could still be optimal:
///   (1) functional pruning (FPOP, Maidstone et al. 2017) on the variance parameter: C is the
///       profile min_v of a Gaussian negative log-likelihood, so each candidate is a convex
///       function of λ = ln(1/v) and one that is nowhere the lowest is dominated for ever;
///   (2) inequality pruning (PELT, Killick et al. 2012), valid because C is superadditive,
///       C(a, c) >= C(a, b) + C(b, c), whenever no part falls below the ε floor (Jensen on the
///       concave ln), with a proven margin where the floor can bite;
///   (3) inside runs of exact zeros, a candidate between two others whose offset F(r) − r·ln ε is
///       not lower than both is dropped (the remaining cost is quasi-concave in r there).
///   Every rule respects min_length: a candidate dominated at time t stays usable for end points
///   T < t + min_length, where its dominators are not yet feasible. Near the floor (1) does not
///   apply (the floored cost is no profile), so stretches of tiny non-zero values (RMS below
///   sqrt(ε) ≈ 1e-6 over >= min_length samples) fall back to (2) and degrade towards O(n²) per
///   pass; exact zeros (an execution identical to its reference) stay fast through (3). Without
///   such stretches a pass over 30 000 samples takes about 20 ms (bench/detector_bench.cpp).
/// * findChangepoints (exactly K changepoints) — Lagrangian search over β on the lower convex
///   hull of the curve Q*(k) (optimal cost with k changepoints), as in CROPS (Haynes, Eckley &
///   Fearnhead 2017): start from the 0-changepoint segmentation and a penalised solution with
///   >= K changepoints, then repeatedly solve the penalised problem at the β where the two
///   bracketing solutions' penalised costs are equal. If a penalised optimum P at some β has
///   exactly K changepoints it is the exact K-optimum: for every K-changepoint segmentation S,
///   cost(S) + βK >= cost(P) + βK, hence cost(S) >= cost(P). Typically 2–10 passes.
///   If K is not a vertex of that hull (no β yields exactly K; e.g. an odd K for contacts that
///   each need two changepoints), the search falls back to the exact segment-neighbourhood
///   dynamic programme (O(K n²) additions, O(n²) logarithms) when n <= `exact_max_samples`,
///   else to the same programme restricted to positions within `candidate_window` samples of
///   the changepoints of the two bracketing penalised solutions and of the other penalised
///   solutions met with at most max(4K, K + 40) changepoints (the window is halved until at
///   most 3000 positions remain). Only the restricted fallback
///   can return exact = false; its `lower_bound` (the Lagrangian dual bound, the maximum over
///   the β tried of G(β) − βK) brackets the true optimum: lower_bound <= Q*(K) <= cost. It
///   reports exact = true when cost meets that bound.
/// Sums of d² use double-double prefix sums (error-free transformations), so a quiet segment
/// after loud ones keeps its precision; reported costs are recomputed by direct summation
/// (segmentationCost). "Exact" means up to the rounding of the costs (relative ~1e-12).
///
/// All functions are pure and thread-safe; they allocate O(n) working memory
/// (O(K·n) for the dynamic-programme fallback).

#include <cstddef>
#include <span>
#include <vector>

namespace cep {

/// Tuning of the changepoint search.
struct ChangepointOptions {
  std::size_t min_length = 10;  ///< minimum segment length [samples], ≥ 1
  double epsilon = 1e-12;       ///< floor of the mean square in the segment cost, > 0
  /// Largest series on which the exact O(K n²) dynamic programme is used when the
  /// Lagrangian search cannot certify the K-changepoint optimum [samples].
  std::size_t exact_max_samples = 4000;
  /// Half-width of the neighbourhood searched around the bracketing solutions'
  /// changepoints by the restricted fallback on longer series [samples].
  std::size_t candidate_window = 25;
};

/// Outcome of a changepoint search.
struct ChangepointResult {
  std::vector<std::size_t> changepoints;  ///< first sample of each new segment, strictly ascending
  double cost = 0.0;         ///< segmentation cost (without any penalty), see segmentationCost
  bool exact = false;        ///< true when `cost` is provably the minimum of the problem solved
  double lower_bound = 0.0;  ///< proven lower bound of the minimum; equals `cost` when exact
};

/// Segmentation of `d` with exactly `count` changepoints (count + 1 segments, each at least
/// `min_length` samples) minimising the total RMS-level cost. `count` = 0 returns no
/// changepoints and the single-segment cost. See the file comment for the algorithm.
/// Throws InvalidArgument when (count + 1)·min_length > d.size(), min_length = 0, epsilon is
/// not a positive finite number, or a value of `d` is NaN or infinite (the message names it).
ChangepointResult findChangepoints(std::span<const double> d, std::size_t count, const ChangepointOptions& options = {});

/// Segmentation minimising cost + beta · (number of changepoints), exactly (PELT). The
/// returned `cost` excludes the penalty. Throws InvalidArgument when d.size() < min_length,
/// min_length = 0, beta is negative or not finite, epsilon is invalid, or `d` has a NaN/Inf.
ChangepointResult findChangepointsPenalized(std::span<const double> d, double beta, const ChangepointOptions& options = {});

/// Cost of the segmentation of `d` at `changepoints` (no minimum-length check): the sum over
/// segments of L · ln(max(epsilon, Σ d_i² / L)), summed directly in long double.
/// Throws InvalidArgument when d is empty, a value is NaN/Inf, epsilon is not positive and
/// finite, or the changepoints are not strictly ascending inside [1, d.size() − 1].
double segmentationCost(std::span<const double> d, std::span<const std::size_t> changepoints, double epsilon = 1e-12);

}  // namespace cep
