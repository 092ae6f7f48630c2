#include "cep/core/fast_svm_predictor.hpp"

// GCC 12 reports a false -Wmaybe-uninitialized inside its own AVX-512 intrinsics
// (_mm256_undefined_pd) when Eigen's AVX-512 exp and reductions are inlined here; keep -Werror
// builds usable.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <string>

#include "cep/core/error.hpp"

namespace cep {
namespace {

using VectorMap = Eigen::Map<Eigen::VectorXd>;
using ConstVectorMap = Eigen::Map<const Eigen::VectorXd>;

// Support vectors are stored in panels of kPanelRows SVs, each panel feature-major
// (panel[j * kPanelRows + r] = feature j of SV r), contiguous and 64-byte aligned, the last one
// padded with zero SVs. One panel's squared distances then accumulate in SIMD registers while the
// panel streams through once: the per-frame cost is bound by reading l x d doubles.
constexpr std::size_t kPanelRows = 32;

// ||x - sv_r||^2 for the kPanelRows SVs of one panel, summed over the features in index order
// like libsvm's k_function (no ||x||^2 + ||sv||^2 - 2 x.sv cancellation).
void panelSquaredDistances(const double* __restrict panel, const double* __restrict x, std::size_t d,
                           double* __restrict out) {
  double acc[kPanelRows] = {};
  for (std::size_t j = 0; j < d; ++j) {
    const double xj = x[j];
    const double* col = panel + j * kPanelRows;
    for (std::size_t r = 0; r < kPanelRows; ++r) {
      const double t = xj - col[r];
      acc[r] += t * t;
    }
  }
  for (std::size_t r = 0; r < kPanelRows; ++r) out[r] = acc[r];
}

// libsvm's own min/max templates; unlike std::min/max they return the second argument when the
// first is NaN, and reproducing them keeps the clamp identical.
double libsvmMin(double x, double y) { return (x < y) ? x : y; }
double libsvmMax(double x, double y) { return (x > y) ? x : y; }

// libsvm's sigmoid_predict: Platt's sigmoid 1 / (1 + exp(A f + B)), written so that 1 - p does
// not cancel catastrophically.
double sigmoidPredict(double decision_value, double a, double b) {
  const double fApB = decision_value * a + b;
  if (fApB >= 0) return std::exp(-fApB) / (1.0 + std::exp(-fApB));
  return 1.0 / (1 + std::exp(fApB));
}

// libsvm's multiclass_probability (Wu, Lin and Weng's method 2): pairwise coupling by the same
// fixed-point iteration, in the same operation order, with the same stopping rule. r, q are k x k
// row-major; p receives the k probabilities.
void multiclassProbability(int k, const double* r, double* q, double* qp, double* p) {
  const auto at = [k](int row, int col) { return static_cast<std::size_t>(row) * static_cast<std::size_t>(k) + col; };
  const int max_iter = std::max(100, k);
  const double eps = 0.005 / k;
  for (int t = 0; t < k; t++) {
    p[t] = 1.0 / k;
    q[at(t, t)] = 0;
    for (int j = 0; j < t; j++) {
      q[at(t, t)] += r[at(j, t)] * r[at(j, t)];
      q[at(t, j)] = q[at(j, t)];
    }
    for (int j = t + 1; j < k; j++) {
      q[at(t, t)] += r[at(j, t)] * r[at(j, t)];
      q[at(t, j)] = -r[at(j, t)] * r[at(t, j)];
    }
  }
  for (int iter = 0; iter < max_iter; iter++) {
    // stopping condition, recalculate Qp, pQp for numerical accuracy (as libsvm does)
    double pQp = 0;
    for (int t = 0; t < k; t++) {
      qp[t] = 0;
      for (int j = 0; j < k; j++) qp[t] += q[at(t, j)] * p[j];
      pQp += p[t] * qp[t];
    }
    double max_error = 0;
    for (int t = 0; t < k; t++) {
      const double error = std::fabs(qp[t] - pQp);
      if (error > max_error) max_error = error;
    }
    if (max_error < eps) break;

    for (int t = 0; t < k; t++) {
      const double diff = (-qp[t] + pQp) / q[at(t, t)];
      p[t] += diff;
      pQp = (pQp + diff * (diff * q[at(t, t)] + 2 * qp[t])) / (1 + diff) / (1 + diff);
      for (int j = 0; j < k; j++) {
        qp[j] = (qp[j] + diff * q[at(t, j)]) / (1 + diff);
        p[j] /= (1 + diff);
      }
    }
  }
}

}  // namespace

struct FastSvmPredictor::Impl {
  int k = 0;
  std::size_t pairs = 0;
  std::size_t features = 0;          // d
  std::size_t l = 0;                 // support vectors
  std::size_t panels = 0;            // ceil(l / kPanelRows)
  double gamma = 0.0;
  std::vector<int> labels;
  std::vector<Eigen::Index> start;   // first SV of each class
  std::vector<Eigen::Index> count;   // SVs of each class
  Eigen::VectorXd sv;                // panels x d x kPanelRows, see kPanelRows (Eigen storage: 64-byte aligned)
  std::vector<double> coef;          // (k-1) x l, row-major (libsvm's sv_coef)
  std::vector<double> rho, prob_a, prob_b;
};

FastSvmPredictor::FastSvmPredictor(const SvmModelData& data) {
  validateSvmModelData(data);
  if (data.prob_a.empty()) {
    throw ModelError("FastSvmPredictor: the model has no probability model (prob_a/prob_b empty)");
  }
  auto impl = std::make_shared<Impl>();
  impl->k = data.nr_class;
  impl->pairs = data.rho.size();
  impl->features = data.support_vectors.cols();
  impl->l = data.support_vectors.rows();
  impl->gamma = data.gamma;
  impl->labels = data.label;
  Eigen::Index s = 0;
  for (int n : data.n_sv) {
    impl->start.push_back(s);
    impl->count.push_back(n);
    s += n;
  }
  const FeatureMatrix& svs = data.support_vectors;
  impl->panels = (impl->l + kPanelRows - 1) / kPanelRows;
  impl->sv = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(impl->panels * impl->features * kPanelRows));
  for (std::size_t s_idx = 0; s_idx < impl->l; ++s_idx) {
    double* panel = impl->sv.data() + (s_idx / kPanelRows) * impl->features * kPanelRows;
    for (std::size_t j = 0; j < impl->features; ++j) panel[j * kPanelRows + s_idx % kPanelRows] = svs(s_idx, j);
  }
  for (const auto& row : data.sv_coef) impl->coef.insert(impl->coef.end(), row.begin(), row.end());
  impl->rho = data.rho;
  impl->prob_a = data.prob_a;
  impl->prob_b = data.prob_b;
  impl_ = std::move(impl);
}

FastSvmPredictor::Workspace FastSvmPredictor::makeWorkspace() const {
  Workspace ws;
  const auto k = static_cast<std::size_t>(impl_->k);
  ws.kernel_.assign(impl_->panels * kPanelRows, 0.0);
  ws.decision_.assign(impl_->pairs, 0.0);
  ws.pairwise_.assign(k * k, 0.0);
  ws.q_.assign(k * k, 0.0);
  ws.qp_.assign(k, 0.0);
  return ws;
}

std::size_t FastSvmPredictor::featureCount() const noexcept { return impl_->features; }
int FastSvmPredictor::classCount() const noexcept { return impl_->k; }
const std::vector<int>& FastSvmPredictor::labels() const noexcept { return impl_->labels; }
std::size_t FastSvmPredictor::supportVectorCount() const noexcept { return impl_->l; }

void FastSvmPredictor::computeDecisionValues(std::span<const double> x, Workspace& ws) const {
  const Impl& m = *impl_;
  if (x.size() != m.features) {
    throw InvalidArgument("FastSvmPredictor: input has " + std::to_string(x.size()) + " features, model expects " +
                          std::to_string(m.features));
  }
  const auto k = static_cast<std::size_t>(m.k);
  if (ws.kernel_.size() != m.panels * kPanelRows || ws.decision_.size() != m.pairs || ws.pairwise_.size() != k * k ||
      ws.q_.size() != k * k || ws.qp_.size() != k) {
    throw InvalidArgument("FastSvmPredictor: workspace was not made by a predictor of this model's shape");
  }
  for (std::size_t j = 0; j < x.size(); ++j) {
    if (!std::isfinite(x[j])) {
      throw InvalidArgument("FastSvmPredictor: feature " + std::to_string(j) + " is NaN or infinite");
    }
  }

  // Squared distances panel by panel. Consecutive frames walk the panels in opposite directions, so
  // the panels read last (up to the L2 cache's worth) are read first next time, still cached. Each
  // panel's result does not depend on the direction, so neither does the verdict.
  const std::size_t panel_size = m.features * kPanelRows;
  for (std::size_t i = 0; i < m.panels; ++i) {
    const std::size_t b = ws.reverse_ ? m.panels - 1 - i : i;
    panelSquaredDistances(m.sv.data() + b * panel_size, x.data(), m.features, ws.kernel_.data() + b * kPanelRows);
  }
  ws.reverse_ = !ws.reverse_;
  VectorMap kv(ws.kernel_.data(), static_cast<Eigen::Index>(m.l));
  kv.array() = (-m.gamma * kv.array()).exp();

  // libsvm's svm_predict_values: decision (i, j) sums class i's SVs with sv_coef[j-1] and class j's
  // SVs with sv_coef[i], minus rho, pairs in order (0,1), (0,2), ..., (k-2,k-1).
  const auto coef = [&](std::size_t row, std::size_t cls) {
    return ConstVectorMap(m.coef.data() + row * static_cast<std::size_t>(m.l) + m.start[cls], m.count[cls]);
  };
  std::size_t p = 0;
  for (std::size_t i = 0; i < k; ++i) {
    for (std::size_t j = i + 1; j < k; ++j) {
      double sum = coef(j - 1, i).dot(kv.segment(m.start[i], m.count[i]));
      sum += coef(i, j).dot(kv.segment(m.start[j], m.count[j]));
      ws.decision_[p] = sum - m.rho[p];
      ++p;
    }
  }
}

void FastSvmPredictor::decisionValues(std::span<const double> x, Workspace& ws, std::span<double> out) const {
  if (out.size() != impl_->pairs) {
    throw InvalidArgument("FastSvmPredictor::decisionValues: output has " + std::to_string(out.size()) +
                          " entries, expected " + std::to_string(impl_->pairs));
  }
  computeDecisionValues(x, ws);
  std::copy(ws.decision_.begin(), ws.decision_.end(), out.begin());
}

int FastSvmPredictor::predictProbability(std::span<const double> x, Workspace& ws,
                                         std::span<double> probabilities) const {
  const Impl& m = *impl_;
  const int k = m.k;
  if (probabilities.size() != static_cast<std::size_t>(k)) {
    throw InvalidArgument("FastSvmPredictor::predictProbability: output has " + std::to_string(probabilities.size()) +
                          " entries, model has " + std::to_string(k) + " classes");
  }
  computeDecisionValues(x, ws);

  // libsvm's svm_predict_probability from here on, operation for operation.
  const double min_prob = 1e-7;
  double* r = ws.pairwise_.data();
  const auto at = [k](int row, int col) { return static_cast<std::size_t>(row) * static_cast<std::size_t>(k) + col; };
  std::size_t pair = 0;
  for (int i = 0; i < k; i++) {
    for (int j = i + 1; j < k; j++) {
      r[at(i, j)] = libsvmMin(libsvmMax(sigmoidPredict(ws.decision_[pair], m.prob_a[pair], m.prob_b[pair]), min_prob),
                              1 - min_prob);
      r[at(j, i)] = 1 - r[at(i, j)];
      ++pair;
    }
  }
  if (k == 2) {
    probabilities[0] = r[at(0, 1)];
    probabilities[1] = r[at(1, 0)];
  } else {
    multiclassProbability(k, r, ws.q_.data(), ws.qp_.data(), probabilities.data());
  }
  int best = 0;
  for (int i = 1; i < k; i++) {
    if (probabilities[static_cast<std::size_t>(i)] > probabilities[static_cast<std::size_t>(best)]) best = i;
  }
  return m.labels[static_cast<std::size_t>(best)];
}

}  // namespace cep
