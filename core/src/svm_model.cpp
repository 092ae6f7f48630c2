#include "cep/core/svm_model.hpp"

#include <svm.h>

#include <climits>
#include <cmath>
#include <cstdlib>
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

/// A checked training set and parameters in libsvm's form, ready for svm_train or
/// svm_cross_validation (libsvm's output silenced, its std::rand seeded). Not copyable:
/// libsvm's structures point into it.
struct LibsvmJob {
  bool checked;
  Parameter parameter;
  Problem problem;

  LibsvmJob(const FeatureMatrix& x, std::span<const int> y, const SvmParams& params, const std::string& where)
      : checked((checkTrainingSet(x, y, where), true)), parameter(params, y, where), problem(x, y) {
    checkParameter(problem, parameter, where);
    silenceLibsvm();
    std::srand(params.seed);
  }
  LibsvmJob(const LibsvmJob&) = delete;
  LibsvmJob& operator=(const LibsvmJob&) = delete;
};

struct ModelDeleter {
  void operator()(svm_model* m) const noexcept { svm_free_and_destroy_model(&m); }
};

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
  const std::string where = "SvmModel::train";
  LibsvmJob job(x, y, params, where);
  const svm_problem prob = job.problem.view();
  const std::unique_ptr<svm_model, ModelDeleter> trained(svm_train(&prob, &job.parameter.param));
  if (!trained) throw ModelError(where + ": libsvm returned no model");
  // The trained model points into `problem`; copy it out and rebuild one that owns its memory.
  return fromData(extractData(*trained, x.cols()));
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
  std::vector<double> target(x.rows());
  svm_cross_validation(&prob, &job.parameter.param, folds, target.data());
  std::vector<int> predicted(target.size());
  for (std::size_t i = 0; i < target.size(); ++i) predicted[i] = static_cast<int>(std::lround(target[i]));
  return predicted;
}

}  // namespace cep
