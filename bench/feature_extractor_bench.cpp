// Per-frame cost of the FeatureExtractor (SPEC §4): one push() of a frame into a warmed-up
// extractor computing all 184 features over N = 85 samples.

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include "cep/core/feature_extractor.hpp"
#include "support/test_data.hpp"

namespace {

/// A pre-generated free-air-like stream at 500 Hz (the synthetic recording of the tests).
std::vector<cep::Frame> benchFrames(std::size_t count, std::uint32_t seed) {
  return cep::test::syntheticRecording(static_cast<double>(count) / 500.0, 500.0, seed).frames;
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
