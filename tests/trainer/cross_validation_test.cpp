#include "cep/trainer/cross_validation.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <map>
#include <set>

#include "cep/core/error.hpp"
#include "cep/trainer/training_job.hpp"
#include "support/svm_data.hpp"

namespace cep::trainer {
namespace {

TEST(RandomFolds, StratifiedDeterministicAndSeeded) {
  std::vector<int> y;
  for (int i = 0; i < 103; ++i) y.push_back(i % 7 == 0 ? 3 : (i % 2));
  const auto a = randomFolds(y, 5, 42);
  EXPECT_EQ(a, randomFolds(y, 5, 42));
  EXPECT_NE(a, randomFolds(y, 5, 43));
  std::map<int, std::map<int, int>> per;  // class -> fold -> rows
  for (std::size_t i = 0; i < y.size(); ++i) {
    ASSERT_GE(a[i], 0);
    ASSERT_LT(a[i], 5);
    ++per[y[i]][a[i]];
  }
  for (const auto& [label, folds] : per) {
    int lo = 1 << 30, hi = 0;
    for (int f = 0; f < 5; ++f) {
      const int n = folds.count(f) ? folds.at(f) : 0;
      lo = std::min(lo, n);
      hi = std::max(hi, n);
    }
    EXPECT_LE(hi - lo, 1) << "class " << label;
  }
  EXPECT_THROW(randomFolds(y, 1, 1), InvalidArgument);
  EXPECT_THROW(randomFolds(std::vector<int>{0, 1}, 3, 1), InvalidArgument);
}

TEST(GroupedFolds, KeepsEveryGroupInOneFoldAndFillsEveryFold) {
  std::vector<int> y;
  std::vector<std::size_t> g;
  // 12 recordings of 3 classes with different sizes.
  for (std::size_t rec = 0; rec < 12; ++rec) {
    for (std::size_t k = 0; k < 10 + 7 * rec; ++k) {
      y.push_back(static_cast<int>(rec % 3));
      g.push_back(rec * 10);  // arbitrary group ids
    }
  }
  const auto fold = groupedFolds(y, g, 4, 7);
  EXPECT_EQ(fold, groupedFolds(y, g, 4, 7));
  std::map<std::size_t, std::set<int>> folds_of_group;
  std::map<int, std::set<int>> classes_of_fold;
  for (std::size_t i = 0; i < y.size(); ++i) {
    folds_of_group[g[i]].insert(fold[i]);
    classes_of_fold[fold[i]].insert(y[i]);
  }
  for (const auto& [group, folds] : folds_of_group) EXPECT_EQ(folds.size(), 1u) << "group " << group;
  ASSERT_EQ(classes_of_fold.size(), 4u);
  // 4 recordings per class over 4 folds: the dealing puts one of each class in every fold.
  for (const auto& [f, classes] : classes_of_fold) EXPECT_EQ(classes.size(), 3u) << "fold " << f;
  EXPECT_THROW(groupedFolds(y, g, 13, 1), InvalidArgument);
  EXPECT_THROW(groupedFolds(y, std::vector<std::size_t>(3, 0), 2, 1), InvalidArgument);
}

TEST(Confusion, CountsAccuracyAndMeanRecall) {
  const std::vector<int> truth{0, 0, 0, 0, 2, 2, 3, 3, 3, 3};
  const std::vector<int> pred{0, 0, 0, 2, 2, 0, 3, 3, 3, 1};
  const Confusion c = confusionOf(truth, pred);
  ASSERT_EQ(c.classes, (std::vector<int>{0, 1, 2, 3}));
  EXPECT_EQ(c.counts[0], (std::vector<std::size_t>{3, 0, 1, 0}));
  EXPECT_EQ(c.counts[1], (std::vector<std::size_t>{0, 0, 0, 0}));
  EXPECT_EQ(c.counts[2], (std::vector<std::size_t>{1, 0, 1, 0}));
  EXPECT_EQ(c.counts[3], (std::vector<std::size_t>{0, 1, 0, 3}));
  EXPECT_DOUBLE_EQ(c.accuracy(), 0.7);
  // Class 1 has no true rows and is left out of the mean: (3/4 + 1/2 + 3/4) / 3.
  EXPECT_DOUBLE_EQ(c.meanRecall(), (0.75 + 0.5 + 0.75) / 3.0);
  // Over a subset of classes: (3/4 + 3/4) / 2; classes without rows are skipped.
  const std::vector<int> scored{0, 1, 3};
  EXPECT_DOUBLE_EQ(c.meanRecall(scored), 0.75);
  EXPECT_EQ(classesWithAtLeast(truth, 3), (std::vector<int>{0, 3}));
  EXPECT_THROW(confusionOf(truth, std::vector<int>{0}), InvalidArgument);
}

TEST(BalancedClassWeights, InverseToClassFrequency) {
  const std::vector<int> y{1, 1, 1, 1, 1, 1, 2, 2, 3, 3, 3, 3};
  const auto w = balancedClassWeights(y);
  ASSERT_EQ(w.size(), 3u);
  EXPECT_EQ(w[0].first, 1);
  EXPECT_DOUBLE_EQ(w[0].second, 12.0 / (3 * 6));
  EXPECT_DOUBLE_EQ(w[1].second, 12.0 / (3 * 2));
  EXPECT_DOUBLE_EQ(w[2].second, 12.0 / (3 * 4));
}

TEST(GridSearch, MatchesAnIndependentPerFoldTraining) {
  const auto d = test::blobs({0, 1, 2}, 40, 5, 4.0, 1.2, 3);
  const auto fold = randomFolds(d.y, 4, 9);
  const std::vector<double> lc{-1.0, 3.0}, lg{-4.0, -1.0};
  SvmParams base;
  GridOptions two;
  two.threads = 2;
  const GridResult g = gridSearch(d.x, d.y, fold, lc, lg, base, two);
  ASSERT_EQ(g.cells.size(), 4u);
  // Recompute one cell by hand: train on the other folds, predict the held-out one.
  const GridCell& cell = g.cells[1 * 2 + 0];  // log2 C = 3, log2 gamma = -4
  EXPECT_EQ(cell.log2_c, 3.0);
  EXPECT_EQ(cell.log2_gamma, -4.0);
  for (int f = 0; f < 4; ++f) {
    FeatureMatrix x;
    std::vector<int> y;
    for (std::size_t i = 0; i < d.y.size(); ++i) {
      if (fold[i] == f) continue;
      x.appendRow(d.x.row(i));
      y.push_back(d.y[i]);
    }
    SvmParams p;
    p.c = 8.0;
    p.gamma = 1.0 / 16.0;
    p.probability = false;
    const SvmModel m = SvmModel::train(x, y, p);
    for (std::size_t i = 0; i < d.y.size(); ++i) {
      if (fold[i] == f) {
        EXPECT_EQ(cell.predicted[i], m.predict(d.x.row(i))) << "row " << i;
      }
    }
  }
  EXPECT_EQ(cell.confusion.counts, confusionOf(d.y, cell.predicted).counts);
  // The best cell has the highest mean recall.
  for (const auto& c : g.cells) EXPECT_LE(c.confusion.meanRecall(), g.bestCell().confusion.meanRecall());
}

TEST(GridSearch, SameResultOnOneOrManyThreadsAndProgressCountsEveryTraining) {
  const auto d = test::blobs({0, 1}, 30, 4, 2.0, 1.0, 5);
  const auto fold = randomFolds(d.y, 3, 1);
  const std::vector<double> lc{0.0, 2.0, 4.0}, lg{-3.0, -1.0};
  std::size_t last = 0, calls = 0;
  GridOptions one;
  one.threads = 1;
  GridOptions many;
  many.threads = 3;
  many.progress = [&](std::size_t done, std::size_t total) {
    EXPECT_EQ(total, 18u);
    EXPECT_GT(done, last);
    last = done;
    ++calls;
  };
  const GridResult a = gridSearch(d.x, d.y, fold, lc, lg, SvmParams{}, one);
  const GridResult b = gridSearch(d.x, d.y, fold, lc, lg, SvmParams{}, many);
  EXPECT_EQ(calls, 18u);
  EXPECT_EQ(last, 18u);
  ASSERT_EQ(a.cells.size(), b.cells.size());
  for (std::size_t i = 0; i < a.cells.size(); ++i) EXPECT_EQ(a.cells[i].predicted, b.cells[i].predicted);
  EXPECT_EQ(a.best, b.best);
}

TEST(GridSearch, StopsWhenCancelled) {
  const auto d = test::blobs({0, 1}, 30, 4, 2.0, 1.0, 5);
  const auto fold = randomFolds(d.y, 3, 1);
  const std::vector<double> lc{0.0, 1.0, 2.0, 3.0}, lg{-3.0, -1.0};
  std::atomic<int> trainings{0};
  GridOptions o;
  o.threads = 2;
  o.progress = [&](std::size_t, std::size_t) { ++trainings; };
  o.cancelled = [&] { return trainings.load() >= 3; };
  EXPECT_THROW(gridSearch(d.x, d.y, fold, lc, lg, SvmParams{}, o), JobCancelled);
  EXPECT_LT(trainings.load(), 24);
}

TEST(GridSearch, RejectsBadFoldsAndGrids) {
  const auto d = test::blobs({0, 1}, 10, 2, 2.0, 1.0, 5);
  const std::vector<double> one{0.0};
  const std::vector<double> none;
  const auto fold = randomFolds(d.y, 2, 1);
  EXPECT_THROW(gridSearch(d.x, d.y, fold, none, one, SvmParams{}), InvalidArgument);
  EXPECT_THROW(gridSearch(d.x, d.y, std::vector<int>(3, 0), one, one, SvmParams{}), InvalidArgument);
  EXPECT_THROW(gridSearch(d.x, d.y, std::vector<int>(d.y.size(), 0), one, one, SvmParams{}), InvalidArgument);
  // A fold whose training part holds one class only.
  std::vector<int> by_class(d.y.begin(), d.y.end());
  EXPECT_THROW(gridSearch(d.x, d.y, by_class, one, one, SvmParams{}), InvalidArgument);
  const std::vector<double> nan{std::nan("")};
  EXPECT_THROW(gridSearch(d.x, d.y, fold, nan, one, SvmParams{}), InvalidArgument);
}

}  // namespace
}  // namespace cep::trainer
