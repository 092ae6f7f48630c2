#include "cep/core/svm_model.hpp"
#include "support/svm_data.hpp"

#include <gtest/gtest.h>
#include <svm.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace cep {
namespace {

using test::Dataset;
using test::blobs;

SvmParams params(double c, double gamma) {
  SvmParams p;
  p.c = c;
  p.gamma = gamma;
  return p;
}

// Decision values straight from the plain description, by the textbook formula (independent of
// libsvm's node arrays): f_ij(x) = sum_{s in i} coef[j-1][s] k(x,s) + sum_{s in j} coef[i][s] k(x,s) - rho_ij.
std::vector<double> naiveDecisionValues(const SvmModelData& m, std::span<const double> x) {
  std::vector<double> kv(m.support_vectors.rows());
  for (std::size_t s = 0; s < kv.size(); ++s) {
    double d2 = 0.0;
    for (std::size_t j = 0; j < x.size(); ++j) d2 += (x[j] - m.support_vectors(s, j)) * (x[j] - m.support_vectors(s, j));
    kv[s] = std::exp(-m.gamma * d2);
  }
  std::vector<std::size_t> start(m.nr_class, 0);
  for (int c = 1; c < m.nr_class; ++c) start[c] = start[c - 1] + m.n_sv[c - 1];
  std::vector<double> out;
  std::size_t p = 0;
  for (int i = 0; i < m.nr_class; ++i) {
    for (int j = i + 1; j < m.nr_class; ++j) {
      double sum = 0.0;
      for (int s = 0; s < m.n_sv[i]; ++s) sum += m.sv_coef[j - 1][start[i] + s] * kv[start[i] + s];
      for (int s = 0; s < m.n_sv[j]; ++s) sum += m.sv_coef[i][start[j] + s] * kv[start[j] + s];
      out.push_back(sum - m.rho[p++]);
    }
  }
  return out;
}

TEST(SvmModel, TrainsSeparableBlobsAndPredictsTheirLabels) {
  const Dataset d = blobs({0, 1, 2, 3}, 30, 4, 10.0, 0.5, 1);
  const SvmModel m = SvmModel::train(d.x, d.y, params(10.0, 0.5));
  EXPECT_EQ(m.classCount(), 4);
  EXPECT_EQ(m.featureCount(), 4u);
  EXPECT_TRUE(m.hasProbability());
  EXPECT_GT(m.supportVectorCount(), 0u);
  EXPECT_LE(m.supportVectorCount(), d.x.rows());
  std::vector<double> prob(4);
  std::size_t correct_vote = 0, correct_prob = 0;
  for (std::size_t i = 0; i < d.x.rows(); ++i) {
    correct_vote += m.predict(d.x.row(i)) == d.y[i];
    correct_prob += m.predictProbability(d.x.row(i), prob) == d.y[i];
    double sum = 0.0;
    for (double p : prob) {
      EXPECT_GE(p, 0.0);
      sum += p;
    }
    EXPECT_NEAR(sum, 1.0, 1e-6);
  }
  EXPECT_EQ(correct_vote, d.x.rows());
  EXPECT_EQ(correct_prob, d.x.rows());
}

TEST(SvmModel, LabelsFollowLibsvmFirstOccurrenceOrder) {
  const Dataset d = blobs({3, 0, 2}, 10, 2, 10.0, 0.5, 2);
  EXPECT_EQ(SvmModel::train(d.x, d.y, params(1.0, 0.5)).labels(), (std::vector<int>{3, 0, 2}));
  // libsvm puts +1 first in a {-1, +1} problem even when -1 occurs first.
  const Dataset pm = blobs({-1, 1}, 10, 2, 10.0, 0.5, 3);
  EXPECT_EQ(SvmModel::train(pm.x, pm.y, params(1.0, 0.5)).labels(), (std::vector<int>{1, -1}));
}

TEST(SvmModel, DecisionValuesMatchIndependentComputationFromData) {
  const Dataset d = blobs({5, 1, 7}, 25, 3, 3.0, 1.0, 4);
  const SvmModel m = SvmModel::train(d.x, d.y, params(2.0, 0.3));
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-2.0, 5.0);
  std::vector<double> x(3), dec(3);
  for (int t = 0; t < 200; ++t) {
    for (double& v : x) v = u(rng);
    m.decisionValues(x, dec);
    const auto ref = naiveDecisionValues(m.data(), x);
    for (std::size_t p = 0; p < dec.size(); ++p) EXPECT_NEAR(dec[p], ref[p], 1e-12 * (1.0 + std::fabs(ref[p])));
  }
}

TEST(SvmModel, FromDataRoundTripPredictsIdentically) {
  const Dataset d = blobs({0, 1, 2}, 30, 5, 4.0, 1.0, 6);
  const SvmModel trained = SvmModel::train(d.x, d.y, params(1.0, 0.2));
  const SvmModel rebuilt = SvmModel::fromData(trained.data());
  EXPECT_EQ(rebuilt.data(), trained.data());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 5.0);
  std::vector<double> x(5), p1(3), p2(3), d1(3), d2(3);
  for (int t = 0; t < 300; ++t) {
    for (double& v : x) v = u(rng);
    EXPECT_EQ(trained.predictProbability(x, p1), rebuilt.predictProbability(x, p2));
    EXPECT_EQ(p1, p2);  // bit for bit: the same svm_model content
    EXPECT_EQ(trained.predict(x), rebuilt.predict(x));
    trained.decisionValues(x, d1);
    rebuilt.decisionValues(x, d2);
    EXPECT_EQ(d1, d2);
  }
}

TEST(SvmModel, SupportVectorsAreStoredDenseIncludingZeroFeatures) {
  Dataset d = blobs({0, 1}, 20, 3, 4.0, 1.0, 8);
  for (std::size_t i = 0; i < d.x.rows(); ++i) d.x(i, 1) = 0.0;  // a feature libsvm stores sparsely (absent)
  d.x(0, 0) = 0.0;
  const SvmModel m = SvmModel::train(d.x, d.y, params(1.0, 0.5));
  const FeatureMatrix& sv = m.data().support_vectors;
  EXPECT_EQ(sv.cols(), 3u);
  ASSERT_EQ(sv.rows(), m.supportVectorCount());
  for (std::size_t s = 0; s < sv.rows(); ++s) {
    EXPECT_EQ(sv(s, 1), 0.0);
    // every SV is one of the training rows, in full
    bool found = false;
    for (std::size_t i = 0; i < d.x.rows() && !found; ++i) found = std::equal(sv.row(s).begin(), sv.row(s).end(), d.x.row(i).begin());
    EXPECT_TRUE(found) << "support vector " << s << " is not a training row";
  }
}

TEST(SvmModel, TrainingIsDeterministicForASeed) {
  const Dataset d = blobs({0, 1, 2}, 20, 3, 2.0, 1.0, 9);
  SvmParams p = params(1.0, 0.5);
  const SvmModel a = SvmModel::train(d.x, d.y, p);
  const SvmModel b = SvmModel::train(d.x, d.y, p);
  EXPECT_EQ(a.data(), b.data());
  p.seed = 12345;  // the Platt fit's internal folds change, so the sigmoids do
  EXPECT_NE(SvmModel::train(d.x, d.y, p).data().prob_a, a.data().prob_a);
}

TEST(SvmModel, ModelWithoutProbabilityStillVotes) {
  const Dataset d = blobs({0, 1, 2}, 15, 2, 10.0, 0.5, 10);
  SvmParams p = params(1.0, 0.5);
  p.probability = false;
  const SvmModel m = SvmModel::train(d.x, d.y, p);
  EXPECT_FALSE(m.hasProbability());
  EXPECT_TRUE(m.data().prob_a.empty());
  EXPECT_TRUE(m.data().prob_b.empty());
  EXPECT_EQ(m.predict(d.x.row(0)), d.y[0]);
  std::vector<double> prob(3);
  EXPECT_THROW(m.predictProbability(d.x.row(0), prob), ModelError);
}

TEST(SvmModel, ClassWeightsShiftTheBoundaryTowardsTheOtherClass) {
  const Dataset d = blobs({0, 1}, 100, 2, 1.0, 1.0, 11);  // heavily overlapping
  SvmParams p = params(1.0, 0.5);
  p.probability = false;
  const SvmModel plain = SvmModel::train(d.x, d.y, p);
  p.class_weights = {{1, 20.0}, {42, 3.0}};  // label 42 is absent: ignored
  const SvmModel weighted = SvmModel::train(d.x, d.y, p);
  std::size_t ones_plain = 0, ones_weighted = 0;
  for (std::size_t i = 0; i < d.x.rows(); ++i) {
    ones_plain += plain.predict(d.x.row(i)) == 1;
    ones_weighted += weighted.predict(d.x.row(i)) == 1;
  }
  EXPECT_GT(ones_weighted, ones_plain);
}

TEST(SvmModel, TrainRejectsBadInput) {
  const Dataset d = blobs({0, 1}, 5, 2, 5.0, 0.5, 12);
  const SvmParams p = params(1.0, 0.5);
  std::vector<int> short_y(d.y.begin(), d.y.end() - 1);
  EXPECT_THROW(SvmModel::train(d.x, short_y, p), InvalidArgument);
  EXPECT_THROW(SvmModel::train(FeatureMatrix{}, std::vector<int>{}, p), InvalidArgument);
  const std::vector<int> one_class(d.y.size(), 1);
  EXPECT_THROW(SvmModel::train(d.x, one_class, p), InvalidArgument);
  FeatureMatrix nan_x = d.x;
  nan_x(3, 1) = std::numeric_limits<double>::quiet_NaN();
  try {
    SvmModel::train(nan_x, d.y, p);
    FAIL() << "NaN accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("row 3, column 1"), std::string::npos) << e.what();
  }
  FeatureMatrix inf_x = d.x;
  inf_x(0, 0) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(SvmModel::train(inf_x, d.y, p), InvalidArgument);
}

TEST(SvmModel, TrainRejectsBadParametersWithLibsvmMessage) {
  const Dataset d = blobs({0, 1}, 5, 2, 5.0, 0.5, 13);
  try {
    SvmModel::train(d.x, d.y, params(-1.0, 0.5));
    FAIL() << "C < 0 accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("C <= 0"), std::string::npos) << e.what();  // svm_check_parameter's text
  }
  try {
    SvmModel::train(d.x, d.y, params(1.0, -0.5));
    FAIL() << "gamma < 0 accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("gamma < 0"), std::string::npos) << e.what();
  }
  EXPECT_THROW(SvmModel::train(d.x, d.y, params(1.0, 0.0)), InvalidArgument);
  EXPECT_THROW(SvmModel::train(d.x, d.y, params(std::numeric_limits<double>::quiet_NaN(), 0.5)), InvalidArgument);
  SvmParams p = params(1.0, 0.5);
  p.eps = 0.0;
  EXPECT_THROW(SvmModel::train(d.x, d.y, p), InvalidArgument);
  p = params(1.0, 0.5);
  p.class_weights = {{0, -2.0}};
  EXPECT_THROW(SvmModel::train(d.x, d.y, p), InvalidArgument);
  p.class_weights = {{0, 2.0}, {0, 3.0}};
  EXPECT_THROW(SvmModel::train(d.x, d.y, p), InvalidArgument);
}

TEST(SvmModel, PredictRejectsWrongSizesAndNonFiniteInput) {
  const Dataset d = blobs({0, 1}, 10, 3, 5.0, 0.5, 14);
  const SvmModel m = SvmModel::train(d.x, d.y, params(1.0, 0.5));
  const std::vector<double> two{0.0, 0.0};
  std::vector<double> prob(2), prob3(3), dec(1);
  EXPECT_THROW(m.predict(two), InvalidArgument);
  EXPECT_THROW(m.predictProbability(two, prob), InvalidArgument);
  EXPECT_THROW(m.predictProbability(d.x.row(0), prob3), InvalidArgument);
  EXPECT_THROW(m.decisionValues(two, dec), InvalidArgument);
  const std::vector<double> nan{0.0, std::numeric_limits<double>::quiet_NaN(), 0.0};
  EXPECT_THROW(m.predictProbability(nan, prob), InvalidArgument);
}

TEST(SvmModel, FromDataRejectsInconsistentDescriptions) {
  const Dataset d = blobs({0, 1, 2}, 10, 2, 5.0, 0.5, 15);
  const SvmModelData good = SvmModel::train(d.x, d.y, params(1.0, 0.5)).data();
  EXPECT_NO_THROW(SvmModel::fromData(good));
  const auto expectModelError = [](SvmModelData bad, const char* what) {
    EXPECT_THROW(SvmModel::fromData(bad), ModelError) << what;
  };
  SvmModelData bad = good;
  bad.nr_class = 1;
  expectModelError(bad, "nr_class 1");
  bad = good;
  bad.label.pop_back();
  expectModelError(bad, "missing label");
  bad = good;
  bad.label[1] = bad.label[0];
  expectModelError(bad, "duplicate label");
  bad = good;
  bad.n_sv[0] += 1;
  expectModelError(bad, "n_sv sum");
  bad = good;
  bad.sv_coef[1].pop_back();
  expectModelError(bad, "short sv_coef row");
  bad = good;
  bad.sv_coef.pop_back();
  expectModelError(bad, "missing sv_coef row");
  bad = good;
  bad.rho.push_back(0.0);
  expectModelError(bad, "extra rho");
  bad = good;
  bad.prob_b.clear();
  expectModelError(bad, "prob_b missing");
  bad = good;
  bad.gamma = 0.0;
  expectModelError(bad, "gamma 0");
  bad = good;
  bad.support_vectors(0, 0) = std::numeric_limits<double>::infinity();
  expectModelError(bad, "infinite SV");
  bad = good;
  bad.rho[0] = std::numeric_limits<double>::quiet_NaN();
  expectModelError(bad, "NaN rho");
}

TEST(SvmModel, CrossValidateReturnsOneLabelPerRowAndHighAccuracyOnSeparableData) {
  const Dataset d = blobs({2, 0, 1}, 40, 3, 10.0, 0.7, 16);
  const std::vector<int> predicted = crossValidate(d.x, d.y, params(1.0, 0.5), 5);
  ASSERT_EQ(predicted.size(), d.x.rows());
  std::size_t correct = 0;
  for (std::size_t i = 0; i < predicted.size(); ++i) {
    EXPECT_TRUE(predicted[i] == 0 || predicted[i] == 1 || predicted[i] == 2) << predicted[i];
    correct += predicted[i] == d.y[i];
  }
  EXPECT_GE(static_cast<double>(correct) / predicted.size(), 0.95);
  EXPECT_EQ(crossValidate(d.x, d.y, params(1.0, 0.5), 5), predicted);  // reseeded: same folds
}

TEST(SvmModel, CrossValidateOnNoiseIsNearChance) {
  // Labels independent of the features: a CV that leaked the held-out rows would score far above 1/2.
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  FeatureMatrix x(200, 3);
  std::vector<int> y(200);
  for (std::size_t i = 0; i < 200; ++i) {
    for (std::size_t j = 0; j < 3; ++j) x(i, j) = u(rng);
    y[i] = static_cast<int>(i % 2);
  }
  SvmParams p = params(100.0, 50.0);
  p.probability = false;
  const auto predicted = crossValidate(x, y, p, 4);
  std::size_t correct = 0;
  for (std::size_t i = 0; i < y.size(); ++i) correct += predicted[i] == y[i];
  EXPECT_LT(static_cast<double>(correct) / y.size(), 0.65);
}

TEST(SvmModel, CrossValidateRejectsBadFoldCount) {
  const Dataset d = blobs({0, 1}, 5, 2, 5.0, 0.5, 18);
  EXPECT_THROW(crossValidate(d.x, d.y, params(1.0, 0.5), 1), InvalidArgument);
  EXPECT_THROW(crossValidate(d.x, d.y, params(1.0, 0.5), 11), InvalidArgument);
  const std::vector<int> one_class(d.y.size(), 0);
  EXPECT_THROW(crossValidate(d.x, one_class, params(1.0, 0.5), 2), InvalidArgument);
}

// --- Determinism without the process-wide rand() ----------------------------------------------

void silent(const char*) {}

struct LibsvmModelFree {
  void operator()(svm_model* m) const { svm_free_and_destroy_model(&m); }
};

// libsvm itself on `x`, `y` after std::srand(seed): the reference the Platt fit and the CV folds
// of SvmModel must reproduce without touching rand(). Dense rows as sparse nodes, as SvmModel.
struct LibsvmReference {
  std::vector<std::vector<svm_node>> nodes;
  std::vector<svm_node*> rows;
  std::vector<double> labels;
  std::vector<int> weight_label;
  std::vector<double> weight;
  svm_parameter param{};

  LibsvmReference(const FeatureMatrix& x, std::span<const int> y, const SvmParams& p) {
    for (std::size_t i = 0; i < x.rows(); ++i) {
      std::vector<svm_node> n;
      for (std::size_t j = 0; j < x.cols(); ++j) {
        if (x(i, j) != 0.0) n.push_back({static_cast<int>(j + 1), x(i, j)});
      }
      n.push_back({-1, 0.0});
      nodes.push_back(std::move(n));
    }
    for (auto& n : nodes) rows.push_back(n.data());
    labels.assign(y.begin(), y.end());
    for (const auto& [label, w] : p.class_weights) {
      weight_label.push_back(label);
      weight.push_back(w);
    }
    param.svm_type = C_SVC;
    param.kernel_type = RBF;
    param.degree = 3;
    param.gamma = p.gamma;
    param.cache_size = p.cache_mb;
    param.eps = p.eps;
    param.C = p.c;
    param.nr_weight = static_cast<int>(weight.size());
    param.weight_label = weight_label.empty() ? nullptr : weight_label.data();
    param.weight = weight.empty() ? nullptr : weight.data();
    param.nu = 0.5;
    param.p = 0.1;
    param.shrinking = p.shrinking ? 1 : 0;
    param.probability = p.probability ? 1 : 0;
    svm_set_print_string_function(&silent);
  }
  svm_problem problem() { return svm_problem{static_cast<int>(rows.size()), labels.data(), rows.data()}; }

  // prob_a, prob_b and rho of svm_train after srand(seed).
  std::vector<std::vector<double>> train(unsigned seed) {
    const svm_problem prob = problem();
    std::srand(seed);
    const std::unique_ptr<svm_model, LibsvmModelFree> m(svm_train(&prob, &param));
    const std::size_t pairs = static_cast<std::size_t>(m->nr_class * (m->nr_class - 1) / 2);
    return {std::vector<double>(m->probA, m->probA + pairs), std::vector<double>(m->probB, m->probB + pairs),
            std::vector<double>(m->rho, m->rho + pairs)};
  }
  // svm_cross_validation after srand(seed).
  std::vector<int> crossValidate(unsigned seed, int folds) {
    const svm_problem prob = problem();
    std::vector<double> target(rows.size());
    std::srand(seed);
    svm_cross_validation(&prob, &param, folds, target.data());
    std::vector<int> out;
    for (double t : target) out.push_back(static_cast<int>(std::lround(t)));
    return out;
  }
};

TEST(SvmModel, PlattFitEqualsLibsvmsOwnAfterSrandOfTheSeed) {
  struct Case {
    Dataset data;
    SvmParams params;
  };
  std::vector<Case> cases;
  cases.push_back({blobs({0, 1, 2}, 20, 3, 2.0, 1.0, 9), params(1.0, 0.5)});
  cases.push_back({blobs({3, 0, 2, 1}, 25, 4, 3.0, 1.0, 21), params(8.0, 0.25)});
  cases.push_back({blobs({-1, 1}, 30, 2, 1.0, 1.0, 22), params(2.0, 1.0)});  // libsvm puts +1 first
  cases.push_back({blobs({0, 1}, 3, 2, 1.0, 1.0, 23), params(1.0, 1.0)});    // folds with one class only
  Case weighted{blobs({0, 1, 2}, 30, 3, 1.5, 1.0, 24), params(4.0, 0.5)};
  weighted.params.class_weights = {{2, 3.0}, {0, 0.5}};
  cases.push_back(weighted);
  for (unsigned seed : {1u, 7u, 12345u, 0u, 4294967295u}) {
    for (auto& c : cases) {
      SvmParams p = c.params;
      p.seed = seed;
      const SvmModel m = SvmModel::train(c.data.x, c.data.y, p);
      LibsvmReference ref(c.data.x, c.data.y, p);
      const auto expected = ref.train(seed);
      EXPECT_EQ(m.data().prob_a, expected[0]) << "seed " << seed << ", " << c.data.x.rows() << " rows";
      EXPECT_EQ(m.data().prob_b, expected[1]) << "seed " << seed << ", " << c.data.x.rows() << " rows";
      EXPECT_EQ(m.data().rho, expected[2]) << "seed " << seed << ", " << c.data.x.rows() << " rows";
    }
  }
}

TEST(SvmModel, CrossValidateEqualsLibsvmsOwnAfterSrandOfTheSeed) {
  const Dataset d = blobs({2, 0, 1}, 15, 3, 2.0, 1.0, 25);
  for (bool probability : {true, false}) {
    for (int folds : {2, 5, 45}) {  // 45 = rows: libsvm's unstratified leave-one-out shuffle
      SvmParams p = params(2.0, 0.5);
      p.probability = probability;
      p.seed = 99;
      LibsvmReference ref(d.x, d.y, p);
      EXPECT_EQ(crossValidate(d.x, d.y, p, folds), ref.crossValidate(99, folds))
          << folds << " folds, probability " << probability;
    }
  }
}

TEST(SvmModel, TrainingLeavesTheProcessWideRandAlone) {
  std::srand(777);
  const int first = std::rand();
  const int second = std::rand();
  std::srand(777);
  EXPECT_EQ(std::rand(), first);
  const Dataset d = blobs({0, 1, 2}, 20, 3, 2.0, 1.0, 26);
  SvmParams p = params(1.0, 0.5);
  p.seed = 5;
  (void)SvmModel::train(d.x, d.y, p);
  (void)crossValidate(d.x, d.y, p, 3);
  EXPECT_EQ(std::rand(), second) << "train() or crossValidate() reseeded or drew from std::rand()";
}

TEST(SvmModel, ConcurrentTrainingsGiveTheSingleThreadedModel) {
  // Two trainings of the same data and seed at once: with a shared generator each would see
  // the other's draws and its Platt folds (so its sigmoids) would change.
  const Dataset d = blobs({0, 1, 2, 3}, 40, 4, 2.0, 1.0, 27);
  SvmParams p = params(2.0, 0.5);
  p.seed = 3;
  const SvmModelData expected = SvmModel::train(d.x, d.y, p).data();
  constexpr int kRepetitions = 40;
  std::vector<int> differing(2, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 2; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kRepetitions; ++i) differing[t] += SvmModel::train(d.x, d.y, p).data() == expected ? 0 : 1;
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(differing[0] + differing[1], 0) << differing[0] + differing[1] << " of " << 2 * kRepetitions
                                            << " concurrent trainings differ from the single-threaded one";
}

}  // namespace
}  // namespace cep
