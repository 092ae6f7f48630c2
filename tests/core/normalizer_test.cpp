#include "cep/core/normalizer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "support/alloc_counter.hpp"

namespace cep {
namespace {

FeatureMatrix matrix(const std::vector<std::vector<double>>& rows) {
  FeatureMatrix m;
  for (const auto& r : rows) m.appendRow(r);
  return m;
}

TEST(Normalizer, FitFindsColumnMinimaAndMaxima) {
  const Normalizer n = Normalizer::fit(matrix({{1.0, -2.0, 5.0}, {3.0, 4.0, 5.0}, {2.0, 0.0, 5.0}}));
  EXPECT_EQ(n.size(), 3u);
  EXPECT_EQ(n.min(), (std::vector<double>{1.0, -2.0, 5.0}));
  EXPECT_EQ(n.max(), (std::vector<double>{3.0, 4.0, 5.0}));
}

TEST(Normalizer, ApplyMapsTrainingRangeAffinelyToUnitInterval) {
  const Normalizer n({1.0, -2.0}, {3.0, 4.0});
  std::vector<double> x{2.5, 1.0};
  n.apply(x);
  EXPECT_DOUBLE_EQ(x[0], (2.5 - 1.0) / (3.0 - 1.0));  // 0.75
  EXPECT_DOUBLE_EQ(x[1], (1.0 + 2.0) / (4.0 + 2.0));  // 0.5
  std::vector<double> ends{1.0, 4.0};
  n.apply(ends);
  EXPECT_EQ(ends, (std::vector<double>{0.0, 1.0}));
}

TEST(Normalizer, WeightedStretchesTheLastFeaturesTrainingRangeToTheWeight) {
  const Normalizer n({1.0, -2.0, 0.0}, {3.0, 4.0, 0.0});
  const Normalizer w = n.weighted(1, 10.0);
  EXPECT_EQ(w.min(), n.min());
  std::vector<double> x{2.5, 1.0, 0.0};
  w.apply(x);
  EXPECT_DOUBLE_EQ(x[0], 0.75);                        // before `first`: unchanged
  EXPECT_NEAR(x[1], 10.0 * (1.0 + 2.0) / 6.0, 1e-12);  // 5 = ten times the plain 0.5
  EXPECT_EQ(x[2], 0.0);                                // a constant feature stays at 0
  std::vector<double> top{3.0, 4.0, 0.0};
  w.apply(top);
  EXPECT_NEAR(top[1], 10.0, 1e-12);
  EXPECT_EQ(n.weighted(3, 5.0), n);  // nothing from the end on
  EXPECT_EQ(n.weighted(0, 1.0), n);
  EXPECT_THROW(n.weighted(4, 2.0), InvalidArgument);
  EXPECT_THROW(n.weighted(1, 0.5), InvalidArgument);
  EXPECT_THROW(n.weighted(1, std::numeric_limits<double>::infinity()), InvalidArgument);
  EXPECT_THROW(n.weighted(1, std::numeric_limits<double>::quiet_NaN()), InvalidArgument);
}

TEST(Normalizer, ConstantFeatureMapsToZero) {
  const Normalizer n = Normalizer::fit(matrix({{7.0, 1.0}, {7.0, 2.0}}));
  std::vector<double> x{7.0, 1.5};
  n.apply(x);
  EXPECT_EQ(x[0], 0.0);
  EXPECT_DOUBLE_EQ(x[1], 0.5);
  std::vector<double> off{123.0, 1.5};  // a constant feature maps to 0 whatever its run-time value
  n.apply(off);
  EXPECT_EQ(off[0], 0.0);
}

TEST(Normalizer, ValuesOutsideTrainingRangeAreNotClipped) {
  const Normalizer n({0.0, 10.0}, {2.0, 20.0});
  std::vector<double> x{3.0, 5.0};
  n.apply(x);
  EXPECT_DOUBLE_EQ(x[0], 1.5);
  EXPECT_DOUBLE_EQ(x[1], -0.5);
}

TEST(Normalizer, ApplyToMatrixNormalisesEveryRowLikeTheVectorForm) {
  FeatureMatrix m = matrix({{0.0, 5.0}, {4.0, 7.0}, {1.0, 6.0}});
  const Normalizer n = Normalizer::fit(m);
  n.apply(m);
  EXPECT_EQ(m, matrix({{0.0, 0.0}, {1.0, 1.0}, {0.25, 0.5}}));
}

TEST(Normalizer, ApplyRejectsSizeMismatch) {
  const Normalizer n({0.0, 0.0}, {1.0, 1.0});
  std::vector<double> three{0.1, 0.2, 0.3};
  EXPECT_THROW(n.apply(three), InvalidArgument);
  FeatureMatrix m = matrix({{0.1, 0.2, 0.3}});
  EXPECT_THROW(n.apply(m), InvalidArgument);
  EXPECT_EQ(m, matrix({{0.1, 0.2, 0.3}}));  // untouched
}

TEST(Normalizer, ConstructorRejectsInconsistentBounds) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Normalizer({0.0, 1.0}, {1.0}), InvalidArgument);
  EXPECT_THROW(Normalizer({0.0, nan}, {1.0, 1.0}), InvalidArgument);
  EXPECT_THROW(Normalizer({0.0}, {std::numeric_limits<double>::infinity()}), InvalidArgument);
  try {
    Normalizer({0.0, 2.0}, {1.0, 1.0});
    FAIL() << "max < min accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("feature 1"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(Normalizer({1.0}, {1.0}));
}

TEST(Normalizer, FitRejectsEmptyOrNonFiniteMatrix) {
  EXPECT_THROW(Normalizer::fit(FeatureMatrix{}), InvalidArgument);
  EXPECT_THROW(Normalizer::fit(FeatureMatrix(0, 3)), InvalidArgument);
  FeatureMatrix m = matrix({{0.0, 1.0, 2.0}, {0.0, 1.0, 2.0}});
  m(1, 2) = std::numeric_limits<double>::quiet_NaN();
  try {
    Normalizer::fit(m);
    FAIL() << "NaN accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("row 1, column 2"), std::string::npos) << e.what();
  }
}

TEST(Normalizer, ApplyAllocatesNothing) {
  const Normalizer n({0.0, 1.0, 2.0}, {1.0, 3.0, 2.0});
  std::vector<double> x{0.5, 2.0, 9.0};
  const test::AllocationScope scope;
  n.apply(x);
  EXPECT_EQ(scope.count(), 0u);
}

TEST(Normalizer, EqualityComparesBounds) {
  EXPECT_EQ(Normalizer({0.0}, {1.0}), Normalizer({0.0}, {1.0}));
  EXPECT_NE(Normalizer({0.0}, {1.0}), Normalizer({0.0}, {2.0}));
}

}  // namespace
}  // namespace cep
