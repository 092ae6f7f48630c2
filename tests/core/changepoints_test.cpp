#include "cep/core/changepoints.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <vector>

#include "cep/core/error.hpp"

namespace cep {
namespace {

constexpr double kEps = 1e-12;

// ---- Independent reference implementations (plain enumeration / unpruned DP) ----

// Segment costs summed directly (no prefix-sum cancellation), all O(n²) of them.
class RefCost {
 public:
  RefCost(const std::vector<double>& d, double eps) : n_(d.size()), table_((n_ + 1) * (n_ + 1), 0.0) {
    for (std::size_t a = 0; a < n_; ++a) {
      long double sum = 0.0L;
      for (std::size_t b = a + 1; b <= n_; ++b) {
        sum += static_cast<long double>(d[b - 1]) * d[b - 1];
        const long double len = static_cast<long double>(b - a);
        table_[a * (n_ + 1) + b] = static_cast<double>(len * std::log(std::max(static_cast<long double>(eps), sum / len)));
      }
    }
  }
  double operator()(std::size_t a, std::size_t b) const { return table_[a * (n_ + 1) + b]; }

 private:
  std::size_t n_;
  std::vector<double> table_;
};

struct BruteForce {
  double best = std::numeric_limits<double>::infinity();
  double second = std::numeric_limits<double>::infinity();  // best of the other segmentations
  std::vector<std::size_t> argbest;
};

// Every segmentation of [0, n) with exactly k changepoints and segments >= m.
BruteForce bruteForce(const std::vector<double>& d, std::size_t k, std::size_t m, double eps = kEps) {
  const RefCost cost(d, eps);
  const std::size_t n = d.size();
  BruteForce out;
  std::vector<std::size_t> cps;
  std::function<void(std::size_t, double)> rec = [&](std::size_t start, double acc) {
    if (cps.size() == k) {
      if (n - start < m) return;
      const double total = acc + cost(start, n);
      if (total < out.best) {
        out.second = out.best;
        out.best = total;
        out.argbest = cps;
      } else if (total < out.second) {
        out.second = total;
      }
      return;
    }
    const std::size_t left = k - cps.size();  // changepoints still to place after this one
    for (std::size_t c = start + m; c + left * m <= n; ++c) {
      cps.push_back(c);
      rec(c, acc + cost(start, c));
      cps.pop_back();
    }
  };
  rec(0, 0.0);
  return out;
}

// Optimal cost with exactly k changepoints, unpruned segment-neighbourhood DP.
double referenceDp(const std::vector<double>& d, std::size_t k, std::size_t m, double eps = kEps) {
  const RefCost cost(d, eps);
  const std::size_t n = d.size();
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> prev(n + 1, inf);
  for (std::size_t t = m; t <= n; ++t) prev[t] = cost(0, t);
  for (std::size_t j = 1; j <= k; ++j) {
    std::vector<double> cur(n + 1, inf);
    for (std::size_t t = (j + 1) * m; t <= n; ++t) {
      for (std::size_t s = j * m; s + m <= t; ++s) cur[t] = std::min(cur[t], prev[s] + cost(s, t));
    }
    prev.swap(cur);
  }
  return prev[n];
}

// Optimal penalised objective, unpruned optimal partitioning O(n²).
double referencePenalized(const std::vector<double>& d, double beta, std::size_t m, double eps = kEps) {
  const RefCost cost(d, eps);
  const std::size_t n = d.size();
  std::vector<double> f(n + 1, std::numeric_limits<double>::infinity());
  for (std::size_t t = m; t <= n; ++t) {
    f[t] = cost(0, t);
    for (std::size_t s = m; s + m <= t; ++s) f[t] = std::min(f[t], f[s] + beta + cost(s, t));
  }
  return f[n];
}

bool near(double a, double b) { return std::abs(a - b) <= 1e-9 * std::max(1.0, std::abs(b)); }

bool feasible(const std::vector<std::size_t>& cps, std::size_t n, std::size_t m) {
  std::size_t a = 0;
  for (std::size_t c : cps) {
    if (c < a + m) return false;
    a = c;
  }
  return n >= a + m;
}

// Random small test signals of several shapes.
std::vector<double> randomSignal(std::mt19937& rng, std::size_t n, int shape) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_int_distribution<std::size_t> pos(0, n - 1);
  std::vector<double> d(n);
  switch (shape) {
    case 0:  // white noise
      for (auto& v : d) v = g(rng);
      break;
    case 1: {  // variance steps
      const std::size_t a = pos(rng), b = pos(rng);
      for (std::size_t i = 0; i < n; ++i) d[i] = g(rng) * ((i >= std::min(a, b) && i < std::max(a, b)) ? 8.0 : 1.0);
      break;
    }
    case 2: {  // stretches of exact zeros inside noise
      const std::size_t a = pos(rng), b = pos(rng);
      for (std::size_t i = 0; i < n; ++i) d[i] = (i >= std::min(a, b) && i < std::max(a, b)) ? 0.0 : g(rng);
      break;
    }
    case 3: {  // values around sqrt(eps): the floor is active on some segments only
      std::uniform_real_distribution<double> u(0.0, 3e-6);
      for (auto& v : d) v = (g(rng) > 0.8) ? 0.0 : u(rng);
      break;
    }
    case 4:  // constant (every segmentation costs the same)
      std::fill(d.begin(), d.end(), 2.5);
      break;
    case 5: {  // small integers: many ties
      std::uniform_int_distribution<int> k(0, 2);
      for (auto& v : d) v = k(rng);
      break;
    }
    case 6: {  // a zero block next to a tiny-level block (where the floor breaks superadditivity)
      const std::size_t a = pos(rng);
      for (std::size_t i = 0; i < n; ++i) d[i] = i < a ? 0.0 : 2e-6 * g(rng);
      break;
    }
    default: {  // several zero runs between noise blocks of different levels
      std::uniform_real_distribution<double> u(0.0, 1.0);
      double level = 1.0;
      for (std::size_t i = 0; i < n; ++i) {
        if (u(rng) < 0.15) level = u(rng) < 0.5 ? 0.0 : std::exp(4.0 * u(rng) - 2.0);
        d[i] = level * g(rng);
      }
      break;
    }
  }
  return d;
}

// ---- segmentationCost ----

TEST(Changepoints, SegmentationCostMatchesHandComputation) {
  const std::vector<double> d = {1.0, 1.0, 2.0, 2.0, 2.0, 0.0};
  const std::vector<std::size_t> cps = {2};
  // [1, 1]: mean square 1 -> 2 ln 1 = 0;  [2, 2, 2, 0]: mean square 12 / 4 = 3 -> 4 ln 3.
  EXPECT_NEAR(segmentationCost(d, cps), 4.0 * std::log(3.0), 1e-14);
  // Whole series: 14 / 6.
  EXPECT_NEAR(segmentationCost(d, {}), 6.0 * std::log(14.0 / 6.0), 1e-13);
  // A zero segment sits on the floor: 2 ln(1e-12) + 1 ln 9.
  const std::vector<double> z = {0.0, 0.0, 3.0};
  const std::vector<std::size_t> zc = {2};
  EXPECT_NEAR(segmentationCost(z, zc), 2.0 * std::log(1e-12) + std::log(9.0), 1e-12);
  EXPECT_NEAR(segmentationCost(z, zc, 1e-3), 2.0 * std::log(1e-3) + std::log(9.0), 1e-12);
}

TEST(Changepoints, SegmentationCostRejectsBadChangepoints) {
  const std::vector<double> d(10, 1.0);
  EXPECT_THROW(segmentationCost(d, std::vector<std::size_t>{0}), InvalidArgument);
  EXPECT_THROW(segmentationCost(d, std::vector<std::size_t>{10}), InvalidArgument);
  EXPECT_THROW(segmentationCost(d, std::vector<std::size_t>{5, 5}), InvalidArgument);
  EXPECT_THROW(segmentationCost(d, std::vector<std::size_t>{6, 3}), InvalidArgument);
  EXPECT_THROW(segmentationCost(std::vector<double>{}, {}), InvalidArgument);
  EXPECT_THROW(segmentationCost(d, {}, 0.0), InvalidArgument);
}

// ---- fixed count ----

TEST(Changepoints, MatchesBruteForceOnSmallRandomSeries) {
  std::mt19937 rng(12345);
  std::size_t cases = 0, unique_cases = 0, off_hull_cases = 0;
  for (int shape = 0; shape <= 7; ++shape) {
    for (int rep = 0; rep < (shape == 7 ? 40 : 12); ++rep) {
      std::uniform_int_distribution<std::size_t> nd(8, 40);
      const std::size_t n = nd(rng);
      const std::size_t m = 1 + static_cast<std::size_t>(rep % 5);
      const auto d = randomSignal(rng, n, shape);
      // Q*(k) for the hull test: is k a vertex of the lower convex hull of k -> Q*(k)?
      std::vector<double> q;
      for (std::size_t k = 0; k <= 5 && (k + 1) * m <= n; ++k) q.push_back(bruteForce(d, k, m).best);
      for (std::size_t k = 1; k <= 4 && (k + 1) * m <= n; ++k) {
        SCOPED_TRACE(::testing::Message() << "shape " << shape << " n " << n << " m " << m << " K " << k);
        ChangepointOptions opt;
        opt.min_length = m;
        const auto r = findChangepoints(d, k, opt);
        const auto bf = bruteForce(d, k, m);
        ASSERT_EQ(r.changepoints.size(), k);
        ASSERT_TRUE(feasible(r.changepoints, n, m));
        EXPECT_TRUE(r.exact);
        EXPECT_TRUE(near(r.cost, bf.best)) << r.cost << " vs brute force " << bf.best;
        EXPECT_TRUE(near(r.cost, segmentationCost(d, r.changepoints)));
        EXPECT_DOUBLE_EQ(r.lower_bound, r.cost);
        if (bf.second > bf.best + 1e-6 * std::max(1.0, std::abs(bf.best))) {
          EXPECT_EQ(r.changepoints, bf.argbest);
          ++unique_cases;
        }
        if (k + 1 < q.size()) {
          const bool on_hull = q[k] < 0.5 * (q[k - 1] + q[k + 1]) - 1e-9 * std::max(1.0, std::abs(q[k]));
          off_hull_cases += on_hull ? 0 : 1;
        }
        ++cases;
      }
    }
  }
  // The suite must exercise both the Lagrangian certificate and the DP fallback.
  EXPECT_GT(cases, 200u);
  EXPECT_GT(unique_cases, 50u);
  EXPECT_GT(off_hull_cases, 10u);
}

TEST(Changepoints, MatchesReferenceDpOnMediumSeries) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  const std::size_t n = 300;
  std::vector<double> d(n);
  for (std::size_t i = 0; i < n; ++i) {
    const bool bump = (i >= 60 && i < 90) || (i >= 180 && i < 215);  // two equal contacts
    d[i] = g(rng) * (bump ? 6.0 : 1.0);
  }
  for (std::size_t k = 1; k <= 7; ++k) {
    SCOPED_TRACE(::testing::Message() << "K " << k);
    const auto r = findChangepoints(d, k);
    EXPECT_TRUE(r.exact);
    EXPECT_TRUE(near(r.cost, referenceDp(d, k, 10))) << r.cost << " vs " << referenceDp(d, k, 10);
    EXPECT_TRUE(feasible(r.changepoints, n, 10));
  }
  const auto four = findChangepoints(d, 4);
  const std::vector<std::size_t> truth = {60, 90, 180, 215};
  for (std::size_t i = 0; i < 4; ++i) EXPECT_NEAR(static_cast<double>(four.changepoints[i]), truth[i], 3.0);
}

TEST(Changepoints, RestrictedFallbackBracketsTheOptimum) {
  std::mt19937 rng(99);
  std::normal_distribution<double> g(0.0, 1.0);
  const std::size_t n = 400;
  std::vector<double> d(n);
  for (std::size_t i = 0; i < n; ++i) {
    const bool bump = (i >= 100 && i < 140) || (i >= 250 && i < 300);
    d[i] = g(rng) * (bump ? 5.0 : 1.0);
  }
  ChangepointOptions opt;
  opt.exact_max_samples = 0;  // force the restricted search whenever the hull search fails
  std::size_t inexact = 0;
  for (std::size_t k = 1; k <= 7; ++k) {
    SCOPED_TRACE(::testing::Message() << "K " << k);
    const auto r = findChangepoints(d, k, opt);
    const double optimum = referenceDp(d, k, opt.min_length);
    ASSERT_TRUE(feasible(r.changepoints, n, opt.min_length));
    EXPECT_LE(r.lower_bound, optimum + 1e-9 * std::abs(optimum));
    EXPECT_GE(r.cost, optimum - 1e-9 * std::abs(optimum));
    EXPECT_LE(r.lower_bound, r.cost);
    if (r.exact) {
      EXPECT_TRUE(near(r.cost, optimum));
    } else {
      ++inexact;
    }
  }
  EXPECT_GT(inexact, 0u);  // odd counts with two contacts are off the hull
}

TEST(Changepoints, RestrictedFallbackFindsTheOptimumOfTwoContactsIn2000Samples) {
  std::mt19937 rng(21);
  std::normal_distribution<double> g(0.0, 1.0);
  const std::size_t n = 2000;
  std::vector<double> d(n);
  for (std::size_t i = 0; i < n; ++i) {
    const bool bump = (i >= 500 && i < 600) || (i >= 1300 && i < 1420);
    d[i] = g(rng) * (bump ? 8.0 : 1.0);
  }
  ChangepointOptions restricted;
  restricted.exact_max_samples = 0;
  for (std::size_t k = 1; k <= 3; ++k) {
    SCOPED_TRACE(::testing::Message() << "K " << k);
    const double optimum = referenceDp(d, k, 10);
    const auto r = findChangepoints(d, k, restricted);
    const auto full = findChangepoints(d, k);  // exact DP fallback on this length
    EXPECT_TRUE(full.exact);
    EXPECT_TRUE(near(full.cost, optimum));
    EXPECT_LE(r.lower_bound, optimum + 1e-9 * std::abs(optimum));
    EXPECT_GE(r.cost, optimum - 1e-9 * std::abs(optimum));
    // The neighbourhood of the bracketing solutions holds the optimum here.
    EXPECT_TRUE(near(r.cost, optimum)) << r.cost << " vs " << optimum;
  }
}

TEST(Changepoints, FindsVarianceStepsIn30000Samples) {
  std::mt19937 rng(2024);
  std::normal_distribution<double> g(0.0, 1.0);
  const std::vector<std::size_t> truth = {5000, 6000, 12000, 14500, 21000, 21800};
  const std::vector<double> level = {1.0, 20.0, 1.0, 30.0, 1.0, 15.0, 1.0};
  std::vector<double> d(30000);
  std::size_t seg = 0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    while (seg < truth.size() && i >= truth[seg]) ++seg;
    d[i] = std::abs(g(rng)) * level[seg];
  }
  const auto r = findChangepoints(d, 6);
  ASSERT_EQ(r.changepoints.size(), 6u);
  EXPECT_TRUE(r.exact);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    EXPECT_NEAR(static_cast<double>(r.changepoints[i]), static_cast<double>(truth[i]), 3.0) << "changepoint " << i;
  }
  EXPECT_LT(r.cost, segmentationCost(d, truth) + 1e-9 * std::abs(r.cost));  // at least as good as the truth
  EXPECT_EQ(findChangepoints(d, 6).changepoints, r.changepoints);        // deterministic
}

TEST(Changepoints, OffHullCountOnLongSeriesIsBoundedAndNotClaimedExact) {
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> d(30000);
  for (std::size_t i = 0; i < d.size(); ++i) {
    const bool bump = (i >= 8000 && i < 9000) || (i >= 20000 && i < 21000);  // two equal contacts
    d[i] = g(rng) * (bump ? 10.0 : 1.0);
  }
  const auto zero = findChangepoints(d, 0);
  const auto four = findChangepoints(d, 4);
  EXPECT_TRUE(four.exact);
  const std::vector<std::size_t> truth = {8000, 9000, 20000, 21000};
  ASSERT_EQ(four.changepoints.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_NEAR(static_cast<double>(four.changepoints[i]), truth[i], 5.0);
  // With two equal contacts, 1..3 changepoints lie above the chord from k = 0 to k = 4, so no
  // penalty yields them: the answer comes from the restricted search and carries a bound.
  double previous = zero.cost;
  for (std::size_t k = 1; k <= 3; ++k) {
    SCOPED_TRACE(::testing::Message() << "K " << k);
    const auto r = findChangepoints(d, k);
    ASSERT_EQ(r.changepoints.size(), k);
    ASSERT_TRUE(feasible(r.changepoints, d.size(), 10));
    EXPECT_LE(r.lower_bound, r.cost);
    EXPECT_LT(r.cost, previous);  // more changepoints help on this signal
    EXPECT_GT(r.cost, four.cost);
    // The dual bound is at least the hull chord between k = 0 and k = 4.
    const double chord = zero.cost + (four.cost - zero.cost) * static_cast<double>(k) / 4.0;
    EXPECT_GE(r.lower_bound, chord - 1e-9 * std::abs(chord));
    if (!r.exact) {
      EXPECT_LT(r.lower_bound, r.cost);
    }
    previous = r.cost;
  }
}

TEST(Changepoints, ZeroCountReturnsTheSingleSegment) {
  const std::vector<double> d = {1.0, 2.0, 3.0, 4.0, 5.0};
  ChangepointOptions opt;
  opt.min_length = 5;
  const auto r = findChangepoints(d, 0, opt);
  EXPECT_TRUE(r.changepoints.empty());
  EXPECT_TRUE(r.exact);
  EXPECT_NEAR(r.cost, 5.0 * std::log(55.0 / 5.0), 1e-12);
}

TEST(Changepoints, SegmentsOfExactlyMinLengthAreTheOnlyAnswer) {
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> d(40);
  for (auto& v : d) v = g(rng);
  const auto r = findChangepoints(d, 3);  // 4 segments of 10 samples
  EXPECT_EQ(r.changepoints, (std::vector<std::size_t>{10, 20, 30}));
}

TEST(Changepoints, AllZeroSeriesCostsNTimesLnEpsilon) {
  const std::vector<double> d(1000, 0.0);
  const auto r = findChangepoints(d, 4);
  ASSERT_EQ(r.changepoints.size(), 4u);
  EXPECT_TRUE(feasible(r.changepoints, d.size(), 10));
  EXPECT_TRUE(r.exact);
  EXPECT_NEAR(r.cost, 1000.0 * std::log(kEps), 1e-9);
  const auto p = findChangepointsPenalized(d, 1.0);
  EXPECT_TRUE(p.changepoints.empty());
}

TEST(Changepoints, RejectsInvalidInput) {
  std::vector<double> d(30, 1.0);
  EXPECT_THROW(findChangepoints(d, 3), InvalidArgument);  // 4 · 10 > 30
  EXPECT_NO_THROW(findChangepoints(d, 2));
  ChangepointOptions zero;
  zero.min_length = 0;
  EXPECT_THROW(findChangepoints(d, 1, zero), InvalidArgument);
  ChangepointOptions bad_eps;
  bad_eps.epsilon = -1.0;
  EXPECT_THROW(findChangepoints(d, 1, bad_eps), InvalidArgument);
  EXPECT_THROW(findChangepoints(std::vector<double>{}, 0), InvalidArgument);
  d[17] = std::numeric_limits<double>::quiet_NaN();
  try {
    findChangepoints(d, 1);
    FAIL() << "NaN accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("d[17]"), std::string::npos) << e.what();
  }
  d[17] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(findChangepoints(d, 1), InvalidArgument);
  EXPECT_THROW(findChangepointsPenalized(d, 1.0), InvalidArgument);
  d[17] = 1.0;
  EXPECT_THROW(findChangepointsPenalized(d, -1.0), InvalidArgument);
  EXPECT_THROW(findChangepointsPenalized(d, std::numeric_limits<double>::infinity()), InvalidArgument);
  EXPECT_THROW(findChangepointsPenalized(std::vector<double>(5, 1.0), 1.0), InvalidArgument);  // < min_length
}

// ---- penalised ----

TEST(Changepoints, PenalizedMatchesBruteForceOverAllSegmentations) {
  std::mt19937 rng(77);
  for (int shape = 0; shape <= 7; ++shape) {
    for (int rep = 0; rep < (shape == 7 ? 30 : 6); ++rep) {
      std::uniform_int_distribution<std::size_t> nd(6, 16);
      const std::size_t n = nd(rng);
      const std::size_t m = 1 + static_cast<std::size_t>(rep % 4);
      const auto d = randomSignal(rng, n, shape);
      for (double beta : {0.0, 0.3, 2.0, 8.0, 40.0}) {
        SCOPED_TRACE(::testing::Message() << "shape " << shape << " n " << n << " m " << m << " beta " << beta);
        double best = std::numeric_limits<double>::infinity();
        for (std::size_t k = 0; (k + 1) * m <= n; ++k) best = std::min(best, bruteForce(d, k, m).best + beta * k);
        ChangepointOptions opt;
        opt.min_length = m;
        const auto r = findChangepointsPenalized(d, beta, opt);
        ASSERT_TRUE(feasible(r.changepoints, n, m));
        EXPECT_TRUE(r.exact);
        EXPECT_TRUE(near(r.cost + beta * static_cast<double>(r.changepoints.size()), best))
            << r.cost + beta * static_cast<double>(r.changepoints.size()) << " vs " << best;
      }
    }
  }
}

TEST(Changepoints, PenalizedMatchesUnprunedOptimalPartitioning) {
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int shape : {0, 1, 2, 3, 6, 7, 7, 7}) {
    std::vector<double> d = randomSignal(rng, 500, shape);
    if (shape == 0) {
      for (std::size_t i = 200; i < 260; ++i) d[i] *= 7.0;
    }
    for (std::size_t m : {1u, 4u, 10u}) {
      for (double beta : {0.5, 5.0, 20.0, 200.0}) {
        SCOPED_TRACE(::testing::Message() << "shape " << shape << " m " << m << " beta " << beta);
        ChangepointOptions opt;
        opt.min_length = m;
        const auto r = findChangepointsPenalized(d, beta, opt);
        ASSERT_TRUE(feasible(r.changepoints, d.size(), m));
        const double ref = referencePenalized(d, beta, m);
        EXPECT_TRUE(near(r.cost + beta * static_cast<double>(r.changepoints.size()), ref));
      }
    }
  }
}

TEST(Changepoints, LargerPenaltyNeverAddsChangepoints) {
  std::mt19937 rng(13);
  const auto d = randomSignal(rng, 2000, 1);
  std::size_t previous = std::numeric_limits<std::size_t>::max();
  for (double beta : {0.1, 1.0, 5.0, 20.0, 100.0, 1000.0}) {
    const auto r = findChangepointsPenalized(d, beta);
    EXPECT_LE(r.changepoints.size(), previous) << "beta " << beta;
    previous = r.changepoints.size();
  }
}

}  // namespace
}  // namespace cep
