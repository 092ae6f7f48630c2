// Per-frame cost of the whole core frame path (acceptance: features + detector + fast
// predict <= 50 us median, zero allocations — the latter is a unit test).

#include <benchmark/benchmark.h>

#include <memory>

#include "bench_models.hpp"
#include "cep/core/contact_event_pipeline.hpp"
#include "cep/core/feature_extractor.hpp"
#include "cep/core/normalizer.hpp"
#include "cep/core/threshold_detector.hpp"
#include "support/test_data.hpp"
#include "support/test_model.hpp"

namespace cep::bench {
namespace {

/// 200 s at 500 Hz, in contact almost all the time (so the SVM runs on nearly every frame).
const Recording& longContact() {
  static const Recording r = test::syntheticRecording(
      200.0, 500.0, 5, {test::SyntheticContact{0.5, 199.0, 20.0, 0.1, ContactClass::kControlContact}});
  return r;
}

/// Worst case of acceptance item 4, composed by hand: every frame goes through the feature
/// extractor (184 features, N = 85), the TBM detector and the fast SVM of the benchmark model
/// (arg: its training rows, about its number of support vectors), whatever the detector says.
void BM_CoreFrameWorstCase(benchmark::State& state) {
  const SvmBenchModel& m = svmBenchModel(static_cast<std::size_t>(state.range(0)));
  const Recording& rec = longContact();
  FeatureConfig cfg;
  FeatureExtractor fx(cfg);
  const ThresholdDetector tbm = ThresholdDetector::fit(std::vector<Recording>{test::syntheticRecording(10.0, 500.0, 1)});
  // Scale features into the benchmark model's [0, 1] input range.
  const Normalizer norm = Normalizer::fit(extractFeatures(rec, cfg));
  auto ws = m.fast.makeWorkspace();
  std::vector<double> scaled(kBenchFeatures), prob(kBenchClasses);
  std::size_t i = 0, flagged = 0;
  for (auto _ : state) {
    if (i == rec.frames.size()) {
      i = 0;
      fx.reset();
    }
    const Frame& f = rec.frames[i++];
    const bool ready = fx.push(f);
    flagged += tbm.flag(f) ? 1 : 0;
    if (ready) {
      std::copy(fx.features().begin(), fx.features().end(), scaled.begin());
      norm.apply(std::span<double>(scaled));
      benchmark::DoNotOptimize(m.fast.predictProbability(scaled, ws, prob));
    }
    benchmark::ClobberMemory();
  }
  state.counters["support_vectors"] = static_cast<double>(m.fast.supportVectorCount());
  state.counters["flagged_share"] = static_cast<double>(flagged) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_CoreFrameWorstCase)->Arg(1000)->Arg(2000)->ArgName("rows")->Unit(benchmark::kMicrosecond);

/// The product path: ContactEventPipeline::process with a model trained on synthetic data
/// (its own SVM size), frames in contact (arg 1) or in free air (arg 0).
void BM_PipelineFrame(benchmark::State& state) {
  static const auto model = std::make_shared<const PipelineModel>(test::trainedTestArtifact(DetectionMethod::kTbm));
  static const Recording free_air = test::syntheticRecording(200.0, 500.0, 5);
  const Recording& rec = state.range(0) == 1 ? longContact() : free_air;
  ContactEventPipeline p(model, ChannelSet::all());
  std::size_t i = 0, classified = 0;
  for (auto _ : state) {
    if (i == rec.frames.size()) {
      i = 0;
      p.reset();
    }
    classified += p.process(rec.frames[i++]).classified ? 1 : 0;
  }
  state.counters["support_vectors"] = static_cast<double>(model->artifact().svm.support_vectors.rows());
  state.counters["classified_share"] = static_cast<double>(classified) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_PipelineFrame)->Arg(0)->Arg(1)->ArgName("in_contact")->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace cep::bench
