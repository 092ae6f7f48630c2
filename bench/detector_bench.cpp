// Cost of the contact event detectors (SPEC §5): the per-frame flag of the TBM and the DBM,
// and the offline changepoint search on a 60 s distance series at 500 Hz.

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <span>
#include <vector>

#include "cep/core/changepoints.hpp"
#include "cep/core/distance_detector.hpp"
#include "cep/core/recording.hpp"
#include "cep/core/threshold_detector.hpp"
#include "support/test_data.hpp"

namespace {

/// A free-air-like run at 500 Hz (the synthetic recording of the tests).
cep::Recording benchRecording(std::size_t count, std::uint32_t seed) {
  return cep::test::syntheticRecording(static_cast<double>(count) / 500.0, 500.0, seed);
}

void BM_ThresholdDetectorFrame(benchmark::State& state) {
  const std::vector<cep::Recording> free_air = {benchRecording(5000, 1), benchRecording(5000, 2)};
  const auto detector = cep::ThresholdDetector::fit(free_air);
  const cep::Recording run = benchRecording(1024, 3);
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(detector.flag(run.frames[i]));
    i = (i + 1) & 1023;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ThresholdDetectorFrame);

void BM_DistanceDetectorFrame(benchmark::State& state) {
  const std::vector<cep::Recording> free_air = {benchRecording(5000, 1), benchRecording(5000, 2)};
  const cep::DistanceDetector detector(cep::ChannelSet::all(),
                                       cep::DistanceDetector::fitScales(free_air, cep::ChannelSet::all()), 50.0);
  const cep::Recording run = benchRecording(1024, 3);
  const cep::Recording reference = benchRecording(1024, 4);
  std::size_t i = 0;
  for (auto _ : state) {
    const double d = detector.distance(run.frames[i], reference.frames[i]);
    benchmark::DoNotOptimize(d);
    benchmark::DoNotOptimize(d > detector.threshold());
    i = (i + 1) & 1023;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_DistanceDetectorFrame);

/// A distance-like series: |noise| with three contacts (six changepoints) of different levels.
std::vector<double> distanceSeries(std::size_t n) {
  std::mt19937 rng(2024);
  std::normal_distribution<double> g(0.0, 1.0);
  const std::size_t steps[] = {5000, 6000, 12000, 14500, 21000, 21800};
  const double level[] = {1.0, 20.0, 1.0, 30.0, 1.0, 15.0, 1.0};
  std::vector<double> d(n);
  std::size_t seg = 0;
  for (std::size_t i = 0; i < n; ++i) {
    while (seg < 6 && i >= steps[seg]) ++seg;
    d[i] = std::abs(g(rng)) * level[seg];
  }
  return d;
}

void BM_Changepoints30k(benchmark::State& state) {
  const std::vector<double> d = distanceSeries(30000);
  for (auto _ : state) {
    auto r = cep::findChangepoints(d, 6);
    benchmark::DoNotOptimize(r.cost);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(d.size()));
}
BENCHMARK(BM_Changepoints30k)->Unit(benchmark::kMillisecond);

/// One penalised pass (the unit of work of the K-search) with few changepoints.
void BM_ChangepointsPenalized30k(benchmark::State& state) {
  const std::vector<double> d = distanceSeries(30000);
  for (auto _ : state) {
    auto r = cep::findChangepointsPenalized(d, 50.0);
    benchmark::DoNotOptimize(r.cost);
  }
}
BENCHMARK(BM_ChangepointsPenalized30k)->Unit(benchmark::kMillisecond);

/// K = 20 on the same series: beyond its six true changepoints, off the hull, restricted fallback.
void BM_Changepoints30kK20(benchmark::State& state) {
  const std::vector<double> d = distanceSeries(30000);
  for (auto _ : state) {
    auto r = cep::findChangepoints(d, 20);
    benchmark::DoNotOptimize(r.cost);
  }
}
BENCHMARK(BM_Changepoints30kK20)->Unit(benchmark::kMillisecond);

}  // namespace
