#include "cep/trainer/cross_validation.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <numeric>
#include <random>

#include "cep/core/error.hpp"
#include "cep/trainer/training_job.hpp"
#include "parallel.hpp"

namespace cep::trainer {
namespace {

std::vector<int> sortedLabels(std::span<const int> y) {
  std::vector<int> labels(y.begin(), y.end());
  std::sort(labels.begin(), labels.end());
  labels.erase(std::unique(labels.begin(), labels.end()), labels.end());
  return labels;
}

}  // namespace

std::vector<int> randomFolds(std::span<const int> y, int folds, std::uint64_t seed) {
  if (folds < 2) throw InvalidArgument("randomFolds: folds must be at least 2, got " + std::to_string(folds));
  if (static_cast<std::size_t>(folds) > y.size()) {
    throw InvalidArgument("randomFolds: " + std::to_string(folds) + " folds for only " + std::to_string(y.size()) +
                          " rows");
  }
  std::mt19937_64 rng(seed);
  std::vector<int> fold(y.size(), 0);
  int next = 0;  // continue dealing across classes so small classes do not all start at fold 0
  for (int label : sortedLabels(y)) {
    std::vector<std::size_t> rows;
    for (std::size_t i = 0; i < y.size(); ++i) {
      if (y[i] == label) rows.push_back(i);
    }
    std::shuffle(rows.begin(), rows.end(), rng);
    for (std::size_t r : rows) {
      fold[r] = next;
      next = (next + 1) % folds;
    }
  }
  return fold;
}

std::vector<int> groupedFolds(std::span<const int> y, std::span<const std::size_t> group, int folds,
                              std::uint64_t seed) {
  if (y.size() != group.size()) {
    throw InvalidArgument("groupedFolds: " + std::to_string(y.size()) + " labels but " + std::to_string(group.size()) +
                          " groups");
  }
  if (folds < 2) throw InvalidArgument("groupedFolds: folds must be at least 2, got " + std::to_string(folds));
  // Rows per (group, class).
  std::map<std::size_t, std::map<int, std::size_t>> per_group;
  for (std::size_t i = 0; i < y.size(); ++i) ++per_group[group[i]][y[i]];
  if (per_group.size() < static_cast<std::size_t>(folds)) {
    throw InvalidArgument("groupedFolds: " + std::to_string(folds) + " folds need at least as many recordings, got " +
                          std::to_string(per_group.size()));
  }
  struct G {
    std::size_t id;
    int majority;
    std::size_t rows;
    std::size_t tiebreak;
  };
  std::vector<G> groups;
  for (const auto& [id, counts] : per_group) {
    int majority = counts.begin()->first;
    std::size_t best = 0, total = 0;
    for (const auto& [label, n] : counts) {
      total += n;
      if (n > best) best = n, majority = label;
    }
    groups.push_back({id, majority, total, 0});
  }
  std::mt19937_64 rng(seed);
  std::vector<std::size_t> order(groups.size());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  for (std::size_t i = 0; i < order.size(); ++i) groups[order[i]].tiebreak = i;
  std::sort(groups.begin(), groups.end(), [](const G& a, const G& b) {
    if (a.majority != b.majority) return a.majority < b.majority;
    if (a.rows != b.rows) return a.rows > b.rows;
    return a.tiebreak < b.tiebreak;
  });
  // Deal: fewest rows of the group's majority class first, then fewest rows overall, then
  // fewest groups (so every fold gets a group), then a rotating start.
  std::vector<std::map<int, std::size_t>> fold_class(folds);
  std::vector<std::size_t> fold_rows(folds, 0), fold_groups(folds, 0);
  std::map<std::size_t, int> fold_of_group;
  std::size_t empty_left = static_cast<std::size_t>(folds);
  std::size_t start = 0;
  for (std::size_t gi = 0; gi < groups.size(); ++gi) {
    const G& g = groups[gi];
    const std::size_t groups_left = groups.size() - gi;
    int chosen = -1;
    for (int k = 0; k < folds; ++k) {
      const int f = static_cast<int>((start + static_cast<std::size_t>(k)) % static_cast<std::size_t>(folds));
      if (groups_left <= empty_left && fold_groups[f] != 0) continue;  // keep the rest for empty folds
      if (chosen < 0) {
        chosen = f;
        continue;
      }
      const auto key = [&](int q) {
        return std::tuple(fold_class[q][g.majority], fold_rows[q], fold_groups[q]);
      };
      if (key(f) < key(chosen)) chosen = f;
    }
    if (fold_groups[chosen] == 0) --empty_left;
    fold_of_group[g.id] = chosen;
    for (const auto& [label, n] : per_group[g.id]) fold_class[chosen][label] += n;
    fold_rows[chosen] += g.rows;
    ++fold_groups[chosen];
    start = (start + 1) % static_cast<std::size_t>(folds);
  }
  std::vector<int> fold(y.size());
  for (std::size_t i = 0; i < y.size(); ++i) fold[i] = fold_of_group[group[i]];
  return fold;
}

double Confusion::accuracy() const noexcept {
  std::size_t ok = 0, total = 0;
  for (std::size_t i = 0; i < counts.size(); ++i) {
    for (std::size_t j = 0; j < counts[i].size(); ++j) {
      total += counts[i][j];
      if (i == j) ok += counts[i][j];
    }
  }
  return total == 0 ? 0.0 : static_cast<double>(ok) / static_cast<double>(total);
}

double Confusion::recall(std::size_t i) const noexcept {
  if (i >= counts.size()) return 0.0;
  const std::size_t row = std::accumulate(counts[i].begin(), counts[i].end(), std::size_t{0});
  return row == 0 ? 0.0 : static_cast<double>(counts[i][i]) / static_cast<double>(row);
}

double Confusion::meanRecall() const noexcept {
  double sum = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < counts.size(); ++i) {
    if (std::accumulate(counts[i].begin(), counts[i].end(), std::size_t{0}) == 0) continue;
    sum += recall(i);
    ++n;
  }
  return n == 0 ? 0.0 : sum / static_cast<double>(n);
}

double Confusion::meanRecall(std::span<const int> labels) const noexcept {
  double sum = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < counts.size(); ++i) {
    if (std::find(labels.begin(), labels.end(), classes[i]) == labels.end()) continue;
    if (std::accumulate(counts[i].begin(), counts[i].end(), std::size_t{0}) == 0) continue;
    sum += recall(i);
    ++n;
  }
  return n == 0 ? 0.0 : sum / static_cast<double>(n);
}

std::vector<int> classesWithAtLeast(std::span<const int> y, std::size_t min_rows) {
  std::map<int, std::size_t> counts;
  for (int v : y) ++counts[v];
  std::vector<int> out;
  for (const auto& [label, n] : counts) {
    if (n >= min_rows) out.push_back(label);
  }
  return out;
}

Confusion confusionOf(std::span<const int> truth, std::span<const int> predicted) {
  if (truth.size() != predicted.size()) {
    throw InvalidArgument("confusionOf: " + std::to_string(truth.size()) + " labels but " +
                          std::to_string(predicted.size()) + " predictions");
  }
  std::vector<int> all(truth.begin(), truth.end());
  all.insert(all.end(), predicted.begin(), predicted.end());
  Confusion c;
  c.classes = sortedLabels(all);
  c.counts.assign(c.classes.size(), std::vector<std::size_t>(c.classes.size(), 0));
  auto index = [&](int label) {
    return static_cast<std::size_t>(std::lower_bound(c.classes.begin(), c.classes.end(), label) - c.classes.begin());
  };
  for (std::size_t i = 0; i < truth.size(); ++i) ++c.counts[index(truth[i])][index(predicted[i])];
  return c;
}

std::vector<std::pair<int, double>> balancedClassWeights(std::span<const int> y) {
  std::map<int, std::size_t> counts;
  for (int v : y) ++counts[v];
  std::vector<std::pair<int, double>> w;
  for (const auto& [label, n] : counts) {
    w.emplace_back(label, static_cast<double>(y.size()) / (static_cast<double>(counts.size()) * static_cast<double>(n)));
  }
  return w;
}

GridResult gridSearch(const FeatureMatrix& x, std::span<const int> y, std::span<const int> fold,
                      std::span<const double> log2_c, std::span<const double> log2_gamma, const SvmParams& base,
                      const GridOptions& options) {
  if (x.rows() != y.size() || y.size() != fold.size()) {
    throw InvalidArgument("gridSearch: " + std::to_string(x.rows()) + " rows, " + std::to_string(y.size()) +
                          " labels, " + std::to_string(fold.size()) + " fold ids");
  }
  if (log2_c.empty() || log2_gamma.empty()) throw InvalidArgument("gridSearch: empty (log2 C, log2 gamma) grid");
  for (double v : log2_c) {
    if (!std::isfinite(v)) throw InvalidArgument("gridSearch: log2 C values must be finite");
  }
  for (double v : log2_gamma) {
    if (!std::isfinite(v)) throw InvalidArgument("gridSearch: log2 gamma values must be finite");
  }
  int folds = 0;
  for (int f : fold) {
    if (f < 0) throw InvalidArgument("gridSearch: negative fold id");
    folds = std::max(folds, f + 1);
  }
  if (folds < 2) throw InvalidArgument("gridSearch: need at least 2 folds");
  // Rows of each fold's training and test part.
  std::vector<std::vector<std::size_t>> test_rows(folds), train_rows(folds);
  for (std::size_t i = 0; i < fold.size(); ++i) {
    for (int f = 0; f < folds; ++f) (fold[i] == f ? test_rows[f] : train_rows[f]).push_back(i);
  }
  for (int f = 0; f < folds; ++f) {
    if (test_rows[f].empty()) throw InvalidArgument("gridSearch: fold " + std::to_string(f) + " is empty");
    std::vector<int> labels;
    for (std::size_t r : train_rows[f]) labels.push_back(y[r]);
    if (sortedLabels(labels).size() < 2) {
      throw InvalidArgument("gridSearch: the training part of fold " + std::to_string(f) + " has fewer than 2 classes");
    }
  }

  GridResult result;
  result.log2_c.assign(log2_c.begin(), log2_c.end());
  result.log2_gamma.assign(log2_gamma.begin(), log2_gamma.end());
  result.cells.resize(log2_c.size() * log2_gamma.size());
  for (std::size_t i = 0; i < log2_c.size(); ++i) {
    for (std::size_t j = 0; j < log2_gamma.size(); ++j) {
      GridCell& cell = result.cells[i * log2_gamma.size() + j];
      cell.log2_c = log2_c[i];
      cell.log2_gamma = log2_gamma[j];
      cell.predicted.assign(y.size(), 0);
    }
  }

  const std::size_t total = result.cells.size() * static_cast<std::size_t>(folds);
  // Cells with large C train slowest: start those first so the last tasks are short.
  std::vector<std::size_t> order(total);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return result.cells[a / folds].log2_c > result.cells[b / folds].log2_c;
  });
  std::size_t done = 0;
  std::mutex progress_mutex;
  // One libsvm training per (cell, fold); a throw (cancellation, a training error) stops new
  // trainings and is rethrown here.
  parallelFor(total, workerCount(options.threads, total), [&](std::size_t t) {
    if (options.cancelled && options.cancelled()) throw JobCancelled("cross-validation cancelled");
    const std::size_t task = order[t];
    GridCell& cell = result.cells[task / folds];
    const int f = static_cast<int>(task % static_cast<std::size_t>(folds));
    FeatureMatrix train_x(train_rows[f].size(), x.cols());
    std::vector<int> train_y(train_rows[f].size());
    for (std::size_t k = 0; k < train_rows[f].size(); ++k) {
      const auto src = x.row(train_rows[f][k]);
      std::copy(src.begin(), src.end(), train_x.row(k).begin());
      train_y[k] = y[train_rows[f][k]];
    }
    SvmParams p = base;
    p.c = std::exp2(cell.log2_c);
    p.gamma = std::exp2(cell.log2_gamma);
    p.probability = false;
    if (!base.class_weights.empty()) p.class_weights = balancedClassWeights(train_y);
    const SvmModel model = SvmModel::train(train_x, train_y, p);
    for (std::size_t r : test_rows[f]) cell.predicted[r] = model.predict(x.row(r));  // rows of one fold: no race
    std::lock_guard lock(progress_mutex);
    ++done;
    if (options.progress) options.progress(done, total);
  });

  for (auto& cell : result.cells) cell.confusion = confusionOf(y, cell.predicted);
  const std::vector<int> scored = options.selection_classes.empty() ? sortedLabels(y) : options.selection_classes;
  auto better = [&](const GridCell& a, const GridCell& b) {
    const double ra = a.confusion.meanRecall(scored), rb = b.confusion.meanRecall(scored);
    if (ra != rb) return ra > rb;
    const double aa = a.confusion.accuracy(), ab = b.confusion.accuracy();
    if (aa != ab) return aa > ab;
    if (a.log2_c != b.log2_c) return a.log2_c < b.log2_c;
    return a.log2_gamma < b.log2_gamma;
  };
  for (std::size_t i = 1; i < result.cells.size(); ++i) {
    if (better(result.cells[i], result.cells[result.best])) result.best = i;
  }
  return result;
}

}  // namespace cep::trainer
