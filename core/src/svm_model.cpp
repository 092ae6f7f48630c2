#include "cep/core/svm_model.hpp"

#include <svm.h>

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <cstdint>
#include <string>
#include <unordered_set>

#include "cep/core/error.hpp"

namespace cep {
namespace {

void silentPrint(const char* /*message*/) {}

// libsvm prints its solver progress to stdout unless a print function is installed; the hook is
// process-global, so it is installed once.
void silenceLibsvm() {
  static const bool installed = (svm_set_print_string_function(&silentPrint), true);
  (void)installed;
}

std::size_t pairCount(int k) { return static_cast<std::size_t>(k) * static_cast<std::size_t>(k - 1) / 2; }

// Appends the non-zero entries of x as libsvm nodes (1-based indices) and the -1 terminator.
// libsvm's RBF kernel adds v^2 for an index present on one side only, which is exactly (v - 0)^2,
// so the sparse form evaluates bit-for-bit like the dense one.
void appendNodes(std::span<const double> x, std::vector<svm_node>& nodes) {
  for (std::size_t j = 0; j < x.size(); ++j) {
    if (x[j] != 0.0) nodes.push_back(svm_node{static_cast<int>(j + 1), x[j]});
  }
  nodes.push_back(svm_node{-1, 0.0});
}

void checkInput(std::span<const double> x, std::size_t features, const char* where) {
  if (x.size() != features) {
    throw InvalidArgument(std::string(where) + ": input has " + std::to_string(x.size()) + " features, model expects " +
                          std::to_string(features));
  }
  for (std::size_t j = 0; j < x.size(); ++j) {
    if (!std::isfinite(x[j])) {
      throw InvalidArgument(std::string(where) + ": feature " + std::to_string(j) + " is NaN or infinite");
    }
  }
}

void checkTrainingSet(const FeatureMatrix& x, std::span<const int> y, const std::string& where) {
  if (x.rows() == 0 || x.cols() == 0) {
    throw InvalidArgument(where + ": empty training matrix (" + std::to_string(x.rows()) + " x " +
                          std::to_string(x.cols()) + ")");
  }
  if (y.size() != x.rows()) {
    throw InvalidArgument(where + ": " + std::to_string(x.rows()) + " rows but " + std::to_string(y.size()) +
                          " labels");
  }
  if (x.rows() > static_cast<std::size_t>(INT_MAX) || x.cols() >= static_cast<std::size_t>(INT_MAX)) {
    throw InvalidArgument(where + ": training matrix too large for libsvm");
  }
  for (std::size_t i = 0; i < x.rows(); ++i) {
    const auto r = x.row(i);
    for (std::size_t j = 0; j < r.size(); ++j) {
      if (!std::isfinite(r[j])) {
        throw InvalidArgument(where + ": non-finite value at row " + std::to_string(i) + ", column " +
                              std::to_string(j));
      }
    }
  }
  bool two_classes = false;
  for (int label : y) {
    if (label != y[0]) {
      two_classes = true;
      break;
    }
  }
  if (!two_classes) {
    throw InvalidArgument(where + ": training labels hold a single class (" + std::to_string(y[0]) +
                          "); at least 2 are needed");
  }
}

// A libsvm problem over a dense matrix; svm_problem points into the vectors, so it is rebuilt by view().
struct Problem {
  std::vector<svm_node> nodes;
  std::vector<std::size_t> offsets;
  std::vector<svm_node*> rows;
  std::vector<double> y;

  Problem(const FeatureMatrix& x, std::span<const int> labels) {
    offsets.reserve(x.rows());
    for (std::size_t i = 0; i < x.rows(); ++i) {
      offsets.push_back(nodes.size());
      appendNodes(x.row(i), nodes);
    }
    rows.reserve(x.rows());
    for (std::size_t off : offsets) rows.push_back(nodes.data() + off);
    y.assign(labels.begin(), labels.end());
  }
  svm_problem view() { return svm_problem{static_cast<int>(rows.size()), y.data(), rows.data()}; }
};

// svm_parameter with its owned weight arrays.
struct Parameter {
  std::vector<int> weight_label;
  std::vector<double> weight;
  svm_parameter param{};

  Parameter(const SvmParams& p, std::span<const int> y, const std::string& where) {
    const auto finite = [&](double v, const char* name) {
      if (!std::isfinite(v)) throw InvalidArgument(where + ": parameter " + name + " is NaN or infinite");
    };
    finite(p.c, "c");
    finite(p.gamma, "gamma");
    finite(p.eps, "eps");
    finite(p.cache_mb, "cache_mb");
    // libsvm accepts gamma = 0 (a constant kernel); that is never a useful RBF model.
    if (p.gamma == 0.0) throw InvalidArgument(where + ": parameter gamma must be > 0");
    const std::unordered_set<int> present(y.begin(), y.end());
    std::unordered_set<int> seen;
    for (const auto& [label, w] : p.class_weights) {
      if (!std::isfinite(w) || w <= 0.0) {
        throw InvalidArgument(where + ": class weight of label " + std::to_string(label) + " must be finite and > 0");
      }
      if (!seen.insert(label).second) {
        throw InvalidArgument(where + ": class weight of label " + std::to_string(label) + " given twice");
      }
      // libsvm would warn on stderr about an absent label and ignore it; ignore it quietly.
      if (present.count(label) != 0) {
        weight_label.push_back(label);
        weight.push_back(w);
      }
    }
    param.svm_type = C_SVC;
    param.kernel_type = RBF;
    param.degree = 3;
    param.gamma = p.gamma;
    param.coef0 = 0.0;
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
  }
};

void checkParameter(Problem& problem, const Parameter& parameter, const std::string& where) {
  const svm_problem prob = problem.view();
  if (const char* message = svm_check_parameter(&prob, &parameter.param)) {
    throw InvalidArgument(where + ": libsvm rejects the parameters: " + message);
  }
}

/// A checked training set and parameters in libsvm's form, ready for training or
/// cross-validation (libsvm's output silenced). Not copyable: libsvm's structures point into it.
struct LibsvmJob {
  bool checked;
  Parameter parameter;
  Problem problem;

  LibsvmJob(const FeatureMatrix& x, std::span<const int> y, const SvmParams& params, const std::string& where)
      : checked((checkTrainingSet(x, y, where), true)), parameter(params, y, where), problem(x, y) {
    checkParameter(problem, parameter, where);
    silenceLibsvm();
  }
  LibsvmJob(const LibsvmJob&) = delete;
  LibsvmJob& operator=(const LibsvmJob&) = delete;
};

// --- The folds libsvm draws, without the process-wide rand() ------------------------------------
//
// libsvm 3.24 draws from the C library's rand() in two places only: the shuffle of the 5-fold
// cross-validation inside its Platt fit (svm_binary_svc_probability, reached from svm_train with
// probability = 1) and the shuffle of svm_cross_validation. rand() is one generator for the
// whole process, so a training that called srand(seed) and then libsvm would see every draw of
// a concurrent training (and reseed the caller's generator). Here libsvm trains without
// probabilities and the two shuffles, the Platt fit and the fold bookkeeping around them are
// done in this file, operation for operation as in libsvm 3.24's svm.cpp (C.-C. Chang and C.-J. Lin,
// BSD-3-Clause; Platt scaling after Lin, Lin and Weng 2007), with a generator of
// their own: LibcRandom replays glibc's rand() after srand(seed), so every model equals the one
// libsvm trains after srand(seed) (tests/core/svm_model_test.cpp checks that against libsvm).

static_assert(LIBSVM_VERSION == 324,
              "svm_model.cpp replays libsvm 3.24's fold shuffles and Platt fit: check them against the new "
              "version's svm.cpp (tests/core/svm_model_test.cpp compares with libsvm) before changing this");

/// glibc's random() (rand() is random()): the additive feedback generator r[i] = r[i-3] +
/// r[i-31] (mod 2^32), output r[i] >> 1, its 31 words seeded by 16807 x mod (2^31 - 1) from the
/// seed (0 counts as 1) and the first 310 outputs discarded, as glibc's srandom_r and random_r do.
class LibcRandom {
 public:
  explicit LibcRandom(unsigned seed) {
    if (seed == 0) seed = 1;
    auto word = static_cast<std::int32_t>(seed);
    state_[0] = static_cast<std::uint32_t>(word);
    for (std::size_t i = 1; i < kDegree; ++i) {
      const long hi = word / 127773;
      const long lo = word % 127773;
      word = static_cast<std::int32_t>(16807 * lo - 2836 * hi);
      if (word < 0) word += 2147483647;
      state_[i] = static_cast<std::uint32_t>(word);
    }
    for (int i = 0; i < 10 * static_cast<int>(kDegree); ++i) (void)next();
  }
  /// The next value in [0, 2^31 - 1], as rand() would return it.
  int next() {
    state_[front_] += state_[rear_];
    const auto out = static_cast<int>(state_[front_] >> 1);
    front_ = front_ + 1 == kDegree ? 0 : front_ + 1;
    rear_ = rear_ + 1 == kDegree ? 0 : rear_ + 1;
    return out;
  }

 private:
  static constexpr std::size_t kDegree = 31;
  std::array<std::uint32_t, kDegree> state_{};
  std::size_t front_ = 3;  // glibc's fptr starts rand_sep = 3 words after rptr
  std::size_t rear_ = 0;
};

// Indices below are ints, as libsvm's: problems are checked to hold at most INT_MAX rows.

/// libsvm's in-place shuffle: for i, swap v[i] with v[i + rand() % (n - i)].
void shuffle(std::span<int> v, LibcRandom& random) {
  const int n = static_cast<int>(v.size());
  for (int i = 0; i < n; ++i) std::swap(v[i], v[i + random.next() % (n - i)]);
}

/// libsvm's svm_group_classes: labels by first occurrence (a {-1, +1} problem puts +1 first),
/// and the row indices grouped by class, each class in row order.
struct ClassGroups {
  std::vector<int> label;
  std::vector<int> start;
  std::vector<int> count;
  std::vector<int> perm;
};

ClassGroups groupClasses(const svm_problem& prob) {
  ClassGroups g;
  std::vector<int> class_of(prob.l);
  for (int i = 0; i < prob.l; ++i) {
    const auto label = static_cast<int>(prob.y[i]);
    const auto it = std::find(g.label.begin(), g.label.end(), label);
    class_of[i] = static_cast<int>(it - g.label.begin());
    if (it == g.label.end()) {
      g.label.push_back(label);
      g.count.push_back(1);
    } else {
      ++g.count[class_of[i]];
    }
  }
  if (g.label.size() == 2 && g.label[0] == -1 && g.label[1] == 1) {
    std::swap(g.label[0], g.label[1]);
    std::swap(g.count[0], g.count[1]);
    for (int& c : class_of) c = 1 - c;
  }
  g.start.assign(g.label.size(), 0);
  for (std::size_t c = 1; c < g.label.size(); ++c) g.start[c] = g.start[c - 1] + g.count[c - 1];
  std::vector<int> next = g.start;
  g.perm.resize(prob.l);
  for (int i = 0; i < prob.l; ++i) g.perm[next[class_of[i]]++] = i;
  return g;
}

// libsvm's floating-point operations are compiled without fused multiply-adds (Debian builds
// it for the x86-64 baseline); contracting a * b + c here would change the sigmoids' last bits.
// GCC 12's SLP vectoriser still fuses a * b - c * d pairs into vfmaddsub under fp-contract=off,
// so it is off here too (this code is not on a hot path).
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#else
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off", "no-tree-slp-vectorize")
#endif

/// Platt's sigmoid fit of decision values to labels (Lin, Lin and Weng's Newton method with
/// backtracking), libsvm's sigmoid_train: P(+1 | f) = 1 / (1 + exp(a f + b)).
std::pair<double, double> sigmoidTrain(std::span<const double> dec, std::span<const double> labels) {
  double prior1 = 0.0, prior0 = 0.0;
  for (double y : labels) (y > 0 ? prior1 : prior0) += 1;
  constexpr int kMaxIterations = 100;
  constexpr double kMinStep = 1e-10;
  constexpr double kSigma = 1e-12;  // keeps the Hessian strictly positive definite
  constexpr double kEps = 1e-5;
  const double hi_target = (prior1 + 1.0) / (prior1 + 2.0);
  const double lo_target = 1 / (prior0 + 2.0);
  std::vector<double> t(dec.size());
  const auto objective = [&](double a, double b) {
    double f = 0.0;
    for (std::size_t i = 0; i < dec.size(); ++i) {
      const double fapb = dec[i] * a + b;
      if (fapb >= 0)
        f += t[i] * fapb + std::log(1 + std::exp(-fapb));
      else
        f += (t[i] - 1) * fapb + std::log(1 + std::exp(fapb));
    }
    return f;
  };
  double a = 0.0;
  double b = std::log((prior0 + 1.0) / (prior1 + 1.0));
  for (std::size_t i = 0; i < dec.size(); ++i) t[i] = labels[i] > 0 ? hi_target : lo_target;
  double fval = objective(a, b);
  for (int iter = 0; iter < kMaxIterations; ++iter) {
    double h11 = kSigma, h22 = kSigma, h21 = 0.0, g1 = 0.0, g2 = 0.0;
    for (std::size_t i = 0; i < dec.size(); ++i) {
      const double fapb = dec[i] * a + b;
      double p, q;
      if (fapb >= 0) {
        p = std::exp(-fapb) / (1.0 + std::exp(-fapb));
        q = 1.0 / (1.0 + std::exp(-fapb));
      } else {
        p = 1.0 / (1.0 + std::exp(fapb));
        q = std::exp(fapb) / (1.0 + std::exp(fapb));
      }
      const double d2 = p * q;
      h11 += dec[i] * dec[i] * d2;
      h22 += d2;
      h21 += dec[i] * d2;
      const double d1 = t[i] - p;
      g1 += dec[i] * d1;
      g2 += d1;
    }
    if (std::fabs(g1) < kEps && std::fabs(g2) < kEps) break;
    // Newton direction -inv(H') g, then backtracking until the objective decreases enough.
    const double det = h11 * h22 - h21 * h21;
    const double da = -(h22 * g1 - h21 * g2) / det;
    const double db = -(-h21 * g1 + h11 * g2) / det;
    const double gd = g1 * da + g2 * db;
    double step = 1;
    while (step >= kMinStep) {
      const double new_a = a + step * da;
      const double new_b = b + step * db;
      const double new_f = objective(new_a, new_b);
      if (new_f < fval + 0.0001 * step * gd) {
        a = new_a;
        b = new_b;
        fval = new_f;
        break;
      }
      step = step / 2.0;
    }
    if (step < kMinStep) break;  // the line search failed; libsvm keeps the last point too
  }
  return {a, b};
}

#if defined(__clang__)
#pragma STDC FP_CONTRACT DEFAULT
#else
#pragma GCC pop_options
#endif

struct ModelDeleter {
  void operator()(svm_model* m) const noexcept {
    // probA/probB point into a TrainedModel's vectors, which libsvm must not free.
    m->probA = nullptr;
    m->probB = nullptr;
    svm_free_and_destroy_model(&m);
  }
};

/// libsvm's svm_binary_svc_probability: decision values of a two-class problem (+1 rows first)
/// from a shuffled 5-fold cross-validation with C weighted (cp, cn), fitted by a sigmoid.
std::pair<double, double> binarySvcProbability(const svm_problem& prob, const svm_parameter& param, double cp,
                                               double cn, LibcRandom& random) {
  constexpr int kFolds = 5;
  const int l = prob.l;
  std::vector<int> perm(l);
  for (int i = 0; i < l; ++i) perm[i] = i;
  shuffle(perm, random);
  std::vector<double> dec(l);
  int weight_label[] = {+1, -1};
  double weight[] = {cp, cn};
  svm_parameter sub_param = param;
  sub_param.probability = 0;
  sub_param.C = 1.0;
  sub_param.nr_weight = 2;
  sub_param.weight_label = weight_label;
  sub_param.weight = weight;
  for (int fold = 0; fold < kFolds; ++fold) {
    const int begin = fold * l / kFolds;
    const int end = (fold + 1) * l / kFolds;
    std::vector<svm_node*> x;
    std::vector<double> y;
    for (int j = 0; j < l; ++j) {
      if (j >= begin && j < end) continue;
      x.push_back(prob.x[perm[j]]);
      y.push_back(prob.y[perm[j]]);
    }
    const auto positives = std::count_if(y.begin(), y.end(), [](double v) { return v > 0; });
    const auto negatives = static_cast<std::ptrdiff_t>(y.size()) - positives;
    if (positives == 0 || negatives == 0) {
      // One class left in the training folds: libsvm's constant decision values.
      const double value = positives == 0 && negatives == 0 ? 0.0 : positives > 0 ? 1.0 : -1.0;
      for (int j = begin; j < end; ++j) dec[perm[j]] = value;
      continue;
    }
    const svm_problem sub{static_cast<int>(x.size()), y.data(), x.data()};
    const std::unique_ptr<svm_model, ModelDeleter> model(svm_train(&sub, &sub_param));
    for (int j = begin; j < end; ++j) {
      const int row = perm[j];
      svm_predict_values(model.get(), prob.x[row], &dec[row]);
      dec[row] *= model->label[0];  // +1 first, whatever the order of the training rows
    }
  }
  return sigmoidTrain(dec, std::span<const double>(prob.y, dec.size()));
}

/// A libsvm model with Platt sigmoids fitted here; the svm_model points into prob_a/prob_b and
/// into the problem it was trained on.
struct TrainedModel {
  std::unique_ptr<svm_model, ModelDeleter> model;
  std::vector<double> prob_a;
  std::vector<double> prob_b;
};

/// svm_train as libsvm runs it with param.probability, the Platt folds drawn from `random`:
/// for each class pair (libsvm's order) the rows of the first class (+1) and of the second (-1),
/// C weighted per class as libsvm does.
TrainedModel trainLibsvm(const svm_problem& prob, const svm_parameter& param, LibcRandom& random) {
  svm_parameter plain = param;
  plain.probability = 0;
  TrainedModel t{std::unique_ptr<svm_model, ModelDeleter>(svm_train(&prob, &plain)), {}, {}};
  if (!t.model) throw ModelError("SvmModel: libsvm returned no model");
  if (param.probability == 0) return t;
  const ClassGroups g = groupClasses(prob);
  std::vector<double> weighted_c(g.label.size(), param.C);
  for (int w = 0; w < param.nr_weight; ++w) {
    const auto it = std::find(g.label.begin(), g.label.end(), param.weight_label[w]);
    if (it != g.label.end()) weighted_c[static_cast<std::size_t>(it - g.label.begin())] *= param.weight[w];
  }
  for (std::size_t i = 0; i < g.label.size(); ++i) {
    for (std::size_t j = i + 1; j < g.label.size(); ++j) {
      std::vector<svm_node*> x;
      std::vector<double> y;
      for (int k = 0; k < g.count[i]; ++k) x.push_back(prob.x[g.perm[g.start[i] + k]]);
      y.assign(x.size(), +1);
      for (int k = 0; k < g.count[j]; ++k) x.push_back(prob.x[g.perm[g.start[j] + k]]);
      y.resize(x.size(), -1);
      const svm_problem pair_problem{static_cast<int>(x.size()), y.data(), x.data()};
      const auto [a, b] = binarySvcProbability(pair_problem, param, weighted_c[i], weighted_c[j], random);
      t.prob_a.push_back(a);
      t.prob_b.push_back(b);
    }
  }
  if (!t.prob_a.empty()) {
    t.model->probA = t.prob_a.data();
    t.model->probB = t.prob_b.data();
  }
  return t;
}

/// libsvm's svm_cross_validation fold assignment: with folds < rows, each class shuffled and
/// dealt evenly over the folds (stratified); with folds = rows, all rows shuffled. Returns the
/// row order and where each fold starts in it (folds + 1 entries).
std::pair<std::vector<int>, std::vector<int>> cvFolds(const svm_problem& prob, int folds, LibcRandom& random) {
  const int l = prob.l;
  std::vector<int> perm(l);
  std::vector<int> fold_start(folds + 1, 0);
  if (folds >= l) {
    for (int i = 0; i < l; ++i) perm[i] = i;
    shuffle(perm, random);
    for (int i = 0; i <= folds; ++i) fold_start[i] = i * l / folds;
    return {perm, fold_start};
  }
  const ClassGroups g = groupClasses(prob);
  std::vector<int> index = g.perm;
  for (std::size_t c = 0; c < g.label.size(); ++c) {
    shuffle(std::span<int>(index).subspan(g.start[c], g.count[c]), random);
  }
  std::vector<int> fold_count(folds, 0);
  for (int i = 0; i < folds; ++i) {
    for (int count : g.count) fold_count[i] += (i + 1) * count / folds - i * count / folds;
  }
  for (int i = 1; i <= folds; ++i) fold_start[i] = fold_start[i - 1] + fold_count[i - 1];
  std::vector<int> next = fold_start;
  for (std::size_t c = 0; c < g.label.size(); ++c) {
    for (int i = 0; i < folds; ++i) {
      const int begin = g.start[c] + i * g.count[c] / folds;
      const int end = g.start[c] + (i + 1) * g.count[c] / folds;
      for (int j = begin; j < end; ++j) perm[next[i]++] = index[j];
    }
  }
  return {perm, fold_start};
}

SvmModelData extractData(const svm_model& m, std::size_t features) {
  SvmModelData d;
  const int k = m.nr_class;
  const auto l = static_cast<std::size_t>(m.l);
  const std::size_t pairs = pairCount(k);
  d.nr_class = k;
  d.gamma = m.param.gamma;
  d.label.assign(m.label, m.label + k);
  d.n_sv.assign(m.nSV, m.nSV + k);
  d.support_vectors = FeatureMatrix(l, features);
  for (std::size_t i = 0; i < l; ++i) {
    for (const svm_node* n = m.SV[i]; n->index != -1; ++n) {
      d.support_vectors(i, static_cast<std::size_t>(n->index - 1)) = n->value;
    }
  }
  d.sv_coef.resize(static_cast<std::size_t>(k - 1));
  for (int c = 0; c < k - 1; ++c) d.sv_coef[static_cast<std::size_t>(c)].assign(m.sv_coef[c], m.sv_coef[c] + l);
  d.rho.assign(m.rho, m.rho + pairs);
  if (m.probA != nullptr && m.probB != nullptr) {
    d.prob_a.assign(m.probA, m.probA + pairs);
    d.prob_b.assign(m.probB, m.probB + pairs);
  }
  return d;
}

void modelError(const std::string& what) { throw ModelError("SvmModelData: " + what); }

void checkFiniteValues(std::span<const double> v, const std::string& name) {
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) modelError(name + "[" + std::to_string(i) + "] is NaN or infinite");
  }
}

}  // namespace

void validateSvmModelData(const SvmModelData& d) {
  if (d.nr_class < 2) modelError("nr_class is " + std::to_string(d.nr_class) + ", needs >= 2");
  if (!std::isfinite(d.gamma) || d.gamma <= 0.0) modelError("gamma must be finite and > 0");
  const auto k = static_cast<std::size_t>(d.nr_class);
  const std::size_t pairs = pairCount(d.nr_class);
  if (d.label.size() != k) modelError(std::to_string(d.label.size()) + " labels for " + std::to_string(k) + " classes");
  const std::unordered_set<int> distinct(d.label.begin(), d.label.end());
  if (distinct.size() != k) modelError("duplicate class labels");
  if (d.n_sv.size() != k) modelError(std::to_string(d.n_sv.size()) + " n_sv entries for " + std::to_string(k) + " classes");
  const FeatureMatrix& sv = d.support_vectors;
  if (sv.cols() == 0) modelError("support vectors have no feature columns");
  if (sv.data().size() != sv.rows() * sv.cols()) modelError("support vector matrix storage does not match its shape");
  if (sv.rows() > static_cast<std::size_t>(INT_MAX) || sv.cols() >= static_cast<std::size_t>(INT_MAX)) {
    modelError("support vector matrix too large for libsvm");
  }
  std::size_t total = 0;
  for (std::size_t c = 0; c < k; ++c) {
    if (d.n_sv[c] < 0) modelError("n_sv[" + std::to_string(c) + "] is negative");
    total += static_cast<std::size_t>(d.n_sv[c]);
  }
  if (total != sv.rows()) {
    modelError("n_sv sums to " + std::to_string(total) + " but there are " + std::to_string(sv.rows()) +
               " support vectors");
  }
  if (d.sv_coef.size() != k - 1) {
    modelError(std::to_string(d.sv_coef.size()) + " sv_coef rows, expected " + std::to_string(k - 1));
  }
  for (std::size_t c = 0; c < d.sv_coef.size(); ++c) {
    if (d.sv_coef[c].size() != sv.rows()) {
      modelError("sv_coef[" + std::to_string(c) + "] has " + std::to_string(d.sv_coef[c].size()) +
                 " values, expected " + std::to_string(sv.rows()));
    }
    checkFiniteValues(d.sv_coef[c], "sv_coef[" + std::to_string(c) + "]");
  }
  if (d.rho.size() != pairs) modelError(std::to_string(d.rho.size()) + " rho values, expected " + std::to_string(pairs));
  if (d.prob_a.size() != d.prob_b.size()) modelError("prob_a and prob_b differ in size");
  if (!d.prob_a.empty() && d.prob_a.size() != pairs) {
    modelError(std::to_string(d.prob_a.size()) + " prob_a/prob_b values, expected " + std::to_string(pairs) + " or 0");
  }
  checkFiniteValues(sv.data(), "support_vectors");
  checkFiniteValues(d.rho, "rho");
  checkFiniteValues(d.prob_a, "prob_a");
  checkFiniteValues(d.prob_b, "prob_b");
}

// The svm_model points into this object's own vectors, so an Impl is never copied or moved.
struct SvmModel::Impl {
  SvmModelData data;
  std::vector<svm_node> nodes;
  std::vector<svm_node*> sv;
  std::vector<double*> coef;
  svm_model model{};

  explicit Impl(const SvmModelData& d) : data(d) {
    const std::size_t l = data.support_vectors.rows();
    std::vector<std::size_t> offsets;
    offsets.reserve(l);
    for (std::size_t i = 0; i < l; ++i) {
      offsets.push_back(nodes.size());
      appendNodes(data.support_vectors.row(i), nodes);
    }
    sv.reserve(l);
    for (std::size_t off : offsets) sv.push_back(nodes.data() + off);
    for (auto& row : data.sv_coef) coef.push_back(row.data());

    model.param.svm_type = C_SVC;
    model.param.kernel_type = RBF;
    model.param.gamma = data.gamma;
    model.nr_class = data.nr_class;
    model.l = static_cast<int>(l);
    model.SV = sv.empty() ? nullptr : sv.data();
    model.sv_coef = coef.data();
    model.rho = data.rho.data();
    model.probA = data.prob_a.empty() ? nullptr : data.prob_a.data();
    model.probB = data.prob_b.empty() ? nullptr : data.prob_b.data();
    model.sv_indices = nullptr;
    model.label = data.label.data();
    model.nSV = data.n_sv.data();
    model.free_sv = 0;  // never handed to svm_free_model_content: the vectors above own everything
  }
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  std::vector<svm_node> input(std::span<const double> x, const char* where) const {
    checkInput(x, data.support_vectors.cols(), where);
    std::vector<svm_node> n;
    n.reserve(x.size() + 1);
    appendNodes(x, n);
    return n;
  }
};

SvmModel::SvmModel(std::shared_ptr<const Impl> impl) noexcept : impl_(std::move(impl)) {}

SvmModel SvmModel::train(const FeatureMatrix& x, std::span<const int> y, const SvmParams& params) {
  LibsvmJob job(x, y, params, "SvmModel::train");
  const svm_problem prob = job.problem.view();
  LibcRandom random(params.seed);
  const TrainedModel trained = trainLibsvm(prob, job.parameter.param, random);
  // The trained model points into `problem`; copy it out and rebuild one that owns its memory.
  return fromData(extractData(*trained.model, x.cols()));
}

SvmModel SvmModel::fromData(const SvmModelData& data) {
  validateSvmModelData(data);
  return SvmModel(std::make_shared<const Impl>(data));
}

const SvmModelData& SvmModel::data() const noexcept { return impl_->data; }
std::size_t SvmModel::featureCount() const noexcept { return impl_->data.support_vectors.cols(); }
std::size_t SvmModel::supportVectorCount() const noexcept { return impl_->data.support_vectors.rows(); }
int SvmModel::classCount() const noexcept { return impl_->data.nr_class; }
const std::vector<int>& SvmModel::labels() const noexcept { return impl_->data.label; }
bool SvmModel::hasProbability() const noexcept { return !impl_->data.prob_a.empty(); }

int SvmModel::predict(std::span<const double> x) const {
  const auto nodes = impl_->input(x, "SvmModel::predict");
  return static_cast<int>(std::lround(svm_predict(&impl_->model, nodes.data())));
}

int SvmModel::predictProbability(std::span<const double> x, std::span<double> probabilities) const {
  if (!hasProbability()) throw ModelError("SvmModel::predictProbability: the model has no probability model");
  if (probabilities.size() != static_cast<std::size_t>(classCount())) {
    throw InvalidArgument("SvmModel::predictProbability: output has " + std::to_string(probabilities.size()) +
                          " entries, model has " + std::to_string(classCount()) + " classes");
  }
  const auto nodes = impl_->input(x, "SvmModel::predictProbability");
  return static_cast<int>(std::lround(svm_predict_probability(&impl_->model, nodes.data(), probabilities.data())));
}

void SvmModel::decisionValues(std::span<const double> x, std::span<double> out) const {
  if (out.size() != pairCount(classCount())) {
    throw InvalidArgument("SvmModel::decisionValues: output has " + std::to_string(out.size()) + " entries, expected " +
                          std::to_string(pairCount(classCount())));
  }
  const auto nodes = impl_->input(x, "SvmModel::decisionValues");
  svm_predict_values(&impl_->model, nodes.data(), out.data());
}

std::vector<int> crossValidate(const FeatureMatrix& x, std::span<const int> y, const SvmParams& params, int folds) {
  const std::string where = "crossValidate";
  LibsvmJob job(x, y, params, where);
  if (folds < 2 || static_cast<std::size_t>(folds) > x.rows()) {
    throw InvalidArgument(where + ": " + std::to_string(folds) + " folds for " + std::to_string(x.rows()) +
                          " rows; needs 2 <= folds <= rows");
  }
  const svm_problem prob = job.problem.view();
  LibcRandom random(params.seed);
  const auto [perm, fold_start] = cvFolds(prob, folds, random);
  std::vector<int> predicted(x.rows());
  std::vector<double> probabilities;
  for (std::size_t f = 0; f + 1 < fold_start.size(); ++f) {
    const auto begin = static_cast<std::size_t>(fold_start[f]);
    const auto end = static_cast<std::size_t>(fold_start[f + 1]);
    std::vector<svm_node*> rows;
    std::vector<double> labels;
    for (std::size_t j = 0; j < perm.size(); ++j) {
      if (j >= begin && j < end) continue;
      rows.push_back(prob.x[perm[j]]);
      labels.push_back(prob.y[perm[j]]);
    }
    const svm_problem sub{static_cast<int>(rows.size()), labels.data(), rows.data()};
    const TrainedModel trained = trainLibsvm(sub, job.parameter.param, random);
    probabilities.resize(static_cast<std::size_t>(trained.model->nr_class));
    for (std::size_t j = begin; j < end; ++j) {
      const svm_node* row = prob.x[perm[j]];
      // With one class in the training folds there are no sigmoids; libsvm then votes (its label).
      const double label = params.probability && trained.model->probA != nullptr
                               ? svm_predict_probability(trained.model.get(), row, probabilities.data())
                               : svm_predict(trained.model.get(), row);
      predicted[static_cast<std::size_t>(perm[j])] = static_cast<int>(std::lround(label));
    }
  }
  return predicted;
}

}  // namespace cep
