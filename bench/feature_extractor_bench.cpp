// Per-frame cost of the FeatureExtractor (SPEC §4): one push() of a frame into a warmed-up
// extractor computing all 184 features over N = 85 samples.

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include "cep/core/feature_extractor.hpp"

namespace {

/// A pre-generated free-air-like stream at 500 Hz: smooth joint motion, noisy torques and wrench,
/// a slowly rotating orientation (local to this file so that the benchmark links only cep::core).
std::vector<cep::Frame> benchFrames(std::size_t count, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<cep::Frame> frames(count);
  for (std::size_t i = 0; i < count; ++i) {
    cep::Frame& f = frames[i];
    f.t = static_cast<double>(i) / 500.0;
    for (std::size_t j = 0; j < cep::kJointCount; ++j) {
      const double phase = static_cast<double>(j);
      f.q[j] = 0.5 * std::sin(0.3 * (phase + 1.0) * f.t + phase);
      f.tau_ext[j] = 0.3 * std::sin(1.1 * f.t + phase) + 0.05 * noise(rng);
    }
    for (std::size_t d = 0; d < cep::kWrenchDim; ++d) f.w[d] = (d < 3 ? 0.2 : 0.02) * noise(rng);
    f.p = {0.5 + 0.1 * std::cos(f.q[0]), 0.1 * std::sin(f.q[0]), 0.6 + 0.05 * f.q[1]};
    const double half = 0.5 * f.q[6];
    f.o = {std::cos(half), 0.0, 0.0, std::sin(half)};
  }
  return frames;
}

void BM_FeatureExtractorFrame(benchmark::State& state) {
  const std::vector<cep::Frame> frames = benchFrames(5000, 7);
  cep::FeatureExtractor extractor(cep::FeatureConfig{});  // N = 85, all 184 features
  std::size_t next = 0;
  for (; next < 2 * extractor.config().window; ++next) extractor.push(frames[next]);
  for (auto _ : state) {
    const bool full = extractor.push(frames[next]);
    benchmark::DoNotOptimize(full);
    benchmark::DoNotOptimize(extractor.features().data());
    benchmark::ClobberMemory();
    if (++next == frames.size()) next = 0;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.counters["features"] = static_cast<double>(extractor.featureCount());
}
BENCHMARK(BM_FeatureExtractorFrame);

}  // namespace
