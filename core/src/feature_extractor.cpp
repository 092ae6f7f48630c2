#include "cep/core/feature_extractor.hpp"

// GCC 12 reports false -Wmaybe-uninitialized warnings inside its own AVX-512 intrinsics as Eigen inlines them.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <Eigen/Core>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <sstream>
#include <string>
#include <string_view>

#include "cep/core/error.hpp"

namespace cep {
namespace {

using ColMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor>;

/// The 12 per-channel blocks, in feature order.
constexpr std::array<std::string_view, 12> kChannelFeatureNames = {
    "mean", "std", "max", "range", "median", "hjorth", "entropy", "energy", "skew", "autocorr", "fft_phase", "fft_amp"};
enum ChannelFeature : std::size_t {
  kMean, kStd, kMax, kRange, kMedian, kHjorth, kEntropy, kEnergy, kSkew, kAutocorr, kFftPhase, kFftAmp, kBlockCount
};
static_assert(kBlockCount == kChannelFeatureNames.size());

constexpr std::array<std::string_view, 3> kAxisNames = {"x", "y", "z"};
constexpr std::array<std::string_view, 3> kPositionNames = {"px", "py", "pz"};
constexpr std::array<std::string_view, kJointCount> kJointAngleNames = {"q1", "q2", "q3", "q4", "q5", "q6", "q7"};

/// cos and sin of 2π r/n for 0 <= r < n, exact where they are 0 or ±1 (so X_0 and X_{n/2} come
/// out exactly real).
double unitCos(std::size_t r, std::size_t n) {
  if (r == 0) return 1.0;
  if (2 * r == n) return -1.0;
  if (4 * r == n || 4 * r == 3 * n) return 0.0;
  return std::cos(2.0 * std::numbers::pi * static_cast<double>(r) / static_cast<double>(n));
}
double unitSin(std::size_t r, std::size_t n) {
  if (r == 0 || 2 * r == n) return 0.0;
  if (4 * r == n) return 1.0;
  if (4 * r == 3 * n) return -1.0;
  return std::sin(2.0 * std::numbers::pi * static_cast<double>(r) / static_cast<double>(n));
}

/// Replaces `old_value` (present) by `value` in the ascending array [b, b+n), keeping it sorted.
void replaceSorted(double* b, std::size_t n, double old_value, double value) {
  double* e = b + n;
  double* i = std::lower_bound(b, e, old_value);
  if (value >= old_value) {
    double* j = std::upper_bound(i + 1, e, value);
    std::copy(i + 1, j, i);
    *(j - 1) = value;
  } else {
    double* j = std::upper_bound(b, i, value);
    std::copy_backward(j, i, i + 1);
    *j = value;
  }
}

/// Inserts `value` into the ascending array [b, b+n) (which has room for one more).
void insertSorted(double* b, std::size_t n, double value) {
  double* j = std::upper_bound(b, b + n, value);
  std::copy_backward(j, b + n, b + n + 1);
  *j = value;
}

}  // namespace

void FeatureConfig::validate() const {
  if (window < 4 || window > kMaxFeatureWindow) {
    throw InvalidArgument("FeatureConfig: window must be 4.." + std::to_string(kMaxFeatureWindow) + " samples, got " +
                          std::to_string(window));
  }
  if (lag < 1 || lag >= window) {
    throw InvalidArgument("FeatureConfig: lag must satisfy 1 <= lag < window (" + std::to_string(window) + "), got " +
                          std::to_string(lag));
  }
  if (!std::isfinite(omega_max_hz) || omega_max_hz <= 0.0) {
    std::ostringstream msg;
    msg << "FeatureConfig: omega_max_hz must be a finite frequency > 0 Hz, got " << omega_max_hz;
    throw InvalidArgument(msg.str());
  }
  if (!std::isfinite(sample_rate_hz) || sample_rate_hz <= 0.0) {
    std::ostringstream msg;
    msg << "FeatureConfig: sample_rate_hz must be a finite rate > 0 Hz, got " << sample_rate_hz;
    throw InvalidArgument(msg.str());
  }
}

std::vector<std::string> featureNames(const ChannelSet& channels) {
  std::vector<std::string> names;
  for (std::string_view feature : kChannelFeatureNames) {
    for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
      if (channels.hasSensor(c)) names.push_back(std::string(feature) + "_" + std::string(kSensorChannelNames[c]));
    }
  }
  if (channels.position) names.insert(names.end(), {"speed", "accel"});
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
    if (channels.hasSensor(c)) names.push_back("snd_" + std::string(kSensorChannelNames[c]));
  }
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (channels.tau[j] && channels.joint[j]) names.push_back("work_j" + std::to_string(j + 1));
  }
  for (std::size_t d = 0; d < 3; ++d) {
    if (channels.wrench[d] && channels.position) names.push_back("work_f" + std::string(kAxisNames[d]));
  }
  for (std::size_t d = 0; d < 3; ++d) {
    if (channels.wrench[3 + d] && channels.orientation) names.push_back("work_m" + std::string(kAxisNames[d]));
  }
  return names;
}

struct FeatureExtractor::Workspace {
  /// One work feature: the per-sample increment it integrates and the sensor column it multiplies.
  struct WorkTerm {
    enum class Kind { kJoint, kForce, kMoment } kind;
    std::size_t dim;          ///< joint index (0..6) or Cartesian axis (0..2)
    Eigen::Index sensor_col;  ///< column of the multiplying sensor channel among the present ones
  };

  // Layout, fixed at construction.
  std::vector<std::size_t> sensors;  ///< present sensor channel ids (0..12), ascending
  std::vector<WorkTerm> work;
  Eigen::Index n = 0;          ///< window length N
  Eigen::Index m = 0;          ///< present sensor channels
  Eigen::Index bins = 0;       ///< floor(N/2) + 1: bins of the positive spectrum
  Eigen::Index pairs = 0;      ///< floor((N-1)/2): sample pairs (i, N-i) folded for the DFT
  Eigen::Index even_rows = 0;  ///< 1 + pairs + (N even): rows of the folded symmetric part
  Eigen::Index band = 0;       ///< bins k = 0.. with k·fs/N <= omega_max
  Eigen::Index lag = 0;
  double dt = 0.0;             ///< sample period [s]
  ColMatrix dft_cos;           ///< bins × even_rows: cos(2πki/N)
  ColMatrix dft_nsin;          ///< bins × pairs: −sin(2πki/N)

  // State, cleared by reset().
  std::size_t count = 0;       ///< frames since reset, saturating at N+1
  Eigen::Index newest = 0;     ///< ring slot (0..N-1) of the newest frame
  ColMatrix ring;              ///< 2N × (2m + work): every sample at its slot and slot+N, so a window is contiguous
  ColMatrix sorted;            ///< N × m: each channel's window values in ascending order
  Eigen::VectorXd evicted;     ///< m: the values that left the window at the latest push
  std::array<double, kJointCount> prev_q{};
  std::array<double, 4> prev_o{};
  std::array<std::array<double, 3>, 2> prev_p{};  ///< p_{t-1}, p_{t-2}
  double speed = 0.0;
  double accel = 0.0;
  ColMatrix prev_re, prev_im, prev_mag;  ///< band × m: X_k of the previous window

  // Scratch, fully rewritten for every window. All of it is Eigen-allocated (aligned), so each
  // computation sees the same memory alignment for every window and every extractor.
  ColMatrix window;         ///< N × m, oldest sample first
  ColMatrix entropy_terms;  ///< N × m: x² ln x²
  ColMatrix increments;     ///< N × work: Δq, Δp or ω·dt of each sample
  ColMatrix diff;           ///< (N−1) × m: first differences
  Eigen::RowVectorXd shifted_mean;  ///< m: mean of x − x_0
  Eigen::RowVectorXd mean;          ///< m
  ColMatrix deviation;      ///< N × m: (x − x_0) − shifted_mean
  ColMatrix diff2;          ///< (N−2) × m: second differences
  ColMatrix even_part;      ///< even_rows × m: folded deviation
  ColMatrix odd_part;       ///< pairs × m
  ColMatrix re, im, magnitude;  ///< bins × m
  ColMatrix snd_terms;      ///< band × m: |X_k(t)| − |X_k(t−1)|
};

namespace {

/// Folds each column y of `in` by the symmetry of the DFT of a real sequence:
/// even = [y_0, y_i + y_{n−i} (i = 1..pairs), y_{n/2} (even n)], odd = [y_i − y_{n−i}].
template <typename In, typename Even, typename Odd>
void foldColumns(const In& in, Eigen::Index pairs, Even&& even, Odd&& odd) {
  const Eigen::Index n = in.rows();
  even.row(0) = in.row(0);
  even.middleRows(1, pairs) = in.middleRows(1, pairs) + in.bottomRows(pairs).colwise().reverse();
  if (n % 2 == 0) even.row(pairs + 1) = in.row(n / 2);
  odd = in.middleRows(1, pairs) - in.bottomRows(pairs).colwise().reverse();
}

}  // namespace

FeatureExtractor::FeatureExtractor(const FeatureConfig& config, const ChannelSet& channels)
    : config_(config), channels_(channels), ws_(std::make_unique<Workspace>()) {
  config_.validate();
  Workspace& ws = *ws_;
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
    if (channels_.hasSensor(c)) ws.sensors.push_back(c);
  }
  if (ws.sensors.empty()) {
    throw InvalidArgument("FeatureExtractor: the channel set has no sensor channel (tau_ext or wrench)");
  }
  names_ = featureNames(channels_);
  features_.assign(names_.size(), 0.0);
  const auto column = [&ws](std::size_t sensor) {
    return static_cast<Eigen::Index>(std::find(ws.sensors.begin(), ws.sensors.end(), sensor) - ws.sensors.begin());
  };
  using Kind = Workspace::WorkTerm::Kind;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (channels_.tau[j] && channels_.joint[j]) ws.work.push_back({Kind::kJoint, j, column(j)});
  }
  for (std::size_t d = 0; d < 3; ++d) {
    if (channels_.wrench[d] && channels_.position) ws.work.push_back({Kind::kForce, d, column(kJointCount + d)});
  }
  for (std::size_t d = 0; d < 3; ++d) {
    if (channels_.wrench[3 + d] && channels_.orientation) {
      ws.work.push_back({Kind::kMoment, d, column(kJointCount + 3 + d)});
    }
  }

  const std::size_t n = config_.window;
  ws.n = static_cast<Eigen::Index>(n);
  ws.m = static_cast<Eigen::Index>(ws.sensors.size());
  ws.bins = static_cast<Eigen::Index>(n / 2 + 1);
  ws.pairs = static_cast<Eigen::Index>((n - 1) / 2);
  ws.even_rows = 1 + ws.pairs + (n % 2 == 0 ? 1 : 0);
  ws.lag = static_cast<Eigen::Index>(config_.lag);
  ws.dt = 1.0 / config_.sample_rate_hz;
  ws.band = 0;
  while (ws.band < ws.bins &&
         static_cast<double>(ws.band) * config_.sample_rate_hz / static_cast<double>(n) <= config_.omega_max_hz) {
    ++ws.band;
  }

  // Re X_k = Σ even_i cos(2πki/n), Im X_k = −Σ odd_i sin(2πki/n): the DFT of a real window in half the
  // multiply-adds of the plain one, and exact for every window (no sliding update that drifts).
  ws.dft_cos.resize(ws.bins, ws.even_rows);
  ws.dft_nsin.resize(ws.bins, ws.pairs);
  for (std::size_t k = 0; k < n / 2 + 1; ++k) {
    for (std::size_t i = 0; i < static_cast<std::size_t>(ws.even_rows); ++i) {
      const std::size_t sample = i <= static_cast<std::size_t>(ws.pairs) ? i : n / 2;
      ws.dft_cos(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(i)) = unitCos((k * sample) % n, n);
    }
    for (std::size_t i = 1; i <= static_cast<std::size_t>(ws.pairs); ++i) {
      ws.dft_nsin(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(i - 1)) = -unitSin((k * i) % n, n);
    }
  }

  const Eigen::Index m = ws.m;
  const auto nw = static_cast<Eigen::Index>(ws.work.size());
  ws.ring.resize(2 * ws.n, 2 * m + nw);
  ws.sorted.resize(ws.n, m);
  ws.evicted.resize(m);
  ws.prev_re.resize(ws.band, m);
  ws.prev_im.resize(ws.band, m);
  ws.prev_mag.resize(ws.band, m);
  ws.window.resize(ws.n, m);
  ws.entropy_terms.resize(ws.n, m);
  ws.increments.resize(ws.n, nw);
  ws.diff.resize(ws.n - 1, m);
  ws.shifted_mean.resize(m);
  ws.mean.resize(m);
  ws.deviation.resize(ws.n, m);
  ws.diff2.resize(ws.n - 2, m);
  ws.even_part.resize(ws.even_rows, m);
  ws.odd_part.resize(ws.pairs, m);
  ws.re.resize(ws.bins, m);
  ws.im.resize(ws.bins, m);
  ws.magnitude.resize(ws.bins, m);
  ws.snd_terms.resize(ws.band, m);
  reset();
}

FeatureExtractor::~FeatureExtractor() = default;
FeatureExtractor::FeatureExtractor(FeatureExtractor&& other) noexcept = default;
FeatureExtractor& FeatureExtractor::operator=(FeatureExtractor&& other) noexcept = default;

FeatureExtractor::FeatureExtractor(const FeatureExtractor& other)
    : config_(other.config_),
      channels_(other.channels_),
      names_(other.names_),
      features_(other.features_),
      ws_(std::make_unique<Workspace>(*other.ws_)) {}

FeatureExtractor& FeatureExtractor::operator=(const FeatureExtractor& other) {
  if (this != &other) *this = FeatureExtractor(other);
  return *this;
}

void FeatureExtractor::reset() noexcept {
  Workspace& ws = *ws_;
  ws.count = 0;
  ws.newest = ws.n - 1;
  ws.ring.setZero();
  ws.sorted.setZero();
  ws.evicted.setZero();
  ws.prev_re.setZero();
  ws.prev_im.setZero();
  ws.prev_mag.setZero();
  ws.prev_q.fill(0.0);
  ws.prev_o = {1.0, 0.0, 0.0, 0.0};
  ws.prev_p = {};
  ws.speed = ws.accel = 0.0;
  std::fill(features_.begin(), features_.end(), 0.0);
}

void FeatureExtractor::requireFinite(const Frame& frame) const {
  const auto fail = [&frame](std::string_view what) {
    std::ostringstream msg;
    msg << "FeatureExtractor::push: " << what << " is not finite in the frame at t=" << frame.t << " s";
    throw InvalidArgument(msg.str());
  };
  for (std::size_t c : ws_->sensors) {
    if (!std::isfinite(sensorChannel(frame, c))) fail(kSensorChannelNames[c]);
  }
  if (channels_.position) {
    for (std::size_t d = 0; d < 3; ++d) {
      if (!std::isfinite(frame.p[d])) fail(kPositionNames[d]);
    }
  }
  if (channels_.orientation) {
    for (double v : frame.o) {
      if (!std::isfinite(v)) fail("orientation quaternion o");
    }
  }
  for (const auto& w : ws_->work) {
    if (w.kind == Workspace::WorkTerm::Kind::kJoint && !std::isfinite(frame.q[w.dim])) fail(kJointAngleNames[w.dim]);
  }
}

bool FeatureExtractor::push(const Frame& frame) {
  requireFinite(frame);
  Workspace& ws = *ws_;
  const Eigen::Index n = ws.n;
  const Eigen::Index m = ws.m;
  const Eigen::Index slot = (ws.newest + 1) % n;
  const bool full_before = ws.count >= static_cast<std::size_t>(n);
  const auto filled = static_cast<std::size_t>(std::min<Eigen::Index>(static_cast<Eigen::Index>(ws.count), n));

  for (Eigen::Index c = 0; c < m; ++c) {
    const double x = sensorChannel(frame, ws.sensors[static_cast<std::size_t>(c)]);
    double* sorted = ws.sorted.col(c).data();
    if (full_before) {
      const double leaving = ws.ring(slot, c);
      ws.evicted(c) = leaving;
      replaceSorted(sorted, static_cast<std::size_t>(n), leaving, x);
    } else {
      insertSorted(sorted, filled, x);
    }
    ws.ring(slot, c) = ws.ring(slot + n, c) = x;
    // x² ln x², cached per sample so that the entropy of a window costs no logarithm.
    const double x2 = x * x;
    ws.ring(slot, m + c) = ws.ring(slot + n, m + c) = x2 > 0.0 ? x2 * std::log(x2) : 0.0;
  }

  // Per-sample increments integrated by the work features: Δq_j, Δp_d and ω·dt = 2·Im(o_t ⊗ conj(o_{t-1})).
  const bool has_prev = ws.count > 0;
  std::array<double, 3> rotation{};
  if (has_prev && channels_.orientation) {
    std::array<double, 4> a = frame.o;
    const std::array<double, 4>& b = ws.prev_o;
    if (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] < 0.0) {
      for (double& v : a) v = -v;
    }
    // Vector part of a ⊗ conj(b) = b0·a_v − a0·b_v − a_v × b_v.
    rotation = {2.0 * (b[0] * a[1] - a[0] * b[1] - (a[2] * b[3] - a[3] * b[2])),
                2.0 * (b[0] * a[2] - a[0] * b[2] - (a[3] * b[1] - a[1] * b[3])),
                2.0 * (b[0] * a[3] - a[0] * b[3] - (a[1] * b[2] - a[2] * b[1]))};
  }
  for (std::size_t w = 0; w < ws.work.size(); ++w) {
    double delta = 0.0;
    if (has_prev) {
      const auto& term = ws.work[w];
      switch (term.kind) {
        case Workspace::WorkTerm::Kind::kJoint: delta = frame.q[term.dim] - ws.prev_q[term.dim]; break;
        case Workspace::WorkTerm::Kind::kForce: delta = frame.p[term.dim] - ws.prev_p[0][term.dim]; break;
        case Workspace::WorkTerm::Kind::kMoment: delta = rotation[term.dim]; break;
      }
    }
    const Eigen::Index col = 2 * m + static_cast<Eigen::Index>(w);
    ws.ring(slot, col) = ws.ring(slot + n, col) = delta;
  }

  if (channels_.position && ws.count >= 2) {
    double v2 = 0.0;
    double a2 = 0.0;
    for (std::size_t d = 0; d < 3; ++d) {
      const double v = (frame.p[d] - ws.prev_p[0][d]) / ws.dt;
      const double acc = (frame.p[d] - 2.0 * ws.prev_p[0][d] + ws.prev_p[1][d]) / (ws.dt * ws.dt);
      v2 += v * v;
      a2 += acc * acc;
    }
    ws.speed = std::sqrt(v2);
    ws.accel = std::sqrt(a2);
  }
  ws.prev_q = frame.q;
  ws.prev_o = frame.o;
  ws.prev_p[1] = ws.prev_p[0];
  ws.prev_p[0] = frame.p;
  ws.newest = slot;
  if (ws.count <= static_cast<std::size_t>(n)) ++ws.count;
  if (ws.count < static_cast<std::size_t>(n)) return false;
  computeWindowFeatures();
  return true;
}

void FeatureExtractor::computeWindowFeatures() {
  Workspace& ws = *ws_;
  const Eigen::Index n = ws.n;
  const Eigen::Index m = ws.m;
  const auto nd = static_cast<double>(n);
  const Eigen::Index oldest = ws.newest + 1;  // row of the oldest window sample in the doubled ring
  const bool has_prev_window = ws.count > static_cast<std::size_t>(n);
  const auto um = static_cast<std::size_t>(m);

  ws.window = ws.ring.block(oldest, 0, n, m);
  ws.entropy_terms = ws.ring.block(oldest, m, n, m);
  ws.increments = ws.ring.block(oldest, 2 * m, n, ws.increments.cols());
  ws.diff = ws.window.bottomRows(n - 1) - ws.window.topRows(n - 1);
  ws.diff2 = ws.diff.bottomRows(n - 2) - ws.diff.topRows(n - 2);

  // Moments about a shift by the oldest sample: exact for a constant window, and better conditioned
  // for a signal with a large offset.
  ws.shifted_mean = (ws.window.rowwise() - ws.window.row(0)).colwise().sum() / nd;
  ws.mean = ws.window.row(0) + ws.shifted_mean;
  ws.deviation = (ws.window.rowwise() - ws.window.row(0)).rowwise() - ws.shifted_mean;

  // DFT of every channel, bins 0..n/2. X_k for k >= 1 is that of the deviation from the mean, which is
  // the same number without the rounding error of a large offset (eps·n·|offset| on every bin).
  foldColumns(ws.deviation, ws.pairs, ws.even_part, ws.odd_part);
  ws.re.noalias() = ws.dft_cos * ws.even_part;
  ws.im.noalias() = ws.dft_nsin * ws.odd_part;
  ws.re.row(0) = nd * ws.mean;
  ws.im.row(0).setZero();
  ws.magnitude = (ws.re.array().square() + ws.im.array().square()).sqrt().matrix();

  // SND terms |X_k(t)| − |X_k(t−1)| = (|X|² − |Y|²) / (|X| + |Y|), the numerator as
  // (Re X − Re Y)(Re X + Re Y) + (Im X − Im Y)(Im X + Im Y): no cancellation of the two large sums S.
  // X_0(t) − X_0(t−1) is exactly x_newest − x_evicted (the window sums telescope).
  if (has_prev_window) {
    const auto re = ws.re.topRows(ws.band).array();
    const auto im = ws.im.topRows(ws.band).array();
    const auto pre = ws.prev_re.array();
    const auto pim = ws.prev_im.array();
    const auto den = ws.magnitude.topRows(ws.band).array() + ws.prev_mag.array();
    ws.snd_terms = (den > 0.0).select(((re - pre) * (re + pre) + (im - pim) * (im + pim)) / den, 0.0).matrix();
    ws.snd_terms.row(0) = ((ws.window.row(n - 1) - ws.evicted.transpose()).array() * (re.row(0) + pre.row(0)) /
                           den.row(0))
                              .matrix();
    for (Eigen::Index c = 0; c < m; ++c) {
      if (!(den(0, c) > 0.0)) ws.snd_terms(0, c) = 0.0;
    }
  }

  double* out = features_.data();
  const std::size_t snd_offset = kBlockCount * um + (channels_.position ? 2 : 0);
  const double tie_scale = kFeatureDegenerateTolerance * nd;

  for (Eigen::Index c = 0; c < m; ++c) {
    const auto uc = static_cast<std::size_t>(c);
    const auto x = ws.window.col(c);
    const auto sorted = ws.sorted.col(c);
    const double lo = sorted(0);
    const double hi = sorted(n - 1);
    const double median = (n % 2 == 1) ? sorted(n / 2) : 0.5 * (sorted(n / 2 - 1) + sorted(n / 2));
    const double scale = std::max(std::abs(lo), std::abs(hi));
    const double zero_std = kFeatureDegenerateTolerance * scale;

    const auto dev = ws.deviation.col(c);
    const double sum_sq = dev.squaredNorm();
    const double sum_cube = (dev.array().square() * dev.array()).sum();
    const double std_x = std::sqrt(sum_sq / nd);
    const bool flat = std_x <= zero_std;

    const auto dx = ws.diff.col(c);
    const auto ddx = ws.diff2.col(c);
    const double mean_dx = dx.sum() / static_cast<double>(n - 1);
    const double std_dx = std::sqrt((dx.array() - mean_dx).square().sum() / static_cast<double>(n - 1));
    const double mean_ddx = ddx.sum() / static_cast<double>(n - 2);
    const double std_ddx = std::sqrt((ddx.array() - mean_ddx).square().sum() / static_cast<double>(n - 2));
    const bool hjorth_degenerate = flat || std_dx <= zero_std || std_ddx <= zero_std;

    const double energy = x.squaredNorm();
    const double entropy_sum = ws.entropy_terms.col(c).sum();
    const double entropy = energy > 0.0 ? std::max(0.0, std::log(energy) - entropy_sum / energy) : 0.0;
    const double autocov = dev.head(n - ws.lag).dot(dev.tail(n - ws.lag));

    // Dominant bin over k = 1..n/2; bins within the tolerance of the peak are tied (smallest k wins).
    const auto mag = ws.magnitude.col(c);
    const double peak = mag.tail(ws.bins - 1).maxCoeff();
    const double tie = tie_scale * scale;
    double phase = 0.0;
    double amplitude = 0.0;
    if (peak > tie) {
      Eigen::Index k = 1;
      while (mag(k) < peak - tie) ++k;
      phase = std::atan2(ws.im(k, c) + 0.0, ws.re(k, c));  // + 0.0 turns the −0 of a real bin into +0
      amplitude = mag(k) / nd;
    }

    const double snd = has_prev_window ? ws.snd_terms.col(c).sum() / ws.dt : 0.0;

    out[kMean * um + uc] = ws.mean(c);
    out[kStd * um + uc] = flat ? 0.0 : std_x;
    out[kMax * um + uc] = hi;
    out[kRange * um + uc] = hi - lo;
    out[kMedian * um + uc] = median;
    out[kHjorth * um + uc] = hjorth_degenerate ? 0.0 : (std_ddx / std_dx) / (std_dx / std_x);
    out[kEntropy * um + uc] = entropy;
    out[kEnergy * um + uc] = energy * ws.dt;
    out[kSkew * um + uc] = flat ? 0.0 : (sum_cube / nd) / (std_x * std_x * std_x);
    out[kAutocorr * um + uc] = flat ? 0.0 : autocov / sum_sq;
    out[kFftPhase * um + uc] = phase;
    out[kFftAmp * um + uc] = amplitude;
    out[snd_offset + uc] = snd;
  }
  ws.prev_re = ws.re.topRows(ws.band);
  ws.prev_im = ws.im.topRows(ws.band);
  ws.prev_mag = ws.magnitude.topRows(ws.band);

  if (channels_.position) {
    out[kBlockCount * um] = ws.speed;
    out[kBlockCount * um + 1] = ws.accel;
  }
  // Work over i = 2..n of the window: the increment of sample i times the sensor value at sample i.
  double* work_out = out + snd_offset + um;
  for (std::size_t w = 0; w < ws.work.size(); ++w) {
    const auto col = static_cast<Eigen::Index>(w);
    work_out[w] = ws.increments.col(col).tail(n - 1).dot(ws.window.col(ws.work[w].sensor_col).tail(n - 1));
  }
}

FeatureMatrix extractFeatures(const Recording& recording, const FeatureConfig& config, std::size_t* first_index) {
  FeatureMatrix m = extractFeatures(recording, config, recording.channels);
  if (first_index != nullptr) *first_index = config.window - 1;
  return m;
}

FeatureMatrix extractFeatures(const Recording& recording, const FeatureConfig& config, const ChannelSet& channels) {
  if (!recording.channels.covers(channels)) {
    throw InvalidArgument("extractFeatures: the recording lacks channels " + recording.channels.missing(channels));
  }
  FeatureExtractor extractor(config, channels);
  const std::size_t n = config.window;
  const std::size_t rows = recording.frames.size() >= n ? recording.frames.size() - n + 1 : 0;
  FeatureMatrix matrix(rows, extractor.featureCount());
  if (rows == 0) return matrix;
  const double rate = recording.sampleRateHz();
  if (std::abs(rate - config.sample_rate_hz) > 0.01 * config.sample_rate_hz) {
    std::ostringstream msg;
    msg << "extractFeatures: the recording's sample rate " << rate << " Hz does not match FeatureConfig::sample_rate_hz "
        << config.sample_rate_hz << " Hz";
    throw InvalidArgument(msg.str());
  }
  std::size_t row = 0;
  for (const Frame& frame : recording.frames) {
    if (extractor.push(frame)) {
      const auto f = extractor.features();
      std::copy(f.begin(), f.end(), matrix.row(row).begin());
      ++row;
    }
  }
  return matrix;
}

}  // namespace cep
