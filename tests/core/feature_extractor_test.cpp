#include "cep/core/feature_extractor.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <numbers>
#include <optional>
#include <random>
#include <set>
#include <span>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "cep/core/error.hpp"
#include "support/alloc_counter.hpp"
#include "support/test_data.hpp"

namespace cep {
namespace {

// ---------------------------------------------------------------------------------------------
// A naive re-implementation of SPEC §4, written straight from the formulas (loops, std::sort,
// a plain DFT with std::complex), with the degenerate-window conventions of feature_extractor.hpp.
// ---------------------------------------------------------------------------------------------

constexpr double kNaiveTolerance = 1e-10;  // the documented degenerate-window tolerance
const char* const kNaiveSensors[13] = {"tau1", "tau2", "tau3", "tau4", "tau5", "tau6", "tau7",
                                       "fx",   "fy",   "fz",   "mx",   "my",   "mz"};
using NamedValues = std::vector<std::pair<std::string, double>>;

double naiveSensor(const Frame& f, int c) { return c < 7 ? f.tau_ext[c] : f.w[c - 7]; }

double naiveMean(const std::vector<double>& y) {
  double s = 0.0;
  for (double v : y) s += v;
  return s / static_cast<double>(y.size());
}

double naivePopulationStd(const std::vector<double>& y) {
  const double mean = naiveMean(y);
  double s = 0.0;
  for (double v : y) s += (v - mean) * (v - mean);
  return std::sqrt(s / static_cast<double>(y.size()));
}

std::vector<double> naiveDiff(const std::vector<double>& y) {
  std::vector<double> d;
  for (std::size_t i = 1; i < y.size(); ++i) d.push_back(y[i] - y[i - 1]);
  return d;
}

std::vector<std::complex<double>> naiveDft(const std::vector<double>& x) {
  const std::size_t n = x.size();
  std::vector<std::complex<double>> spectrum(n / 2 + 1);  // the positive spectrum is all we need
  for (std::size_t k = 0; k <= n / 2; ++k) {
    std::complex<double> sum = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double angle = -2.0 * std::numbers::pi * static_cast<double>((k * i) % n) / static_cast<double>(n);
      sum += x[i] * std::polar(1.0, angle);
    }
    spectrum[k] = sum;
  }
  spectrum[0] = {spectrum[0].real(), 0.0};  // real by symmetry
  if (n % 2 == 0) spectrum[n / 2] = {spectrum[n / 2].real(), 0.0};
  return spectrum;
}

/// (S(t) − S(t−1)) / dt with S = Σ_{k: k·fs/n <= omega_max} |X_k| over k = 0..n/2, evaluated per bin as
/// (|X_k|² − |Y_k|²) / (|X_k| + |Y_k|) = Re(D_k·conj(X_k + Y_k)) / (|X_k| + |Y_k|), D = DFT(now − before),
/// which avoids the cancellation of the two large sums.
double naiveSnd(const std::vector<double>& now, const std::vector<double>& before, double omega_max, double rate) {
  const std::size_t n = now.size();
  std::vector<double> change(n);
  for (std::size_t i = 0; i < n; ++i) change[i] = now[i] - before[i];
  const auto x = naiveDft(now);
  const auto y = naiveDft(before);
  const auto d = naiveDft(change);
  double s = 0.0;
  for (std::size_t k = 0; k <= n / 2; ++k) {
    if (static_cast<double>(k) * rate / static_cast<double>(n) > omega_max) continue;
    const double den = std::abs(x[k]) + std::abs(y[k]);
    if (den > 0.0) s += (d[k] * std::conj(x[k] + y[k])).real() / den;
  }
  return s * rate;
}

/// mean std max range median hjorth entropy energy skew autocorr fft_phase fft_amp of one window.
std::vector<double> naiveChannelFeatures(const std::vector<double>& x, std::size_t lag, double dt) {
  const std::size_t n = x.size();
  const double nd = static_cast<double>(n);
  double scale = 0.0;
  for (double v : x) scale = std::max(scale, std::abs(v));
  const double zero = kNaiveTolerance * scale;
  const double mean = naiveMean(x);
  const double sd = naivePopulationStd(x);
  const bool flat = sd <= zero;
  const double max = *std::max_element(x.begin(), x.end());
  const double min = *std::min_element(x.begin(), x.end());
  std::vector<double> sorted = x;
  std::sort(sorted.begin(), sorted.end());
  const double median = n % 2 == 1 ? sorted[n / 2] : (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0;

  const auto dx = naiveDiff(x);
  const auto ddx = naiveDiff(dx);
  const double sdx = naivePopulationStd(dx);
  const double sddx = naivePopulationStd(ddx);
  double hjorth = 0.0;
  if (!flat && sdx > zero && sddx > zero) {
    const double mobility_x = sdx / sd;
    const double mobility_dx = sddx / sdx;
    hjorth = mobility_dx / mobility_x;
  }

  double total = 0.0;
  for (double v : x) total += v * v;
  double entropy = 0.0;
  if (total > 0.0) {
    for (double v : x) {
      const double p = v * v / total;
      if (p > 0.0) entropy -= p * std::log(p);
    }
  }
  const double energy = total * dt;

  double m3 = 0.0;
  double den = 0.0;
  for (double v : x) {
    m3 += (v - mean) * (v - mean) * (v - mean);
    den += (v - mean) * (v - mean);
  }
  m3 /= nd;
  const double skew = flat ? 0.0 : m3 / (sd * sd * sd);
  double num = 0.0;
  for (std::size_t i = 0; i + lag < n; ++i) num += (x[i] - mean) * (x[i + lag] - mean);
  const double autocorr = flat ? 0.0 : num / den;

  const auto spectrum = naiveDft(x);
  double peak = 0.0;
  for (std::size_t k = 1; k <= n / 2; ++k) peak = std::max(peak, std::abs(spectrum[k]));
  const double tie = kNaiveTolerance * nd * scale;
  double phase = 0.0;
  double amp = 0.0;
  if (peak > tie) {
    std::size_t k = 1;
    while (std::abs(spectrum[k]) < peak - tie) ++k;
    phase = std::atan2(spectrum[k].imag(), spectrum[k].real());
    amp = std::abs(spectrum[k]) / nd;
  }
  return {mean, flat ? 0.0 : sd, max, max - min, median, hjorth, entropy, energy, skew, autocorr, phase, amp};
}

/// All features (with their names) of the window of frames[end-N+1 .. end]; `first` is the first
/// frame of the stream (the SND of the first window is 0).
NamedValues naiveFeatures(const std::vector<Frame>& frames, std::size_t end, const FeatureConfig& cfg,
                          const ChannelSet& ch, std::size_t first = 0) {
  const std::size_t n = cfg.window;
  const std::size_t begin = end + 1 - n;
  const double dt = 1.0 / cfg.sample_rate_hz;
  const char* const blocks[12] = {"mean", "std",  "max",  "range",    "median",    "hjorth",
                                  "entropy", "energy", "skew", "autocorr", "fft_phase", "fft_amp"};
  std::vector<std::vector<double>> per(13);
  std::vector<std::vector<double>> windows(13);
  for (int c = 0; c < 13; ++c) {
    for (std::size_t i = begin; i <= end; ++i) windows[c].push_back(naiveSensor(frames[i], c));
    per[c] = naiveChannelFeatures(windows[c], cfg.lag, dt);
  }
  const auto present = [&ch](int c) { return c < 7 ? ch.tau[c] : ch.wrench[c - 7]; };
  NamedValues out;
  for (int b = 0; b < 12; ++b) {
    for (int c = 0; c < 13; ++c) {
      if (present(c)) out.emplace_back(std::string(blocks[b]) + "_" + kNaiveSensors[c], per[c][b]);
    }
  }
  if (ch.position) {
    const auto& p0 = frames[end].p;
    const auto& p1 = frames[end - 1].p;
    const auto& p2 = frames[end - 2].p;
    double v2 = 0.0;
    double a2 = 0.0;
    for (int d = 0; d < 3; ++d) {
      const double v = (p0[d] - p1[d]) / dt;
      const double a = (p0[d] - 2.0 * p1[d] + p2[d]) / (dt * dt);
      v2 += v * v;
      a2 += a * a;
    }
    out.emplace_back("speed", std::sqrt(v2));
    out.emplace_back("accel", std::sqrt(a2));
  }
  for (int c = 0; c < 13; ++c) {
    if (!present(c)) continue;
    double snd = 0.0;
    if (end >= first + n) {
      std::vector<double> previous;
      for (std::size_t i = begin - 1; i < end; ++i) previous.push_back(naiveSensor(frames[i], c));
      snd = naiveSnd(windows[c], previous, cfg.omega_max_hz, cfg.sample_rate_hz);
    }
    out.emplace_back(std::string("snd_") + kNaiveSensors[c], snd);
  }
  for (int j = 0; j < 7; ++j) {
    if (!(ch.tau[j] && ch.joint[j])) continue;
    double work = 0.0;
    for (std::size_t i = begin + 1; i <= end; ++i) {
      const double qdot = (frames[i].q[j] - frames[i - 1].q[j]) / dt;
      work += qdot * frames[i].tau_ext[j] * dt;
    }
    out.emplace_back("work_j" + std::to_string(j + 1), work);
  }
  const char* const axes[3] = {"x", "y", "z"};
  for (int d = 0; d < 3; ++d) {
    if (!(ch.wrench[d] && ch.position)) continue;
    double work = 0.0;
    for (std::size_t i = begin + 1; i <= end; ++i) {
      const double pdot = (frames[i].p[d] - frames[i - 1].p[d]) / dt;
      work += pdot * frames[i].w[d] * dt;
    }
    out.emplace_back(std::string("work_f") + axes[d], work);
  }
  for (int d = 0; d < 3; ++d) {
    if (!(ch.wrench[3 + d] && ch.orientation)) continue;
    double work = 0.0;
    for (std::size_t i = begin + 1; i <= end; ++i) {
      std::array<double, 4> a = frames[i].o;
      const std::array<double, 4>& b = frames[i - 1].o;
      if (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] < 0.0) {
        for (double& v : a) v = -v;
      }
      // Hamilton product a ⊗ conj(b), conj(b) = (b0, -b1, -b2, -b3); keep the vector part.
      const double c0 = b[0], c1 = -b[1], c2 = -b[2], c3 = -b[3];
      const double vec[3] = {a[0] * c1 + a[1] * c0 + a[2] * c3 - a[3] * c2,
                             a[0] * c2 - a[1] * c3 + a[2] * c0 + a[3] * c1,
                             a[0] * c3 + a[1] * c2 - a[2] * c1 + a[3] * c0};
      const double omega = 2.0 * vec[d] / dt;
      work += omega * frames[i].w[3 + d] * dt;
    }
    out.emplace_back(std::string("work_m") + axes[d], work);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Comparison helpers.
// ---------------------------------------------------------------------------------------------

bool closeEnough(double actual, double expected) {
  if (!std::isfinite(actual) || !std::isfinite(expected)) return false;
  const double diff = std::abs(actual - expected);
  return diff <= 1e-12 || diff <= 1e-9 * std::abs(expected);
}

/// Compares one feature vector with expected (name, value) pairs; returns the number of mismatches
/// and reports the first few.
int compareFeatures(std::span<const double> actual, const std::vector<std::string>& names,
                    const NamedValues& expected, const std::string& where) {
  if (names.size() != expected.size() || actual.size() != names.size()) {
    ADD_FAILURE() << where << ": " << actual.size() << " features, " << names.size() << " names, "
                  << expected.size() << " expected";
    return 1;
  }
  int mismatches = 0;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] != expected[i].first) {
      ADD_FAILURE() << where << ": feature " << i << " is named " << names[i] << ", expected " << expected[i].first;
      return 1;
    }
    if (!closeEnough(actual[i], expected[i].second)) {
      if (mismatches < 10) {
        ADD_FAILURE() << where << ": " << names[i] << " = " << std::setprecision(17) << actual[i] << ", expected "
                      << expected[i].second;
      }
      ++mismatches;
    }
  }
  return mismatches;
}

bool allFinite(std::span<const double> values) {
  return std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
}

double feature(const FeatureExtractor& fx, const std::string& name) {
  const auto& names = fx.names();
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) {
    ADD_FAILURE() << "no feature named " << name;
    return std::nan("");
  }
  return fx.features()[static_cast<std::size_t>(it - names.begin())];
}

// ---------------------------------------------------------------------------------------------
// Test signals.
// ---------------------------------------------------------------------------------------------

/// Varied random frames: per channel a random mix of offset, sines, white noise, random walk and
/// steps at random scales; a randomly rotating quaternion with random sign flips; smooth p and q.
std::vector<Frame> randomFrames(std::size_t count, double rate, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  struct Shape {
    double offset, amp1, f1, amp2, f2, noise, walk, step_prob, step;
  };
  std::vector<Shape> shapes(13);
  for (auto& s : shapes) {
    const double scale = std::pow(10.0, -2.0 + 4.0 * uniform(rng));  // 0.01 .. 100
    s = {scale * normal(rng), scale * uniform(rng), 0.5 + 0.5 * rate * uniform(rng), scale * uniform(rng),
         0.2 + 5.0 * uniform(rng), scale * 0.3 * uniform(rng), scale * 0.05 * uniform(rng),
         0.02 * uniform(rng), scale * normal(rng)};
  }
  std::vector<Frame> frames(count);
  std::array<double, 13> walk{};
  std::array<double, 13> level{};
  std::array<double, 4> o = {1.0, 0.0, 0.0, 0.0};
  std::array<double, 7> q_rate{};
  for (double& v : q_rate) v = 0.5 * normal(rng);
  for (std::size_t i = 0; i < count; ++i) {
    Frame& f = frames[i];
    f.t = static_cast<double>(i) / rate;
    for (int c = 0; c < 13; ++c) {
      const Shape& s = shapes[c];
      walk[c] += s.walk * normal(rng);
      if (uniform(rng) < s.step_prob) level[c] += s.step;
      const double v = s.offset + s.amp1 * std::sin(2.0 * std::numbers::pi * s.f1 * f.t + c) +
                       s.amp2 * std::cos(2.0 * std::numbers::pi * s.f2 * f.t) + s.noise * normal(rng) + walk[c] +
                       level[c];
      if (c < 7) {
        f.tau_ext[c] = v;
      } else {
        f.w[c - 7] = v;
      }
    }
    for (int j = 0; j < 7; ++j) f.q[j] = 0.4 * std::sin(q_rate[j] * f.t + j) + 0.001 * normal(rng);
    f.p = {0.4 + 0.1 * std::sin(1.7 * f.t), -0.2 + 0.05 * std::cos(2.3 * f.t) + 1e-4 * normal(rng),
           0.7 + 0.02 * f.t};
    // Rotate by a small random increment about a random axis.
    const double angle = 0.02 * uniform(rng);
    std::array<double, 3> axis = {normal(rng), normal(rng), normal(rng)};
    const double norm = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    const double s = std::sin(angle / 2.0) / norm;
    const std::array<double, 4> r = {std::cos(angle / 2.0), s * axis[0], s * axis[1], s * axis[2]};
    o = {r[0] * o[0] - r[1] * o[1] - r[2] * o[2] - r[3] * o[3], r[0] * o[1] + r[1] * o[0] + r[2] * o[3] - r[3] * o[2],
         r[0] * o[2] - r[1] * o[3] + r[2] * o[0] + r[3] * o[1], r[0] * o[3] + r[1] * o[2] - r[2] * o[1] + r[3] * o[0]};
    f.o = o;
    if (uniform(rng) < 0.15) {
      for (double& v : f.o) v = -v;
    }
  }
  return frames;
}

/// Frames whose sensor channels all follow value(i) (i = frame index) and whose p, o, q are fixed.
template <typename F>
std::vector<Frame> signalFrames(std::size_t count, F value) {
  std::vector<Frame> frames(count);
  for (std::size_t i = 0; i < count; ++i) {
    frames[i].t = static_cast<double>(i) * 0.002;
    for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
      const double v = value(i);
      if (c < kJointCount) {
        frames[i].tau_ext[c] = v;
      } else {
        frames[i].w[c - kJointCount] = v;
      }
    }
  }
  return frames;
}

/// Pushes every frame; returns how many pushes returned true.
std::size_t pushAll(FeatureExtractor& fx, const std::vector<Frame>& frames) {
  std::size_t full = 0;
  for (const Frame& f : frames) full += fx.push(f) ? 1 : 0;
  return full;
}

/// Runs the extractor over `frames` and compares every `stride`-th window with the naive computation.
void expectMatchesNaive(const std::vector<Frame>& frames, const FeatureConfig& cfg, const ChannelSet& ch,
                        std::size_t stride, const std::string& label) {
  FeatureExtractor fx(cfg, ch);
  int mismatches = 0;
  std::size_t compared = 0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const bool full = fx.push(frames[i]);
    ASSERT_EQ(full, i + 1 >= cfg.window) << label << " frame " << i;
    if (!full) continue;
    const std::size_t w = i + 1 - cfg.window;
    if (w % stride != 0 && w != 1) continue;  // always check the second window (first non-zero SND)
    mismatches += compareFeatures(fx.features(), fx.names(), naiveFeatures(frames, i, cfg, ch),
                                  label + " window ending at " + std::to_string(i));
    ++compared;
  }
  EXPECT_EQ(mismatches, 0) << label;
  EXPECT_GT(compared, 1u) << label;
}

// ---------------------------------------------------------------------------------------------
// Names and configuration.
// ---------------------------------------------------------------------------------------------

TEST(FeatureExtractor, NamesAllChannelsInTheFixedOrderOf184) {
  const auto names = featureNames(ChannelSet::all());
  ASSERT_EQ(names.size(), 184u);
  ASSERT_EQ(kFullFeatureCount, 184u);
  EXPECT_EQ(names[0], "mean_tau1");
  EXPECT_EQ(names[7], "mean_fx");
  EXPECT_EQ(names[12], "mean_mz");
  EXPECT_EQ(names[13], "std_tau1");
  EXPECT_EQ(names[5 * 13], "hjorth_tau1");
  EXPECT_EQ(names[11 * 13 + 12], "fft_amp_mz");
  EXPECT_EQ(names[156], "speed");
  EXPECT_EQ(names[157], "accel");
  EXPECT_EQ(names[158], "snd_tau1");
  EXPECT_EQ(names[167], "snd_fz");
  EXPECT_EQ(names[170], "snd_mz");
  EXPECT_EQ(names[171], "work_j1");
  EXPECT_EQ(names[177], "work_j7");
  EXPECT_EQ(names[178], "work_fx");
  EXPECT_EQ(names[180], "work_fz");
  EXPECT_EQ(names[181], "work_mx");
  EXPECT_EQ(names[183], "work_mz");
  // The whole order, built independently.
  std::vector<std::string> expected;
  for (const char* b : {"mean", "std", "max", "range", "median", "hjorth", "entropy", "energy", "skew", "autocorr",
                        "fft_phase", "fft_amp"}) {
    for (const char* c : kNaiveSensors) expected.push_back(std::string(b) + "_" + c);
  }
  expected.insert(expected.end(), {"speed", "accel"});
  for (const char* c : kNaiveSensors) expected.push_back(std::string("snd_") + c);
  for (int j = 1; j <= 7; ++j) expected.push_back("work_j" + std::to_string(j));
  expected.insert(expected.end(), {"work_fx", "work_fy", "work_fz", "work_mx", "work_my", "work_mz"});
  EXPECT_EQ(names, expected);
  EXPECT_EQ(std::set<std::string>(names.begin(), names.end()).size(), names.size());
  const FeatureExtractor fx(FeatureConfig{});
  EXPECT_EQ(fx.names(), names);
  EXPECT_EQ(fx.featureCount(), 184u);
  EXPECT_EQ(fx.features().size(), 184u);
}

TEST(FeatureExtractor, NamesFollowTheChannelSubset) {
  ChannelSet no_wrench = ChannelSet::all();
  no_wrench.wrench.reset();
  auto names = featureNames(no_wrench);
  EXPECT_EQ(names.size(), 12u * 7 + 2 + 7 + 7);
  EXPECT_EQ(names[7], "std_tau1");
  EXPECT_EQ(names.back(), "work_j7");
  EXPECT_EQ(std::count(names.begin(), names.end(), "work_fx"), 0);

  ChannelSet six_joints = ChannelSet::all();
  six_joints.tau[6] = false;
  six_joints.joint[6] = false;
  names = featureNames(six_joints);
  EXPECT_EQ(names.size(), 12u * 12 + 2 + 12 + 6 + 6);
  EXPECT_EQ(names[6], "mean_fx");
  EXPECT_EQ(std::count(names.begin(), names.end(), "work_j7"), 0);
  EXPECT_EQ(std::count(names.begin(), names.end(), "snd_tau7"), 0);

  ChannelSet no_pose = ChannelSet::all();
  no_pose.position = no_pose.orientation = false;
  names = featureNames(no_pose);
  EXPECT_EQ(names.size(), 12u * 13 + 13 + 7);
  EXPECT_EQ(names[156], "snd_tau1");
  EXPECT_EQ(std::count(names.begin(), names.end(), "speed"), 0);
  EXPECT_EQ(names.back(), "work_j7");

  ChannelSet torque_without_angle = ChannelSet::all();
  torque_without_angle.joint[2] = false;  // tau3 is there, q3 is not: tau3 features but no work_j3
  names = featureNames(torque_without_angle);
  EXPECT_EQ(names.size(), 183u);
  EXPECT_EQ(std::count(names.begin(), names.end(), "work_j3"), 0);
  EXPECT_EQ(std::count(names.begin(), names.end(), "mean_tau3"), 1);

  ChannelSet orientation_only = ChannelSet::all();
  orientation_only.position = false;  // moments still have work, forces do not
  names = featureNames(orientation_only);
  EXPECT_EQ(std::count(names.begin(), names.end(), "work_fx"), 0);
  EXPECT_EQ(std::count(names.begin(), names.end(), "work_mx"), 1);
  EXPECT_EQ(names.size(), 184u - 2 - 3);
}

void expectInvalid(const FeatureConfig& cfg, const std::string& field) {
  try {
    cfg.validate();
    ADD_FAILURE() << "validate() accepted a config with a bad " << field;
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
  }
  EXPECT_THROW(FeatureExtractor{cfg}, InvalidArgument) << field;
}

TEST(FeatureConfig, RejectsInvalidParametersNamingTheField) {
  FeatureConfig cfg;
  EXPECT_NO_THROW(cfg.validate());
  cfg.window = 3;
  expectInvalid(cfg, "window");
  cfg = {};
  cfg.window = kMaxFeatureWindow + 1;
  expectInvalid(cfg, "window");
  cfg = {};
  cfg.lag = 0;
  expectInvalid(cfg, "lag");
  cfg = {};
  cfg.lag = cfg.window;
  expectInvalid(cfg, "lag");
  cfg = {};
  cfg.lag = cfg.window + 5;
  expectInvalid(cfg, "lag");
  for (double bad : {0.0, -110.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    cfg = {};
    cfg.omega_max_hz = bad;
    expectInvalid(cfg, "omega_max_hz");
    cfg = {};
    cfg.sample_rate_hz = bad;
    expectInvalid(cfg, "sample_rate_hz");
  }
}

TEST(FeatureConfig, AcceptsBoundaryParameters) {
  FeatureConfig cfg;
  cfg.window = 4;
  cfg.lag = 3;
  EXPECT_NO_THROW(cfg.validate());
  cfg.window = kMaxFeatureWindow;
  cfg.lag = 1;
  cfg.omega_max_hz = 1e9;  // above Nyquist: the whole positive spectrum
  EXPECT_NO_THROW(cfg.validate());
  EXPECT_EQ(FeatureConfig{}, (FeatureConfig{85, 10, 110.0, 500.0}));
}

TEST(FeatureExtractor, RejectsChannelSetWithoutSensorChannels) {
  ChannelSet pose_only;
  pose_only.position = pose_only.orientation = true;
  pose_only.joint.set();
  EXPECT_THROW(FeatureExtractor(FeatureConfig{}, pose_only), InvalidArgument);
}

// ---------------------------------------------------------------------------------------------
// Agreement with independent computations.
// ---------------------------------------------------------------------------------------------

TEST(FeatureExtractor, ReturnsTrueOnceTheWindowIsFull) {
  FeatureConfig cfg;
  cfg.window = 6;
  cfg.lag = 2;
  FeatureExtractor fx(cfg);
  const auto frames = randomFrames(10, 500.0, 3);
  for (std::size_t i = 0; i < frames.size(); ++i) EXPECT_EQ(fx.push(frames[i]), i >= 5) << i;
}

TEST(FeatureExtractor, MatchesNaiveImplementationOnSyntheticRecordings) {
  struct Case {
    double rate;
    double seconds;
    FeatureConfig cfg;
  };
  const std::vector<Case> cases = {
      {500.0, 2.0, FeatureConfig{}},
      {1000.0, 1.0, FeatureConfig{120, 15, 200.0, 1000.0}},
      {200.0, 3.0, FeatureConfig{40, 4, 25.0, 200.0}},
  };
  for (std::uint32_t seed : {1u, 7u}) {
    for (const auto& c : cases) {
      const Recording rec = test::syntheticRecording(
          c.seconds, c.rate, seed, {test::SyntheticContact{0.6 * c.seconds, 0.3 * c.seconds, 8.0, 0.05}});
      expectMatchesNaive(rec.frames, c.cfg, rec.channels, 23,
                         "synthetic seed " + std::to_string(seed) + " rate " + std::to_string(c.rate));
    }
  }
}

TEST(FeatureExtractor, MatchesNaiveImplementationOnRandomSignals) {
  const std::vector<FeatureConfig> configs = {
      FeatureConfig{},                      // thesis parameters
      FeatureConfig{4, 1, 50.0, 100.0},     // smallest window
      FeatureConfig{4, 3, 1e6, 500.0},      // largest lag, band above Nyquist
      FeatureConfig{16, 15, 60.0, 200.0},   // even window
      FeatureConfig{64, 5, 45.0, 250.0},    // even window, other rate
      FeatureConfig{101, 30, 30.0, 1000.0}, // odd, long lag
      FeatureConfig{33, 7, 1.0, 500.0},     // band holds only the DC bin
      FeatureConfig{50, 10, 10.0, 500.0},   // band edge exactly on bin 1 (1·500/50 = 10 Hz)
  };
  std::uint32_t seed = 100;
  for (const auto& cfg : configs) {
    for (int repeat = 0; repeat < 3; ++repeat) {
      const auto frames = randomFrames(cfg.window + 40, cfg.sample_rate_hz, ++seed);
      expectMatchesNaive(frames, cfg, ChannelSet::all(), 1,
                         "random seed " + std::to_string(seed) + " N=" + std::to_string(cfg.window));
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Golden values from tests/reference/features_reference.py (numpy).
// ---------------------------------------------------------------------------------------------

struct Csv {
  std::map<std::string, std::string> meta;  ///< `# key: value` lines
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
};

std::vector<std::string> splitComma(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) cells.push_back(cell);
  return cells;
}

Csv readNumericCsv(const std::string& path) {
  std::ifstream in(path);
  Csv csv;
  if (!in) {
    ADD_FAILURE() << "cannot open " << path;
    return csv;
  }
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (line[0] == '#') {
      const auto colon = line.find(':');
      if (colon != std::string::npos && line.size() > 2) {
        csv.meta[line.substr(2, colon - 2)] = line.substr(std::min(line.size(), colon + 2));
      }
      continue;
    }
    if (csv.header.empty()) {
      csv.header = splitComma(line);
      continue;
    }
    std::vector<double> row;
    for (const auto& cell : splitComma(line)) {
      char* end = nullptr;
      row.push_back(std::strtod(cell.c_str(), &end));
      if (end == cell.c_str() || *end != '\0') ADD_FAILURE() << path << ": bad number '" << cell << "'";
    }
    if (row.size() != csv.header.size()) ADD_FAILURE() << path << ": ragged row";
    csv.rows.push_back(std::move(row));
  }
  return csv;
}

std::vector<Frame> goldenInputFrames() {
  const Csv csv = readNumericCsv(std::string(CEP_REFERENCE_DIR) + "/features_golden_input.csv");
  std::vector<std::string> expected = {"t", "px", "py", "pz", "qw", "qx", "qy", "qz"};
  for (const char* c : kNaiveSensors) expected.emplace_back(c);
  for (const char* q : {"q1", "q2", "q3", "q4", "q5", "q6", "q7"}) expected.emplace_back(q);
  EXPECT_EQ(csv.header, expected);
  std::vector<Frame> frames;
  for (const auto& r : csv.rows) {
    if (r.size() != 28) break;
    Frame f;
    f.t = r[0];
    std::copy(r.begin() + 1, r.begin() + 4, f.p.begin());
    std::copy(r.begin() + 4, r.begin() + 8, f.o.begin());
    std::copy(r.begin() + 8, r.begin() + 15, f.tau_ext.begin());
    std::copy(r.begin() + 15, r.begin() + 21, f.w.begin());
    std::copy(r.begin() + 21, r.begin() + 28, f.q.begin());
    frames.push_back(f);
  }
  return frames;
}

void expectMatchesGolden(const std::string& tag) {
  const auto frames = goldenInputFrames();
  ASSERT_EQ(frames.size(), 150u);
  const Csv golden = readNumericCsv(std::string(CEP_REFERENCE_DIR) + "/features_golden_" + tag + ".csv");
  FeatureConfig cfg;
  cfg.window = static_cast<std::size_t>(std::stoul(golden.meta.at("window")));
  cfg.lag = static_cast<std::size_t>(std::stoul(golden.meta.at("lag")));
  cfg.omega_max_hz = std::stod(golden.meta.at("omega_max_hz"));
  cfg.sample_rate_hz = std::stod(golden.meta.at("sample_rate_hz"));
  FeatureExtractor fx(cfg);
  ASSERT_EQ(golden.header.size(), 185u);
  EXPECT_EQ(golden.header[0], "sample");
  EXPECT_EQ(std::vector<std::string>(golden.header.begin() + 1, golden.header.end()), fx.names());
  ASSERT_EQ(golden.rows.size(), frames.size() - cfg.window + 1);
  std::size_t row = 0;
  int mismatches = 0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (!fx.push(frames[i])) continue;
    ASSERT_LT(row, golden.rows.size());
    const auto& g = golden.rows[row++];
    ASSERT_EQ(static_cast<std::size_t>(g[0]), i);
    NamedValues expected;
    for (std::size_t k = 1; k < g.size(); ++k) expected.emplace_back(golden.header[k], g[k]);
    mismatches += compareFeatures(fx.features(), fx.names(), expected, tag + " sample " + std::to_string(i));
  }
  EXPECT_EQ(row, golden.rows.size());
  EXPECT_EQ(mismatches, 0);
}

TEST(FeatureExtractor, MatchesNumpyGoldenValuesAtThesisParameters) { expectMatchesGolden("n85"); }

TEST(FeatureExtractor, MatchesNumpyGoldenValuesForEvenWindow) { expectMatchesGolden("n64"); }

TEST(FeatureExtractor, GoldenInputCoversDegenerateWindows) {
  // Guards the golden data itself: it must contain the edge cases it claims to.
  const auto frames = goldenInputFrames();
  ASSERT_EQ(frames.size(), 150u);
  FeatureExtractor fx(FeatureConfig{});
  bool saw_constant = false, saw_zero = false, saw_spike = false;
  for (const auto& f : frames) {
    if (!fx.push(f)) continue;
    saw_constant |= feature(fx, "std_tau4") == 0.0 && feature(fx, "mean_tau4") != 0.0;
    saw_zero |= feature(fx, "energy_tau5") == 0.0;
    saw_spike |= feature(fx, "max_tau5") > 0.0 && feature(fx, "median_tau5") == 0.0;
    EXPECT_EQ(feature(fx, "energy_my"), 0.0);
    EXPECT_EQ(feature(fx, "hjorth_tau7"), 0.0);  // exact ramp
  }
  EXPECT_TRUE(saw_constant && saw_zero && saw_spike);
}

// ---------------------------------------------------------------------------------------------
// Degenerate windows.
// ---------------------------------------------------------------------------------------------

TEST(FeatureExtractor, ConstantWindowFollowsTheZeroStdRules) {
  for (double c : {0.1, -3.7, 1234.5678}) {
    FeatureExtractor fx(FeatureConfig{});
    const std::size_t n = 85;
    const double dt = 1.0 / 500.0;
    ASSERT_EQ(pushAll(fx, signalFrames(n + 20, [c](std::size_t) { return c; })), 21u);
    ASSERT_TRUE(allFinite(fx.features()));
    for (const char* ch : kNaiveSensors) {
      const std::string s(ch);
      EXPECT_DOUBLE_EQ(feature(fx, "mean_" + s), c);
      EXPECT_EQ(feature(fx, "std_" + s), 0.0);
      EXPECT_EQ(feature(fx, "max_" + s), c);
      EXPECT_EQ(feature(fx, "range_" + s), 0.0);
      EXPECT_EQ(feature(fx, "median_" + s), c);
      EXPECT_EQ(feature(fx, "hjorth_" + s), 0.0);
      EXPECT_NEAR(feature(fx, "entropy_" + s), std::log(static_cast<double>(n)), 1e-12);
      EXPECT_NEAR(feature(fx, "energy_" + s), static_cast<double>(n) * c * c * dt, 1e-12 * n * c * c * dt);
      EXPECT_EQ(feature(fx, "skew_" + s), 0.0);
      EXPECT_EQ(feature(fx, "autocorr_" + s), 0.0);
      EXPECT_EQ(feature(fx, "fft_phase_" + s), 0.0);
      EXPECT_EQ(feature(fx, "fft_amp_" + s), 0.0);
      EXPECT_EQ(feature(fx, "snd_" + s), 0.0);  // identical windows: exactly no change
    }
    EXPECT_EQ(feature(fx, "speed"), 0.0);
    EXPECT_EQ(feature(fx, "accel"), 0.0);
    EXPECT_EQ(feature(fx, "work_j1"), 0.0);
    EXPECT_EQ(feature(fx, "work_mz"), 0.0);
  }
}

TEST(FeatureExtractor, AllZeroWindowGivesAllZeroFeatures) {
  FeatureExtractor fx(FeatureConfig{});
  ASSERT_EQ(pushAll(fx, signalFrames(90, [](std::size_t) { return 0.0; })), 6u);
  for (std::size_t i = 0; i < fx.featureCount(); ++i) EXPECT_EQ(fx.features()[i], 0.0) << fx.names()[i];
}

TEST(FeatureExtractor, SingleSpikeWindowMatchesClosedForms) {
  const std::size_t n = 85;
  const std::size_t lag = 10;
  const std::size_t at = 30;  // spike position inside the window
  const double a = 2.5;
  const double nd = static_cast<double>(n);
  FeatureExtractor fx(FeatureConfig{});
  const auto frames = signalFrames(n, [&](std::size_t i) { return i == at ? a : 0.0; });
  ASSERT_EQ(pushAll(fx, frames), 1u);
  ASSERT_TRUE(allFinite(fx.features()));
  EXPECT_DOUBLE_EQ(feature(fx, "mean_fz"), a / nd);
  EXPECT_EQ(feature(fx, "max_fz"), a);
  EXPECT_EQ(feature(fx, "range_fz"), a);
  EXPECT_EQ(feature(fx, "median_fz"), 0.0);
  EXPECT_NEAR(feature(fx, "entropy_fz"), 0.0, 1e-12);  // one-hot energy distribution
  EXPECT_DOUBLE_EQ(feature(fx, "energy_fz"), a * a / 500.0);
  EXPECT_NEAR(feature(fx, "skew_fz"), (nd - 2.0) / std::sqrt(nd - 1.0), 1e-12);
  EXPECT_NEAR(feature(fx, "autocorr_fz"), -(nd + lag) / (nd * (nd - 1.0)), 1e-12);
  // |X_k| = a for every k: all bins tie and k = 1 wins; X_1 = a·exp(−2πj·at/n).
  EXPECT_NEAR(feature(fx, "fft_amp_fz"), a / nd, 1e-14);
  EXPECT_NEAR(feature(fx, "fft_phase_fz"), -2.0 * std::numbers::pi * at / nd, 1e-12);
  EXPECT_GT(feature(fx, "hjorth_fz"), 0.0);
  EXPECT_EQ(compareFeatures(fx.features(), fx.names(), naiveFeatures(frames, n - 1, FeatureConfig{}, ChannelSet::all()),
                            "spike"),
            0);
}

TEST(FeatureExtractor, RampWindowHasZeroHjorthAndSkew) {
  const std::size_t n = 85;
  const double b = 0.01;
  const auto frames = signalFrames(n + 30, [b](std::size_t i) { return b * static_cast<double>(i) - 0.3; });
  FeatureExtractor fx(FeatureConfig{});
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (!fx.push(frames[i])) continue;
    ASSERT_TRUE(allFinite(fx.features()));
    EXPECT_EQ(feature(fx, "hjorth_tau2"), 0.0);  // std(dx) is rounding noise only
    EXPECT_NEAR(feature(fx, "skew_tau2"), 0.0, 1e-12);
    EXPECT_NEAR(feature(fx, "std_tau2"), b * std::sqrt((n * n - 1.0) / 12.0), 1e-12);
    EXPECT_NEAR(feature(fx, "range_tau2"), b * (n - 1.0), 1e-12);
    EXPECT_NEAR(feature(fx, "median_tau2"), b * (static_cast<double>(i) - (n - 1.0) / 2.0) - 0.3, 1e-12);
    // Sliding a ramp by one sample adds b to every value: only X_0 changes, by n·b, so SND = n·b/dt.
    if (i >= n) {
      EXPECT_NEAR(feature(fx, "snd_tau2"), n * b * 500.0, 1e-6) << i;
    }
    EXPECT_EQ(compareFeatures(fx.features(), fx.names(),
                              naiveFeatures(frames, i, FeatureConfig{}, ChannelSet::all()), "ramp"),
              0);
  }
}

TEST(FeatureExtractor, AlternatingSignalPeaksAtTheNyquistBin) {
  const std::size_t n = 64;
  const std::size_t lag = 5;
  const double a = 0.8;
  const FeatureConfig cfg{n, lag, 1e6, 500.0};
  const auto frames = signalFrames(n + 1, [a](std::size_t i) { return i % 2 == 0 ? a : -a; });
  FeatureExtractor fx(cfg);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (!fx.push(frames[i])) continue;
    ASSERT_TRUE(allFinite(fx.features()));
    // The window starts with +a (first window) or −a (second): X_{n/2} = ±n·a, real.
    const bool starts_positive = (i + 1 - n) % 2 == 0;
    EXPECT_NEAR(feature(fx, "fft_amp_mx"), a, 1e-14);
    EXPECT_EQ(feature(fx, "fft_phase_mx"), starts_positive ? 0.0 : std::numbers::pi);
    EXPECT_NEAR(feature(fx, "mean_mx"), 0.0, 1e-15);
    EXPECT_NEAR(feature(fx, "std_mx"), a, 1e-15);
    EXPECT_NEAR(feature(fx, "autocorr_mx"), -static_cast<double>(n - lag) / static_cast<double>(n), 1e-14);
    EXPECT_NEAR(feature(fx, "entropy_mx"), std::log(static_cast<double>(n)), 1e-12);
    EXPECT_NEAR(feature(fx, "skew_mx"), 0.0, 1e-12);
    EXPECT_EQ(feature(fx, "median_mx"), 0.0);
    EXPECT_EQ(compareFeatures(fx.features(), fx.names(), naiveFeatures(frames, i, cfg, ChannelSet::all()),
                              "alternating"),
              0);
  }
}

// ---------------------------------------------------------------------------------------------
// Scalars and work against closed forms.
// ---------------------------------------------------------------------------------------------

TEST(FeatureExtractor, WorkOfUniformMotionMatchesClosedForm) {
  const std::size_t n = 20;
  const double rate = 100.0;
  const double dt = 1.0 / rate;
  const FeatureConfig cfg{n, 3, 20.0, rate};
  const double spin = 1.5;  // rad/s about the unit axis u
  const std::array<double, 3> u = {0.6, 0.0, 0.8};
  std::vector<Frame> frames(n + 5);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    Frame& f = frames[i];
    f.t = static_cast<double>(i) * dt;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      f.q[j] = 0.1 * (j + 1.0) * f.t;  // q̇_j = 0.1 (j+1) rad/s
      f.tau_ext[j] = 2.0 - 0.5 * j;
    }
    f.p = {0.3 * f.t, -0.2 * f.t, 0.5};
    f.w = {4.0, 5.0, 6.0, 0.7, -0.4, 0.25};
    const double half = 0.5 * spin * f.t;
    f.o = {std::cos(half), std::sin(half) * u[0], std::sin(half) * u[1], std::sin(half) * u[2]};
    if (i % 3 == 1) {
      for (double& v : f.o) v = -v;  // the same orientation: sign alignment must undo it
    }
  }
  FeatureExtractor fx(cfg);
  ASSERT_EQ(pushAll(fx, frames), 6u);
  const double steps = n - 1.0;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    EXPECT_NEAR(feature(fx, "work_j" + std::to_string(j + 1)), steps * 0.1 * (j + 1.0) * dt * (2.0 - 0.5 * j), 1e-12);
  }
  EXPECT_NEAR(feature(fx, "work_fx"), steps * 0.3 * dt * 4.0, 1e-12);
  EXPECT_NEAR(feature(fx, "work_fy"), steps * -0.2 * dt * 5.0, 1e-12);
  EXPECT_NEAR(feature(fx, "work_fz"), 0.0, 1e-15);
  // ω_i·dt = 2·sin(spin·dt/2)·u exactly for a uniform rotation.
  const double turn = 2.0 * std::sin(0.5 * spin * dt);
  EXPECT_NEAR(feature(fx, "work_mx"), steps * turn * u[0] * 0.7, 1e-12);
  EXPECT_NEAR(feature(fx, "work_my"), 0.0, 1e-14);
  EXPECT_NEAR(feature(fx, "work_mz"), steps * turn * u[2] * 0.25, 1e-12);
  EXPECT_NEAR(feature(fx, "speed"), std::hypot(0.3, 0.2), 1e-12);
  EXPECT_NEAR(feature(fx, "accel"), 0.0, 1e-9);
}

TEST(FeatureExtractor, SpeedAndAccelerationUseTheNewestSamples) {
  const double rate = 500.0;
  const double dt = 1.0 / rate;
  const double acc = 2.0;
  std::vector<Frame> frames(90);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    frames[i].t = static_cast<double>(i) * dt;
    frames[i].p = {0.5 * acc * frames[i].t * frames[i].t, 0.1, -0.4};
    frames[i].tau_ext[0] = std::sin(0.1 * static_cast<double>(i));
  }
  FeatureExtractor fx(FeatureConfig{});
  ASSERT_EQ(pushAll(fx, frames), 6u);
  const double t = frames.back().t;
  EXPECT_NEAR(feature(fx, "speed"), acc * (t - 0.5 * dt), 1e-9);  // backward difference of ½·a·t²
  EXPECT_NEAR(feature(fx, "accel"), acc, 1e-6);
}

TEST(FeatureExtractor, QuaternionSignFlipsDoNotChangeAnyFeature) {
  const FeatureConfig cfg;
  auto frames = randomFrames(cfg.window + 30, cfg.sample_rate_hz, 42);
  auto flipped = frames;
  for (std::size_t i = 0; i < flipped.size(); i += 2) {
    for (double& v : flipped[i].o) v = -v;
  }
  FeatureExtractor a(cfg);
  FeatureExtractor b(cfg);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    ASSERT_EQ(a.push(frames[i]), b.push(flipped[i]));
    if (i + 1 < cfg.window) continue;
    for (std::size_t k = 0; k < a.featureCount(); ++k) {
      EXPECT_TRUE(closeEnough(b.features()[k], a.features()[k])) << a.names()[k] << " at " << i;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Channel subsets, reset, bad frames, allocations.
// ---------------------------------------------------------------------------------------------

TEST(FeatureExtractor, ChannelSubsetsGiveTheSameValuesForSharedFeatures) {
  const FeatureConfig cfg;
  const auto frames = randomFrames(cfg.window + 25, cfg.sample_rate_hz, 9);
  ChannelSet no_wrench = ChannelSet::all();
  no_wrench.wrench.reset();
  ChannelSet six_joints = ChannelSet::all();
  six_joints.tau[6] = six_joints.joint[6] = false;
  ChannelSet no_pose = ChannelSet::all();
  no_pose.position = no_pose.orientation = false;
  ChannelSet sparse;  // tau2, tau5, fy, mz; q2 only; orientation only
  sparse.tau[1] = sparse.tau[4] = true;
  sparse.wrench[1] = sparse.wrench[5] = true;
  sparse.joint[1] = true;
  sparse.orientation = true;
  const std::vector<std::pair<ChannelSet, std::size_t>> subsets = {
      {no_wrench, 100}, {six_joints, 170}, {no_pose, 176}, {sparse, 12 * 4 + 4 + 1 + 1}};
  FeatureExtractor full(cfg);
  std::vector<FeatureExtractor> parts;
  for (const auto& [set, count] : subsets) {
    parts.emplace_back(cfg, set);
    EXPECT_EQ(parts.back().featureCount(), count);
    EXPECT_EQ(parts.back().features().size(), count);
    EXPECT_EQ(parts.back().channels(), set);
  }
  for (const Frame& f : frames) {
    const bool ready = full.push(f);
    for (auto& part : parts) {
      ASSERT_EQ(part.push(f), ready);
      if (!ready) continue;
      for (std::size_t k = 0; k < part.featureCount(); ++k) {
        EXPECT_TRUE(closeEnough(part.features()[k], feature(full, part.names()[k]))) << part.names()[k];
      }
    }
  }
  // And the subset extractor agrees with the naive computation restricted to the subset.
  expectMatchesNaive(frames, cfg, sparse, 5, "sparse subset");
  expectMatchesNaive(frames, cfg, six_joints, 5, "six joints");
}

TEST(FeatureExtractor, ResetForgetsTheWindowAndRestartsSnd) {
  const FeatureConfig cfg{30, 4, 80.0, 500.0};
  const auto before = randomFrames(77, cfg.sample_rate_hz, 5);
  const auto after = randomFrames(60, cfg.sample_rate_hz, 6);
  FeatureExtractor reused(cfg);
  pushAll(reused, before);
  reused.reset();
  FeatureExtractor fresh(cfg);
  for (std::size_t i = 0; i < after.size(); ++i) {
    const bool ready = reused.push(after[i]);
    ASSERT_EQ(ready, fresh.push(after[i]));
    EXPECT_EQ(ready, i + 1 >= cfg.window);
    if (!ready) continue;
    const auto r = reused.features();
    const auto f = fresh.features();
    EXPECT_TRUE(std::equal(r.begin(), r.end(), f.begin())) << "window ending at " << i;
    if (i + 1 == cfg.window) {
      for (const char* ch : kNaiveSensors) EXPECT_EQ(feature(reused, std::string("snd_") + ch), 0.0);
    }
  }
  EXPECT_NE(feature(reused, "snd_tau1"), 0.0);
}

TEST(FeatureExtractor, RejectsNonFiniteFrameAndKeepsItsState) {
  const FeatureConfig cfg{20, 3, 110.0, 500.0};
  const auto frames = randomFrames(40, cfg.sample_rate_hz, 8);
  FeatureExtractor clean(cfg);
  FeatureExtractor dirty(cfg);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (i == 25 || i == 31) {
      Frame bad = frames[i];
      if (i == 25) bad.tau_ext[2] = std::nan("");
      if (i == 31) bad.o[1] = std::numeric_limits<double>::infinity();
      try {
        dirty.push(bad);
        ADD_FAILURE() << "a non-finite frame was accepted";
      } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find(i == 25 ? "tau3" : "orientation"), std::string::npos) << e.what();
      }
    }
    ASSERT_EQ(clean.push(frames[i]), dirty.push(frames[i]));
    if (i + 1 < cfg.window) continue;
    const auto a = clean.features();
    const auto b = dirty.features();
    EXPECT_TRUE(std::equal(a.begin(), a.end(), b.begin())) << i;
  }
  // A NaN in a channel the extractor does not use is ignored.
  ChannelSet no_wrench = ChannelSet::all();
  no_wrench.wrench.reset();
  FeatureExtractor partial(cfg, no_wrench);
  Frame f = frames[0];
  f.w[0] = std::nan("");
  EXPECT_NO_THROW(partial.push(f));
}

TEST(FeatureExtractor, PushAllocatesNothingAfterConstruction) {
  ChannelSet sparse = ChannelSet::all();
  sparse.wrench.reset(4);
  sparse.joint.reset(0);
  const std::vector<std::pair<FeatureConfig, ChannelSet>> cases = {
      {FeatureConfig{}, ChannelSet::all()},
      {FeatureConfig{256, 20, 110.0, 1000.0}, sparse},  // larger, even window: bigger DFT products
  };
  for (const auto& [cfg, channels] : cases) {
    const auto frames = randomFrames(cfg.window + 300, cfg.sample_rate_hz, 11);
    FeatureExtractor fx(cfg, channels);
    std::size_t allocations = 0;
    std::size_t full = 0;
    {
      const test::AllocationScope scope;
      for (int round = 0; round < 3; ++round) {
        for (const Frame& f : frames) full += fx.push(f) ? 1 : 0;
        fx.reset();
      }
      allocations = scope.count();
    }
    EXPECT_EQ(allocations, 0u) << "N=" << cfg.window;
    EXPECT_EQ(full, 3u * 301) << "N=" << cfg.window;
  }
}

TEST(FeatureExtractor, FeaturesDependOnlyOnTheWindowNotOnHistoryOrCopies) {
  const FeatureConfig cfg{40, 6, 110.0, 500.0};
  const auto history = randomFrames(57, cfg.sample_rate_hz, 12);  // shifts the ring position
  const auto frames = randomFrames(100, cfg.sample_rate_hz, 13);
  FeatureExtractor seasoned(cfg);
  pushAll(seasoned, history);
  FeatureExtractor fresh(cfg);
  std::optional<FeatureExtractor> copy;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    seasoned.push(frames[i]);
    fresh.push(frames[i]);
    if (copy) copy->push(frames[i]);
    if (i == 60) copy = fresh;  // copy mid-stream: continues exactly like the original
    if (i < cfg.window) continue;  // from the second full window on, window(t) and window(t−1) agree
    const auto a = seasoned.features();
    const auto b = fresh.features();
    EXPECT_TRUE(std::equal(a.begin(), a.end(), b.begin())) << "window ending at " << i;
    if (copy && i > 60) {
      const auto c = copy->features();
      EXPECT_TRUE(std::equal(c.begin(), c.end(), b.begin())) << "copy, window ending at " << i;
    }
  }
  FeatureExtractor moved(std::move(fresh));
  EXPECT_EQ(moved.featureCount(), 184u);
  EXPECT_TRUE(moved.push(frames[0]));
}

/// (S(t) − S(t−1)) / dt in long double for channel tau1, from the magnitudes |X_k| of the two windows,
/// summed as Σ_k (|X_k(t)| − |X_k(t−1)|) so that the large DC term does not swamp the others. A constant
/// `offset` is taken off the samples for the bins k >= 1 (it only changes X_0), so that the reference
/// does not carry the rounding error of the offset; samples minus offset are exact.
long double longDoubleSnd(const std::vector<Frame>& frames, std::size_t end, const FeatureConfig& cfg,
                          double offset) {
  const std::size_t n = cfg.window;
  const auto magnitude = [&](std::size_t last, std::size_t k) {
    long double re = 0.0L;
    long double im = 0.0L;
    for (std::size_t i = 0; i < n; ++i) {
      const long double angle = -2.0L * std::numbers::pi_v<long double> * static_cast<long double>((k * i) % n) /
                                static_cast<long double>(n);
      const double sample = frames[last + 1 - n + i].tau_ext[0];
      const long double x = k == 0 ? sample : sample - offset;
      re += x * std::cos(angle);
      im += x * std::sin(angle);
    }
    return k == 0 ? std::abs(re) : std::sqrt(re * re + im * im);  // X_0 is real
  };
  long double change = 0.0L;
  for (std::size_t k = 0; k <= n / 2; ++k) {
    if (static_cast<double>(k) * cfg.sample_rate_hz / static_cast<double>(n) > cfg.omega_max_hz) continue;
    change += magnitude(end, k) - magnitude(end - 1, k);
  }
  return change * static_cast<long double>(cfg.sample_rate_hz);
}

TEST(FeatureExtractor, SndKeepsItsPrecisionOnALargeOffset) {
  // S is dominated by the DC bin (~ n·1e4) while it changes by ~1e-3 per sample: subtracting the two
  // sums in double would lose about 8 digits. The per-bin evaluation keeps them.
  const FeatureConfig cfg;
  std::vector<Frame> frames(cfg.window + 12);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const double t = static_cast<double>(i) / cfg.sample_rate_hz;
    frames[i].t = t;
    frames[i].tau_ext[0] = 1e4 + 1e-3 * std::sin(2.0 * std::numbers::pi * 3.0 * t) +
                           1e-4 * std::cos(2.0 * std::numbers::pi * 57.0 * t);
  }
  FeatureExtractor fx(cfg);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (!fx.push(frames[i]) || i < cfg.window) continue;
    const double expected = static_cast<double>(longDoubleSnd(frames, i, cfg, 1e4));
    const double got = feature(fx, "snd_tau1");
    EXPECT_NEAR(got, expected, 1e-12 * std::abs(expected)) << i;
    EXPECT_GT(std::abs(expected), 1e-3);
  }
}

TEST(FeatureExtractor, SndOfAMovingSpikeIsZeroUpToRounding) {
  // Every |X_k| of a single spike is its height, wherever it sits: S does not change as it moves.
  const double a = 100.0;
  const FeatureConfig cfg;
  FeatureExtractor fx(cfg);
  const auto frames = signalFrames(cfg.window + 40, [a](std::size_t i) { return i == 100 ? a : 0.0; });
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (!fx.push(frames[i]) || i <= 100 || i + 1 < cfg.window + 1) continue;
    EXPECT_NEAR(feature(fx, "snd_fz"), 0.0, 1e-9) << i;  // natural scale n·a/dt = 4e6
  }
}

// ---------------------------------------------------------------------------------------------
// extractFeatures.
// ---------------------------------------------------------------------------------------------

TEST(ExtractFeatures, GivesOneRowPerFullWindow) {
  const Recording rec = test::syntheticRecording(1.0, 500.0, 3);
  const FeatureConfig cfg;
  std::size_t first = 0;
  const FeatureMatrix m = extractFeatures(rec, cfg, &first);
  EXPECT_EQ(first, 84u);
  ASSERT_EQ(m.rows(), rec.frames.size() - 84);
  ASSERT_EQ(m.cols(), 184u);
  FeatureExtractor fx(cfg, rec.channels);
  std::size_t row = 0;
  for (const Frame& f : rec.frames) {
    if (!fx.push(f)) continue;
    const auto expected = fx.features();
    const auto got = m.row(row++);
    EXPECT_TRUE(std::equal(got.begin(), got.end(), expected.begin())) << row;
  }
  EXPECT_TRUE(allFinite(m.data()));
  EXPECT_EQ(extractFeatures(rec, cfg).rows(), m.rows());
}

TEST(ExtractFeatures, UsesTheRecordingsChannelSet) {
  Recording rec = test::syntheticRecording(0.5, 500.0, 4);
  rec.channels.wrench.reset();
  const FeatureMatrix m = extractFeatures(rec, FeatureConfig{});
  EXPECT_EQ(m.cols(), 100u);
  EXPECT_EQ(m.rows(), rec.frames.size() - 84);
}

TEST(ExtractFeatures, ShortRecordingGivesNoRows) {
  const Recording rec = test::syntheticRecording(0.1, 500.0, 4);  // 50 frames < N
  std::size_t first = 0;
  const FeatureMatrix m = extractFeatures(rec, FeatureConfig{}, &first);
  EXPECT_EQ(m.rows(), 0u);
  EXPECT_EQ(m.cols(), 184u);
  EXPECT_EQ(first, 84u);
}

TEST(ExtractFeatures, RejectsASampleRateOtherThanTheConfigs) {
  const Recording rec = test::syntheticRecording(0.5, 1000.0, 4);
  try {
    extractFeatures(rec, FeatureConfig{});  // 500 Hz config, 1 kHz recording
    ADD_FAILURE() << "a rate mismatch was accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("sample_rate_hz"), std::string::npos) << e.what();
  }
  EXPECT_EQ(extractFeatures(rec, FeatureConfig{85, 10, 110.0, 1000.0}).rows(), rec.frames.size() - 84);
}

}  // namespace
}  // namespace cep
