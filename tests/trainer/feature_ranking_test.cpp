#include "cep/trainer/feature_ranking.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <random>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/feature_matrix.hpp"

namespace cep::trainer {
namespace {

std::vector<std::string> namesFor(std::size_t cols) {
  std::vector<std::string> names;
  for (std::size_t j = 0; j < cols; ++j) names.push_back("f" + std::to_string(j));
  return names;
}

std::vector<std::size_t> order(const std::vector<FeatureRank>& ranking) {
  std::vector<std::size_t> out;
  for (const auto& r : ranking) out.push_back(r.feature);
  return out;
}

bool isPermutation(const std::vector<FeatureRank>& ranking, std::size_t cols) {
  std::vector<std::size_t> o = order(ranking);
  std::sort(o.begin(), o.end());
  for (std::size_t j = 0; j < o.size(); ++j) {
    if (o[j] != j) return false;
  }
  return o.size() == cols;
}

// f0: noise, f1: copy of f2, f2: mostly determines the class, f3: weakly informative and independent of f2.
struct Redundant {
  FeatureMatrix x{0, 0};
  std::vector<int> y;
};

Redundant makeRedundant(std::size_t rows, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  Redundant d;
  d.x = FeatureMatrix(rows, 4);
  for (std::size_t i = 0; i < rows; ++i) {
    const double noise = normal(rng), strong = normal(rng), weak = normal(rng);
    d.x(i, 0) = noise;
    d.x(i, 1) = strong;
    d.x(i, 2) = strong;
    d.x(i, 3) = weak;
    d.y.push_back(strong + 0.5 * weak > 0.0 ? 1 : 0);
  }
  return d;
}

// ---------------------------------------------------------------- MRMR

TEST(RankMrmr, PicksTheDeterminingFeatureFirstAndNotItsCopySecond) {
  const Redundant d = makeRedundant(4000, 7);
  const auto names = namesFor(4);
  const auto ranking = rankMrmr(d.x, d.y, names);
  ASSERT_TRUE(isPermutation(ranking, 4));
  const std::size_t first = ranking[0].feature;
  EXPECT_TRUE(first == 1 || first == 2) << first;
  EXPECT_EQ(ranking[1].feature, 3u) << "the copy of the first pick must not come second";
  EXPECT_EQ(ranking[2].feature, first == 1 ? 2u : 1u);
  EXPECT_EQ(ranking[3].feature, 0u) << "noise comes last";
  EXPECT_EQ(ranking[0].name, names[first]);
  // The first score is the relevance: the copies are equally relevant and clearly informative.
  EXPECT_GT(ranking[0].score, 0.2);
}

TEST(RankMrmr, IdenticalVariablesHaveMutualInformationLnBins) {
  // x0 = x1 = i (all distinct), y = 4 equal-frequency classes nested in the 8 x-bins:
  // relevance I(x; y) = H(y) = ln 4, redundancy I(x0; x1) = H(x) = ln 8.
  const std::size_t n = 64;
  FeatureMatrix x(n, 2);
  std::vector<int> y;
  for (std::size_t i = 0; i < n; ++i) {
    x(i, 0) = static_cast<double>(i);
    x(i, 1) = static_cast<double>(i);
    y.push_back(static_cast<int>(i * 4 / n));
  }
  MrmrOptions options;
  options.bins = 8;
  const auto ranking = rankMrmr(x, y, namesFor(2), options);
  ASSERT_EQ(ranking.size(), 2u);
  EXPECT_EQ(ranking[0].feature, 0u);  // tie goes to the lower column
  EXPECT_NEAR(ranking[0].score, std::log(4.0), 1e-12);
  EXPECT_NEAR(ranking[1].score, std::log(4.0) / std::log(8.0), 1e-12);
}

TEST(RankMrmr, IndependentVariableHasZeroRelevanceAndComesLast) {
  // Full factorial design: f1 takes 8 values uniformly within each class, so I(f1; y) = 0 exactly;
  // f0 is the class itself. A constant f2 has relevance 0 too.
  FeatureMatrix x(0, 0);
  std::vector<int> y;
  for (int c = 0; c < 2; ++c) {
    for (int v = 0; v < 8; ++v) {
      for (int rep = 0; rep < 3; ++rep) {
        x.appendRow(std::vector<double>{static_cast<double>(c), static_cast<double>(v), 5.0});
        y.push_back(c == 0 ? -1 : 3);  // arbitrary label values
      }
    }
  }
  MrmrOptions options;
  options.bins = 8;
  const auto ranking = rankMrmr(x, y, namesFor(3), options);
  ASSERT_EQ(order(ranking), (std::vector<std::size_t>{0, 1, 2}));
  EXPECT_NEAR(ranking[0].score, std::log(2.0), 1e-12);
  EXPECT_EQ(ranking[1].score, 0.0);
  EXPECT_EQ(ranking[2].score, 0.0);
}

TEST(RankMrmr, SubsamplingIsDeterministicAndStillFindsTheSignal) {
  const Redundant d = makeRedundant(3000, 11);
  MrmrOptions options;
  options.max_rows = 500;
  const auto a = rankMrmr(d.x, d.y, namesFor(4), options);
  const auto b = rankMrmr(d.x, d.y, namesFor(4), options);
  ASSERT_EQ(order(a), order(b));
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i].score, b[i].score);
  EXPECT_TRUE(a[0].feature == 1 || a[0].feature == 2);
  options.max_rows = 0;
  const auto all = rankMrmr(d.x, d.y, namesFor(4), options);
  options.max_rows = 3000;
  const auto same = rankMrmr(d.x, d.y, namesFor(4), options);
  EXPECT_EQ(order(all), order(same));
  EXPECT_EQ(all[0].score, same[0].score);
}

TEST(RankMrmr, RejectsBadInput) {
  const Redundant d = makeRedundant(50, 3);
  const auto names = namesFor(4);
  std::vector<int> short_y(d.y.begin(), d.y.end() - 1);
  EXPECT_THROW(rankMrmr(d.x, short_y, names), InvalidArgument);
  EXPECT_THROW(rankMrmr(d.x, d.y, namesFor(3)), InvalidArgument);
  std::vector<int> one_class(d.y.size(), 2);
  EXPECT_THROW(rankMrmr(d.x, one_class, names), InvalidArgument);
  MrmrOptions options;
  options.bins = 1;
  EXPECT_THROW(rankMrmr(d.x, d.y, names, options), InvalidArgument);
  EXPECT_THROW(rankMrmr(FeatureMatrix{}, std::vector<int>{}, std::vector<std::string>{}), InvalidArgument);
  FeatureMatrix nan_x = d.x;
  nan_x(3, 1) = std::nan("");
  EXPECT_THROW(rankMrmr(nan_x, d.y, names), InvalidArgument);
}

// ---------------------------------------------------------------- ReliefF

// Plain ReliefF over all rows as reference: full sort of every distance list, no shared buffers.
std::vector<double> referenceReliefF(const FeatureMatrix& x, const std::vector<int>& y, std::size_t k) {
  const std::size_t n = x.rows(), p = x.cols();
  std::vector<double> lo(p), hi(p);
  for (std::size_t j = 0; j < p; ++j) {
    lo[j] = hi[j] = x(0, j);
    for (std::size_t i = 0; i < n; ++i) {
      lo[j] = std::min(lo[j], x(i, j));
      hi[j] = std::max(hi[j], x(i, j));
    }
  }
  const auto diff = [&](std::size_t j, std::size_t a, std::size_t b) {
    return hi[j] > lo[j] ? std::abs(x(a, j) - x(b, j)) / (hi[j] - lo[j]) : 0.0;
  };
  std::vector<int> labels = y;
  std::sort(labels.begin(), labels.end());
  labels.erase(std::unique(labels.begin(), labels.end()), labels.end());
  const auto prior = [&](int c) {
    return static_cast<double>(std::count(y.begin(), y.end(), c)) / static_cast<double>(n);
  };
  std::vector<double> w(p, 0.0);
  for (std::size_t r = 0; r < n; ++r) {
    for (const int c : labels) {
      std::vector<std::pair<double, std::size_t>> near;
      for (std::size_t i = 0; i < n; ++i) {
        if (i == r || y[i] != c) continue;
        double d = 0.0;
        for (std::size_t j = 0; j < p; ++j) d += diff(j, r, i);
        near.emplace_back(d, i);
      }
      std::sort(near.begin(), near.end());
      const std::size_t used = std::min(k, near.size());
      for (std::size_t h = 0; h < used; ++h) {
        for (std::size_t j = 0; j < p; ++j) {
          const double dj = diff(j, r, near[h].second) / static_cast<double>(used * n);
          if (c == y[r]) {
            w[j] -= dj;
          } else {
            w[j] += prior(c) / (1.0 - prior(y[r])) * dj;
          }
        }
      }
    }
  }
  return w;
}

TEST(RankReliefF, HandComputedWeights) {
  // Five points, two features, k = 1, every point a reference (see the derivation below).
  // Scaled: A(0, 0) B(.25, .5) | C(.75, .25) D(1, 1) E(.5, .8); class 0 = {A, B}, 1 = {C, D, E}.
  // With two classes the miss factor P(c) / (1 - P(own)) is 1. Per reference (hit, miss):
  //   A: hit B (.25, .5), miss C (.75, .25)  -> f0 +.5,  f1 -.25
  //   B: hit A (.25, .5), miss E (.25, .3)   -> f0  0,   f1 -.2
  //   C: hit E (.25, .55), miss B (.5, .25)  -> f0 +.25, f1 -.3
  //   D: hit E (.5, .2),  miss B (.75, .5)   -> f0 +.25, f1 +.3
  //   E: hit D (.5, .2),  miss B (.25, .3)   -> f0 -.25, f1 +.1
  // W = sum / 5: f0 = .75 / 5 = .15, f1 = -.35 / 5 = -.07.
  FeatureMatrix x(0, 0);
  x.appendRow(std::vector<double>{0.0, 0.0});
  x.appendRow(std::vector<double>{1.0, 2.0});
  x.appendRow(std::vector<double>{3.0, 1.0});
  x.appendRow(std::vector<double>{4.0, 4.0});
  x.appendRow(std::vector<double>{2.0, 3.2});
  const std::vector<int> y{0, 0, 1, 1, 1};
  ReliefFOptions options;
  options.neighbours = 1;
  options.samples = 0;
  const auto ranking = rankReliefF(x, y, namesFor(2), options);
  ASSERT_EQ(ranking.size(), 2u);
  EXPECT_EQ(ranking[0].feature, 0u);
  EXPECT_EQ(ranking[0].name, "f0");
  EXPECT_NEAR(ranking[0].score, 0.15, 1e-12);
  EXPECT_EQ(ranking[1].feature, 1u);
  EXPECT_NEAR(ranking[1].score, -0.07, 1e-12);
}

TEST(RankReliefF, MatchesAPlainReferenceWithThreeClassesAndASmallClass) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  FeatureMatrix x(0, 0);
  std::vector<int> y;
  for (std::size_t i = 0; i < 60; ++i) {
    const int c = i < 2 ? 9 : static_cast<int>(i % 2);  // class 9 has 2 rows, fewer than k + 1
    x.appendRow(std::vector<double>{u(rng) + 2.0 * c, u(rng), std::round(u(rng)), 1.5});
    y.push_back(c);
  }
  ReliefFOptions options;
  options.neighbours = 3;
  options.samples = 60;  // >= rows: all of them
  const auto ranking = rankReliefF(x, y, namesFor(4), options);
  const auto expected = referenceReliefF(x, y, 3);
  ASSERT_TRUE(isPermutation(ranking, 4));
  for (const auto& r : ranking) {
    EXPECT_NEAR(r.score, expected[r.feature], 1e-12) << r.name;
    EXPECT_GE(r.score, -1.0);
    EXPECT_LE(r.score, 1.0);
  }
  for (std::size_t i = 1; i < ranking.size(); ++i) EXPECT_GE(ranking[i - 1].score, ranking[i].score);
  EXPECT_EQ(ranking[0].feature, 0u);
  // The constant column never differs: weight exactly 0.
  for (const auto& r : ranking) {
    if (r.feature == 3) {
      EXPECT_EQ(r.score, 0.0);
    }
  }
}

TEST(RankReliefF, RanksInformativeFeaturesAboveNoise) {
  std::mt19937_64 rng(21);
  std::normal_distribution<double> normal(0.0, 1.0);
  FeatureMatrix x(600, 6);
  std::vector<int> y;
  for (std::size_t i = 0; i < 600; ++i) {
    const int c = static_cast<int>(i % 3);
    for (std::size_t j = 0; j < 6; ++j) x(i, j) = normal(rng);
    x(i, 1) += 2.0 * c;         // strongly informative
    x(i, 4) += 1.0 * (c == 2);  // informative for one class
    y.push_back(c);
  }
  ReliefFOptions options;
  options.samples = 200;
  const auto ranking = rankReliefF(x, y, namesFor(6), options);
  ASSERT_TRUE(isPermutation(ranking, 6));
  EXPECT_EQ(ranking[0].feature, 1u);
  EXPECT_EQ(ranking[1].feature, 4u);
  for (std::size_t i = 2; i < 6; ++i) EXPECT_LT(ranking[i].score, ranking[1].score);
}

TEST(RankReliefF, DeterministicForASeed) {
  const Redundant d = makeRedundant(400, 13);
  ReliefFOptions options;
  options.samples = 50;
  options.seed = 42;
  const auto a = rankReliefF(d.x, d.y, namesFor(4), options);
  const auto b = rankReliefF(d.x, d.y, namesFor(4), options);
  ASSERT_EQ(order(a), order(b));
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i].score, b[i].score);
  options.seed = 43;
  const auto c = rankReliefF(d.x, d.y, namesFor(4), options);
  bool any_differs = false;
  for (std::size_t i = 0; i < c.size(); ++i) {
    for (const auto& r : a) {
      if (r.feature == c[i].feature && r.score != c[i].score) any_differs = true;
    }
  }
  EXPECT_TRUE(any_differs) << "another seed should draw other reference instances";
  // The copies f1 and f2 always get the same weight.
  double w1 = 0, w2 = 0;
  for (const auto& r : a) {
    if (r.feature == 1) w1 = r.score;
    if (r.feature == 2) w2 = r.score;
  }
  EXPECT_EQ(w1, w2);
}

TEST(RankReliefF, RejectsBadInput) {
  const Redundant d = makeRedundant(50, 3);
  const auto names = namesFor(4);
  std::vector<int> short_y(d.y.begin(), d.y.end() - 1);
  EXPECT_THROW(rankReliefF(d.x, short_y, names), InvalidArgument);
  EXPECT_THROW(rankReliefF(d.x, d.y, namesFor(5)), InvalidArgument);
  std::vector<int> one_class(d.y.size(), 0);
  EXPECT_THROW(rankReliefF(d.x, one_class, names), InvalidArgument);
  ReliefFOptions options;
  options.neighbours = 0;
  EXPECT_THROW(rankReliefF(d.x, d.y, names, options), InvalidArgument);
  EXPECT_THROW(rankReliefF(FeatureMatrix{}, std::vector<int>{}, std::vector<std::string>{}), InvalidArgument);
}

}  // namespace
}  // namespace cep::trainer
