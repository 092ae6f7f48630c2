#include "cep/core/fast_svm_predictor.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "support/alloc_counter.hpp"
#include "support/svm_data.hpp"

namespace cep {
namespace {

using test::Dataset;
using test::blobs;

SvmModel trainModel(const Dataset& d, double c, double gamma) {
  SvmParams p;
  p.c = c;
  p.gamma = gamma;
  return SvmModel::train(d.x, d.y, p);
}

// Random inputs: half near the data (a training row plus noise), half anywhere in a box far
// wider than the data (where every kernel value is tiny and the decision is -rho).
std::vector<std::vector<double>> probeInputs(const Dataset& d, std::size_t n, double noise, double far_box,
                                             unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<std::size_t> pick(0, d.x.rows() - 1);
  std::normal_distribution<double> jitter(0.0, noise);
  std::uniform_real_distribution<double> box(-far_box, far_box);
  std::vector<std::vector<double>> out;
  for (std::size_t t = 0; t < n; ++t) {
    std::vector<double> x(d.x.cols());
    if (t % 2 == 0) {
      const auto r = d.x.row(pick(rng));
      for (std::size_t j = 0; j < x.size(); ++j) x[j] = r[j] + jitter(rng);
    } else {
      for (double& v : x) v = box(rng);
    }
    out.push_back(std::move(x));
  }
  return out;
}

struct Agreement {
  std::size_t label_mismatches = 0;
  double max_prob_diff = 0.0;
  double max_decision_diff = 0.0;  // relative to 1 + |libsvm value|
  std::set<int> labels_seen;
};

Agreement compare(const SvmModel& reference, const std::vector<std::vector<double>>& inputs) {
  const FastSvmPredictor fast(reference.data());
  auto ws = fast.makeWorkspace();
  const auto k = static_cast<std::size_t>(reference.classCount());
  std::vector<double> p_ref(k), p_fast(k), d_ref(k * (k - 1) / 2), d_fast(k * (k - 1) / 2);
  Agreement a;
  for (const auto& x : inputs) {
    const int l_ref = reference.predictProbability(x, p_ref);
    const int l_fast = fast.predictProbability(x, ws, p_fast);
    a.label_mismatches += l_ref != l_fast;
    a.labels_seen.insert(l_ref);
    for (std::size_t c = 0; c < k; ++c) a.max_prob_diff = std::max(a.max_prob_diff, std::fabs(p_ref[c] - p_fast[c]));
    reference.decisionValues(x, d_ref);
    fast.decisionValues(x, ws, d_fast);
    for (std::size_t p = 0; p < d_ref.size(); ++p) {
      a.max_decision_diff = std::max(a.max_decision_diff, std::fabs(d_ref[p] - d_fast[p]) / (1.0 + std::fabs(d_ref[p])));
    }
  }
  return a;
}

void expectAgreement(const SvmModel& reference, const Dataset& d, double noise, double far_box, unsigned seed) {
  const auto inputs = probeInputs(d, 2000, noise, far_box, seed);
  const Agreement a = compare(reference, inputs);
  EXPECT_EQ(a.label_mismatches, 0u);
  EXPECT_LE(a.max_prob_diff, 1e-9);
  EXPECT_LE(a.max_decision_diff, 1e-11);
  // The probes must exercise more than one verdict, or the label check means little.
  EXPECT_GE(a.labels_seen.size(), std::min<std::size_t>(2, reference.labels().size()));
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g", a.max_prob_diff);
  ::testing::Test::RecordProperty("max_prob_diff", buf);
  std::snprintf(buf, sizeof buf, "%.3g", a.max_decision_diff);
  ::testing::Test::RecordProperty("max_decision_diff", buf);
}

TEST(FastSvmPredictor, MatchesLibsvmOnTwoClassModel) {
  const Dataset d = blobs({0, 1}, 60, 5, 3.0, 1.0, 1);
  expectAgreement(trainModel(d, 1.0, 0.2), d, 0.5, 8.0, 101);
}

TEST(FastSvmPredictor, MatchesLibsvmOnTwoClassPlusMinusOneModel) {
  const Dataset d = blobs({-1, 1}, 60, 4, 3.0, 1.0, 2);  // libsvm reorders the labels to {+1, -1}
  const SvmModel m = trainModel(d, 2.0, 0.3);
  ASSERT_EQ(m.labels(), (std::vector<int>{1, -1}));
  expectAgreement(m, d, 0.5, 8.0, 102);
}

TEST(FastSvmPredictor, MatchesLibsvmOnThreeClassModelWithNonContiguousLabels) {
  const Dataset d = blobs({3, 0, 2}, 50, 6, 3.0, 1.0, 3);
  const SvmModel m = trainModel(d, 1.0, 0.15);
  ASSERT_EQ(m.labels(), (std::vector<int>{3, 0, 2}));
  expectAgreement(m, d, 0.7, 8.0, 103);
}

TEST(FastSvmPredictor, MatchesLibsvmOnFourClassModel) {
  const Dataset d = blobs({0, 1, 2, 3}, 50, 5, 2.5, 1.0, 4);
  expectAgreement(trainModel(d, 4.0, 0.25), d, 0.7, 8.0, 104);
}

TEST(FastSvmPredictor, MatchesLibsvmOnFourClassModelOver184Features) {
  // Normalised-feature-like data: 184 features around [0, 1], the default gamma 1/184.
  const Dataset d = blobs({2, 3, 0, 1}, 60, 184, 1.0, 0.3, 5);
  const SvmModel m = trainModel(d, 1.0, 1.0 / 184);
  EXPECT_GT(m.supportVectorCount(), 50u);
  expectAgreement(m, d, 0.2, 3.0, 105);
}

TEST(FastSvmPredictor, MatchesLibsvmWhenDataSitFarFromTheOrigin) {
  // ||x||^2 ~ 4e6 here: a kernel computed as ||x||^2 + ||sv||^2 - 2 x.sv would lose ~1e-9 of every distance.
  const Dataset d = blobs({0, 1, 2}, 40, 4, 3.0, 1.0, 6, 1000.0);
  expectAgreement(trainModel(d, 1.0, 0.3), d, 0.5, 1.0, 106);
}

TEST(FastSvmPredictor, RepeatedPredictionsAreBitIdentical) {
  // The workspace alternates the direction of its pass over the SVs; the result must not depend on it.
  const Dataset d = blobs({0, 1, 2}, 60, 7, 3.0, 1.0, 19);  // 180 rows: several SV panels, the last partial
  const SvmModel m = trainModel(d, 1.0, 0.2);
  ASSERT_GT(m.supportVectorCount(), 64u);
  const FastSvmPredictor fast(m.data());
  auto ws = fast.makeWorkspace();
  std::vector<double> first(3), again(3);
  for (const auto& x : probeInputs(d, 50, 0.5, 5.0, 20)) {
    const int label = fast.predictProbability(x, ws, first);
    for (int rep = 0; rep < 3; ++rep) {
      EXPECT_EQ(fast.predictProbability(x, ws, again), label);
      EXPECT_EQ(again, first);
    }
  }
}

TEST(FastSvmPredictor, DecisionValuesFollowLibsvmPairOrder) {
  // Far from every SV each kernel value is ~0, so decision value p is exactly -rho[p].
  const Dataset d = blobs({0, 1, 2, 3}, 20, 3, 3.0, 0.5, 7);
  const SvmModel m = trainModel(d, 1.0, 0.5);
  const FastSvmPredictor fast(m.data());
  auto ws = fast.makeWorkspace();
  std::vector<double> dec(6);
  const std::vector<double> far{1e3, -1e3, 1e3};
  fast.decisionValues(far, ws, dec);
  for (std::size_t p = 0; p < 6; ++p) EXPECT_DOUBLE_EQ(dec[p], -m.data().rho[p]) << "pair " << p;
}

TEST(FastSvmPredictor, TwoClassProbabilityIsTheClampedPlattSigmoid) {
  const Dataset d = blobs({4, 9}, 40, 3, 2.0, 1.0, 8);
  const SvmModel m = trainModel(d, 1.0, 0.3);
  const FastSvmPredictor fast(m.data());
  auto ws = fast.makeWorkspace();
  const double a = m.data().prob_a[0], b = m.data().prob_b[0];
  std::vector<double> prob(2), dec(1);
  for (const auto& x : probeInputs(d, 200, 0.5, 5.0, 9)) {
    const int label = fast.predictProbability(x, ws, prob);
    fast.decisionValues(x, ws, dec);
    const double p = std::clamp(1.0 / (1.0 + std::exp(a * dec[0] + b)), 1e-7, 1.0 - 1e-7);
    EXPECT_NEAR(prob[0], p, 1e-12);
    EXPECT_DOUBLE_EQ(prob[0] + prob[1], 1.0);
    EXPECT_EQ(label, prob[0] > prob[1] ? fast.labels()[0] : fast.labels()[1]);
  }
}

TEST(FastSvmPredictor, MulticlassProbabilitiesArePositiveAndSumToOne) {
  const Dataset d = blobs({0, 1, 2, 3}, 30, 4, 3.0, 1.0, 10);
  const SvmModel m = trainModel(d, 1.0, 0.3);
  const FastSvmPredictor fast(m.data());
  auto ws = fast.makeWorkspace();
  std::vector<double> prob(4);
  for (const auto& x : probeInputs(d, 300, 0.5, 5.0, 11)) {
    const int label = fast.predictProbability(x, ws, prob);
    EXPECT_NEAR(prob[0] + prob[1] + prob[2] + prob[3], 1.0, 1e-9);
    EXPECT_GT(*std::min_element(prob.begin(), prob.end()), 0.0);
    const auto best = std::max_element(prob.begin(), prob.end()) - prob.begin();
    EXPECT_EQ(label, fast.labels()[static_cast<std::size_t>(best)]);
  }
}

TEST(FastSvmPredictor, AllocatesNothingPerFrameAfterWarmUp) {
  const Dataset d = blobs({0, 1, 2, 3}, 40, 184, 1.0, 0.3, 12);
  const SvmModel m = trainModel(d, 1.0, 1.0 / 184);
  const FastSvmPredictor fast(m.data());
  auto ws = fast.makeWorkspace();
  const auto inputs = probeInputs(d, 50, 0.2, 3.0, 13);
  std::vector<double> prob(4), dec(6);
  fast.predictProbability(inputs[0], ws, prob);  // warm-up
  const test::AllocationScope scope;
  int checksum = 0;
  for (const auto& x : inputs) {
    checksum += fast.predictProbability(x, ws, prob);
    fast.decisionValues(x, ws, dec);
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_GE(checksum, 0);
}

TEST(FastSvmPredictor, PredictorCopiesAndSeparateWorkspacesAgreeAcrossThreads) {
  const Dataset d = blobs({0, 1, 2}, 40, 5, 3.0, 1.0, 14);
  const SvmModel m = trainModel(d, 1.0, 0.2);
  const FastSvmPredictor fast(m.data());
  const auto inputs = probeInputs(d, 400, 0.5, 5.0, 15);
  std::vector<int> expected;
  {
    auto ws = fast.makeWorkspace();
    std::vector<double> prob(3);
    for (const auto& x : inputs) expected.push_back(fast.predictProbability(x, ws, prob));
  }
  std::vector<std::vector<int>> got(2);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < 2; ++t) {
    threads.emplace_back([&, t] {
      const FastSvmPredictor copy = fast;  // shares the immutable model
      auto ws = copy.makeWorkspace();
      auto moved = std::move(ws);
      std::vector<double> prob(3);
      for (const auto& x : inputs) got[t].push_back(copy.predictProbability(x, moved, prob));
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(got[0], expected);
  EXPECT_EQ(got[1], expected);
}

TEST(FastSvmPredictor, RejectsWrongSizesForeignWorkspaceAndNonFiniteInput) {
  const Dataset d = blobs({0, 1, 2}, 10, 3, 3.0, 0.5, 16);
  const FastSvmPredictor fast(trainModel(d, 1.0, 0.5).data());
  EXPECT_EQ(fast.featureCount(), 3u);
  EXPECT_EQ(fast.classCount(), 3);
  auto ws = fast.makeWorkspace();
  std::vector<double> prob(3), prob2(2), dec(3);
  const std::vector<double> x{0.0, 1.0, 2.0}, short_x{0.0, 1.0};
  EXPECT_THROW(fast.predictProbability(short_x, ws, prob), InvalidArgument);
  EXPECT_THROW(fast.predictProbability(x, ws, prob2), InvalidArgument);
  EXPECT_THROW(fast.decisionValues(x, ws, prob2), InvalidArgument);
  FastSvmPredictor::Workspace empty;
  EXPECT_THROW(fast.predictProbability(x, empty, prob), InvalidArgument);
  const Dataset other = blobs({0, 1}, 10, 3, 3.0, 0.5, 17);
  auto foreign = FastSvmPredictor(trainModel(other, 1.0, 0.5).data()).makeWorkspace();
  EXPECT_THROW(fast.predictProbability(x, foreign, prob), InvalidArgument);
  const std::vector<double> nan{0.0, std::numeric_limits<double>::quiet_NaN(), 2.0};
  EXPECT_THROW(fast.predictProbability(nan, ws, prob), InvalidArgument);
  EXPECT_NO_THROW(fast.predictProbability(x, ws, prob));
}

TEST(FastSvmPredictor, RejectsModelsWithoutProbabilityOrInconsistent) {
  const Dataset d = blobs({0, 1}, 10, 2, 3.0, 0.5, 18);
  SvmParams p;
  p.gamma = 0.5;
  p.probability = false;
  EXPECT_THROW(FastSvmPredictor(SvmModel::train(d.x, d.y, p).data()), ModelError);
  SvmModelData bad = trainModel(d, 1.0, 0.5).data();
  bad.sv_coef[0].pop_back();
  EXPECT_THROW(FastSvmPredictor{bad}, ModelError);
}

}  // namespace
}  // namespace cep
