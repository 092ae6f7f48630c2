// Per-frame cost of the SVM verdict (SPEC §6): FastSvmPredictor vs libsvm's
// svm_predict_probability on the same 4-class RBF model over 184 features, for models of
// 1000 and 2000 support vectors (the argument is the number of training rows; all become SVs).

#include <benchmark/benchmark.h>

#include <algorithm>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "bench_models.hpp"

namespace {

using cep::bench::SvmBenchModel;
constexpr int kClasses = cep::bench::kBenchClasses;

const SvmBenchModel& benchModel(std::size_t rows) { return cep::bench::svmBenchModel(rows); }

void setCounters(benchmark::State& state, const SvmBenchModel& m) {
  state.counters["support_vectors"] = static_cast<double>(m.model.supportVectorCount());
  state.counters["features"] = static_cast<double>(m.model.featureCount());
  state.counters["classes"] = m.model.classCount();
  state.SetLabel(std::to_string(m.model.supportVectorCount()) + " SVs");
}

// Best repetition: the fast path is memory-bound, so other processes sharing the L3 cache inflate
// its mean far more than libsvm's compute-bound loop; the minimum shows the undisturbed cost.
double minimum(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

void BM_SvmPredictFast(benchmark::State& state) {
  const SvmBenchModel& m = benchModel(static_cast<std::size_t>(state.range(0)));
  auto ws = m.fast.makeWorkspace();
  std::vector<double> prob(kClasses);
  std::size_t i = 0;
  for (auto _ : state) {
    const int label = m.fast.predictProbability(m.inputs[i++ % m.inputs.size()], ws, prob);
    benchmark::DoNotOptimize(label);
    benchmark::DoNotOptimize(prob.data());
    benchmark::ClobberMemory();
  }
  setCounters(state, m);
}
BENCHMARK(BM_SvmPredictFast)->Arg(1000)->Arg(2000)->Unit(benchmark::kMicrosecond)->ComputeStatistics("min", minimum);

// libsvm itself, through SvmModel (which adds a dense-to-node conversion of 184 values per call).
void BM_SvmPredictLibsvm(benchmark::State& state) {
  const SvmBenchModel& m = benchModel(static_cast<std::size_t>(state.range(0)));
  std::vector<double> prob(kClasses);
  std::size_t i = 0;
  for (auto _ : state) {
    const int label = m.model.predictProbability(m.inputs[i++ % m.inputs.size()], prob);
    benchmark::DoNotOptimize(label);
    benchmark::DoNotOptimize(prob.data());
    benchmark::ClobberMemory();
  }
  setCounters(state, m);
}
BENCHMARK(BM_SvmPredictLibsvm)->Arg(1000)->Arg(2000)->Unit(benchmark::kMicrosecond)->ComputeStatistics("min", minimum);

}  // namespace
