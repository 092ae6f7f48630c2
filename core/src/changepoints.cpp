#include "cep/core/changepoints.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "cep/core/error.hpp"

namespace cep {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// The floor tests guard the pruning, so they err towards "floored" (never prune wrongly).
constexpr long double kFloorMargin = 1.0L + 1e-6L;

void validateSeries(std::span<const double> d) {
  if (d.size() >= std::numeric_limits<std::uint32_t>::max()) {
    throw InvalidArgument("changepoints: series of " + std::to_string(d.size()) + " samples is too long");
  }
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (!std::isfinite(d[i])) {
      throw InvalidArgument("changepoints: d[" + std::to_string(i) + "] is " + (std::isnan(d[i]) ? "NaN" : "infinite"));
    }
  }
}

void validateEpsilon(double epsilon) {
  if (!(epsilon > 0.0) || !std::isfinite(epsilon)) {
    throw InvalidArgument("changepoints: epsilon must be a positive finite number, got " + std::to_string(epsilon));
  }
}

void validateOptions(const ChangepointOptions& o) {
  if (o.min_length == 0) throw InvalidArgument("changepoints: min_length must be at least 1");
  validateEpsilon(o.epsilon);
}

// Prefix sums and the segment cost, plus the bookkeeping that tells where the ε floor can bite.
class Series {
 public:
  Series(std::span<const double> d, const ChangepointOptions& o)
      : n_(d.size()), m_(o.min_length), eps_(o.epsilon), hi_(n_ + 1, 0.0), lo_(n_ + 1, 0.0) {
    // Prefix sums of d² in double-double (error-free products and sums), so that the sum of
    // a quiet segment after loud ones does not drown in cancellation.
    for (std::size_t i = 0; i < n_; ++i) {
      const double sq = d[i] * d[i];
      const double sq_err = std::fma(d[i], d[i], -sq);
      double e = 0.0;
      hi_[i + 1] = twoSum(hi_[i], sq, e);
      lo_[i + 1] = lo_[i] + (e + sq_err);
    }
    // A floored segment [a, b) has Σ d² < ε·L ≤ ε·n, so each of its samples is "small".
    // Floor tests therefore only concern runs of small samples; within a run a local prefix
    // sum (reset after every large sample) is free of the cancellation a global one would have.
    const long double eps = static_cast<long double>(eps_) * kFloorMargin;
    const long double small_limit = eps * static_cast<long double>(n_);
    next_big_.assign(n_ + 1, n_);
    local_.assign(n_ + 1, 0.0L);
    std::vector<bool> small(n_);
    for (std::size_t i = 0; i < n_; ++i) {
      const long double sq = static_cast<long double>(d[i]) * static_cast<long double>(d[i]);
      small[i] = sq < small_limit;
      if (small[i]) any_small_ = true;
      local_[i + 1] = small[i] ? local_[i] + sq : 0.0L;
    }
    for (std::size_t i = n_; i-- > 0;) next_big_[i] = small[i] ? next_big_[i + 1] : i;
    future_floor_.assign(n_ + 1, false);
    if (any_small_) {
      // suffix_min[T] = min over boundaries T' >= T of the same small run of local[T'] - ε·T'.
      std::vector<long double> suffix_min(n_ + 1);
      for (std::size_t t = n_ + 1; t-- > 0;) {
        const long double v = local_[t] - eps * static_cast<long double>(t);
        suffix_min[t] = (t < n_ && small[t]) ? std::min(v, suffix_min[t + 1]) : v;
      }
      for (std::size_t t = 0; t + m_ <= n_; ++t) {
        future_floor_[t] = t + m_ <= next_big_[t] &&
                           suffix_min[t + m_] < local_[t] - eps * static_cast<long double>(t);
      }
    }
    all_floored_ = sum(0, n_) < 0.5 * eps_ * static_cast<double>(m_);
    ln_eps_ = std::log(eps_);
    zero_start_.assign(n_ + 1, 0);
    for (std::size_t i = 1; i <= n_; ++i) {
      zero_start_[i] = d[i - 1] == 0.0 ? zero_start_[i - 1] : i;
      if (d[i - 1] == 0.0) any_zero_ = true;
    }
    double lo_sq = kInf, hi_sq = 0.0;
    for (double v : d) {
      lo_sq = std::min(lo_sq, v * v);
      hi_sq = std::max(hi_sq, v * v);
    }
    // The mean square of a segment lies in [min d², max d²]; the floor caps 1/ms at 1/ε.
    // Widened by far more than rounding so that no segment's optimum falls outside.
    lambda_lo_ = hi_sq > 0.0 ? -std::log(hi_sq) - 1e-9 : -ln_eps_;
    lambda_hi_ = std::min(-ln_eps_, lo_sq > 0.0 ? -std::log(lo_sq) : kInf) + 1e-9;
    lambda_lo_ = std::min(lambda_lo_, lambda_hi_);
  }

  std::size_t size() const noexcept { return n_; }
  std::size_t minLength() const noexcept { return m_; }
  double lnEpsilon() const noexcept { return ln_eps_; }
  /// Σ_{i∈[a,b)} d_i².
  double sum(std::size_t a, std::size_t b) const noexcept {
    double e = 0.0;
    const double h = twoSum(hi_[b], -hi_[a], e);
    return std::max(0.0, h + (e + (lo_[b] - lo_[a])));
  }

  double cost(std::size_t a, std::size_t b) const noexcept {
    const double len = static_cast<double>(b - a);
    return len * std::log(std::max(eps_, sum(a, b) / len));
  }

  /// A segment [t, T) with T >= t + min_length can sit on the ε floor.
  bool floorable(std::size_t t) const noexcept { return any_small_ && future_floor_[t]; }

  /// Margin by which F(s) + C(s, t) must exceed F(t) before s may be pruned at t: an upper
  /// bound of C(s, t) + C(t, T) − C(s, T) over all T >= t + min_length (see pelt()).
  /// `c` is C(s, t).
  double pruneMargin(std::size_t s, std::size_t t, double c) const noexcept {
    if (!any_small_) return 0.0;
    if (floored(s, t)) return static_cast<double>(t - s);
    if (!future_floor_[t]) return 0.0;
    return std::max(0.0, c - static_cast<double>(t - s) * ln_eps_);
  }

  /// First index z <= i such that d[z..i-1] are all exactly zero (z = i when d[i-1] != 0).
  std::size_t zeroStart(std::size_t i) const noexcept { return any_zero_ ? zero_start_[i] : i; }

  /// Range of ln(1 / mean square) that contains the optimum of every feasible segment's
  /// variance parameter (functional pruning domain).
  double lambdaLow() const noexcept { return lambda_lo_; }
  double lambdaHigh() const noexcept { return lambda_hi_; }

  /// Every segment of length >= min_length sits on the floor: all segmentations cost n·ln ε.
  bool allFloored() const noexcept { return all_floored_; }

 private:
  bool floored(std::size_t a, std::size_t b) const noexcept {
    if (b > next_big_[a]) return false;  // contains a large sample
    const long double eps = static_cast<long double>(eps_) * kFloorMargin;
    return local_[b] - local_[a] < eps * static_cast<long double>(b - a);
  }

  std::size_t n_;
  std::size_t m_;
  double eps_;
  double ln_eps_ = 0.0;
  double lambda_lo_ = 0.0;
  double lambda_hi_ = 0.0;
  static double twoSum(double a, double b, double& err) noexcept {
    const double s = a + b;
    const double bb = s - a;
    err = (a - (s - bb)) + (b - bb);
    return s;
  }

  std::vector<double> hi_;
  std::vector<double> lo_;
  std::vector<long double> local_;
  std::vector<std::size_t> next_big_;
  std::vector<std::size_t> zero_start_;
  std::vector<bool> future_floor_;
  bool any_small_ = false;
  bool any_zero_ = false;
  bool all_floored_ = false;
};

struct Segmentation {
  std::vector<std::size_t> changepoints;
  double cost = 0.0;  // unpenalised, with Series::cost
  std::size_t count() const noexcept { return changepoints.size(); }
};

double fastCost(const Series& s, const std::vector<std::size_t>& cps) {
  double total = 0.0;
  std::size_t a = 0;
  for (std::size_t c : cps) {
    total += s.cost(a, c);
    a = c;
  }
  return total + s.cost(a, s.size());
}

// Functional pruning (FPOP, Maidstone et al. 2017) on the variance parameter. With
// λ = ln(1/v), a segment's constrained profile cost is
//   C'(s, t) = min_{λ ∈ D} f(λ),  f(λ) = S·e^λ − L·(λ + 1),  S = Σ_{[s,t)} d², L = t − s,
// equal to C(s, t) whenever the segment is not floored. Candidate s is summarised by
// base_s + f_s(λ); moving from t to t+1 adds the same d_t²·e^λ − λ − 1 to every candidate, so
// the partition of D by which candidate is lowest never changes except when a new candidate
// arrives (its function is the constant F(t) + β). A candidate that owns no part of D is
// dominated for every future end point and is dropped once its dominators are feasible.
// Only candidates that can never start a floored segment take part (for them the true cost is
// the profile); the others are kept and pruned by the inequality rule only.
class FunctionalEnvelope {
 public:
  FunctionalEnvelope(const Series& s, const std::vector<double>& base, std::vector<std::uint32_t>& regions)
      : s_(s), base_(base), regions_(regions) {
    env_.push_back({s.lambdaLow(), s.lambdaHigh(), std::exp(s.lambdaLow()), std::exp(s.lambdaHigh()), kNobody});
  }

  // Candidate `t` arrives at time t with the constant function c = base[t]. Appends the
  // candidates that lost their last region to `lost`.
  void arrive(std::size_t t, std::vector<std::size_t>& lost) {
    // Near-ties go to the incumbent: the newcomer takes only points where it is lower by more
    // than the rounding of the costs, so exact ties cannot shred the partition into slivers.
    const double c = base_[t] + 1e-13 * (1.0 + std::abs(base_[t]));
    next_.clear();
    for (const Interval& iv : env_) {
      if (iv.owner == kNobody) {
        push({iv.lo, iv.hi, iv.elo, iv.ehi, static_cast<std::uint32_t>(t)});
        continue;
      }
      const std::size_t o = iv.owner;
      const double S = s_.sum(o, t);
      const double L = static_cast<double>(t - o);
      const double b = base_[o] - c;
      const auto g = [&](double lam, double e) { return b + S * e - L * (lam + 1.0); };
      const double ga = g(iv.lo, iv.elo);
      const double gb = g(iv.hi, iv.ehi);
      if (ga <= 0.0 && gb <= 0.0) {  // convex: the owner stays lowest on the whole interval
        push(iv);
        continue;
      }
      double lm = iv.hi, em = iv.ehi;  // minimum of the convex g on [lo, hi]
      if (S > 0.0) {
        const double free_min = std::log(L / S);
        if (free_min <= iv.lo) {
          lm = iv.lo;
          em = iv.elo;
        } else if (free_min < iv.hi) {
          lm = free_min;
          em = L / S;
        }
      }
      if (g(lm, em) > 0.0) {  // the newcomer is lower everywhere on the interval
        push({iv.lo, iv.hi, iv.elo, iv.ehi, static_cast<std::uint32_t>(t)});
        continue;
      }
      double r1 = iv.lo, e1 = iv.elo;
      if (ga > 0.0) leftRoot(b, S, L, iv.lo, lm, r1, e1);
      double r2 = iv.hi, e2 = iv.ehi;
      if (gb > 0.0) rightRoot(b, S, L, iv.hi, lm, r2, e2);
      if (ga > 0.0) push({iv.lo, r1, iv.elo, e1, static_cast<std::uint32_t>(t)});
      push({r1, r2, e1, e2, iv.owner});
      if (gb > 0.0) push({r2, iv.hi, e2, iv.ehi, static_cast<std::uint32_t>(t)});
    }
    // Recount ownership.
    for (const Interval& iv : env_) {
      if (iv.owner != kNobody) --regions_[iv.owner];
    }
    for (const Interval& iv : next_) ++regions_[iv.owner];
    for (const Interval& iv : env_) {
      if (iv.owner != kNobody && regions_[iv.owner] == 0) {
        regions_[iv.owner] = kCounted;  // report once
        lost.push_back(iv.owner);
      }
    }
    env_.swap(next_);
  }

 private:
  static constexpr std::uint32_t kNobody = std::numeric_limits<std::uint32_t>::max();
  static constexpr std::uint32_t kCounted = std::numeric_limits<std::uint32_t>::max();
  struct Interval {
    double lo, hi;    // λ range
    double elo, ehi;  // e^lo, e^hi
    std::uint32_t owner;
  };

  void push(const Interval& iv) {
    if (!(iv.hi >= iv.lo)) return;
    if (!next_.empty() && next_.back().owner == iv.owner) {
      next_.back().hi = iv.hi;
      next_.back().ehi = iv.ehi;
    } else {
      next_.push_back(iv);
    }
  }

  // Roots of the convex g(λ) = b + S·e^λ − L·(λ + 1) by Newton from the outside, which
  // converges monotonically: on the left in λ (where g is nearly linear in λ), on the right in
  // μ = e^λ (where g = b + S·μ − L·(ln μ + 1) is nearly linear in μ). The result is exact to
  // rounding; both owners of the boundary have equal cost there, so a rounding-sized error
  // changes no decision beyond the rounding of the costs themselves.
  static void leftRoot(double b, double S, double L, double from, double limit, double& root, double& e) {
    double x = from;
    double ex = std::exp(x);
    for (int it = 0; it < 100; ++it) {
      const double gx = b + S * ex - L * (x + 1.0);
      const double slope = S * ex - L;
      if (!(gx > 0.0) || !(slope < 0.0)) break;
      const double nx = std::min(limit, x - gx / slope);
      if (!(nx > x)) break;
      const bool done = nx - x <= 1e-12 * (1.0 + std::abs(x));
      x = nx;
      ex = std::exp(x);
      if (done) break;
    }
    root = x;
    e = ex;
  }

  static void rightRoot(double b, double S, double L, double from, double limit, double& root, double& e) {
    double mu = std::exp(from);
    const double mu_limit = std::exp(limit);
    for (int it = 0; it < 100; ++it) {
      const double gx = b + S * mu - L * (std::log(mu) + 1.0);
      const double slope = S - L / mu;
      if (!(gx > 0.0) || !(slope > 0.0)) break;
      const double nmu = std::max(mu_limit, mu - gx / slope);
      if (!(nmu < mu)) break;
      const bool done = mu - nmu <= 1e-12 * mu;
      mu = nmu;
      if (done) break;
    }
    root = mu == mu_limit ? limit : std::log(mu);
    e = mu;
  }

  const Series& s_;
  const std::vector<double>& base_;
  std::vector<std::uint32_t>& regions_;
  std::vector<Interval> env_;
  std::vector<Interval> next_;
};

// Optimal partitioning F(t) = min_s F(s) + C(s, t) + β (β not charged for the first segment),
// exact, with three pruning rules:
// 1. Functional pruning (FunctionalEnvelope) among candidates that cannot start a floored segment.
// 2. Inequality pruning (PELT, Killick et al. 2012): s is dropped when
//    F(s) + C(s, t) >= F(t) + margin, margin >= C(s, t) + C(t, T) − C(s, T) for all T >= t + m.
//    Without the floor the margin is 0 (superadditivity by Jensen on the concave ln). With
//    x1, x2 the mean squares of [s, t) and [t, T): if x1 < ε the excess is at most
//    L2·ln(1 + L1/L2) <= L1; if x1 >= ε and x2 < ε it is at most L1·ln(x1/ε) = C(s, t) − L1·ln ε.
// 3. Zero runs: if d is exactly 0 on [s, s''), any r in [s, s''] has
//    F(r) + C(r, T) = a(r) + T·ln ε + ψ(T − r) with a(r) = F(r) − r·ln ε and ψ(L) =
//    L·max(0, ln(S/(ε L))) for the common S of [s'', T); ψ rises then falls, so a middle r with
//    a(r) >= max(a(s), a(s'')) is never better than both ends.
// A candidate dropped at time t stays usable for the end points T < t + m, where its
// dominators (all at positions <= t) are not yet feasible.
Segmentation pelt(const Series& s, double beta) {
  const std::size_t n = s.size();
  const std::size_t m = s.minLength();
  constexpr std::size_t kNever = std::numeric_limits<std::size_t>::max();
  std::vector<double> f(n + 1, kInf);
  std::vector<double> base(n + 1, kInf);  // F(pos) + β, 0 for pos = 0
  std::vector<std::size_t> expire(n + 1, kNever);
  std::vector<std::uint32_t> regions(n + 1, 0);
  std::vector<std::size_t> last(n + 1, 0);
  struct Live {
    std::size_t pos;
    double value;  // base + C(pos, t) at the current t
  };
  std::vector<Live> live;
  live.reserve(64);
  std::vector<std::size_t> lost;
  base[0] = 0.0;
  FunctionalEnvelope envelope(s, base, regions);
  if (!s.floorable(0)) envelope.arrive(0, lost);
  const double ln_eps = s.lnEpsilon();
  for (std::size_t t = m; t <= n; ++t) {
    const std::size_t fresh = t - m;
    if ((fresh == 0 || fresh >= m) && expire[fresh] > t) {
      live.push_back({fresh, 0.0});
      // Rule 3 on the run of zeros that ends at the fresh candidate.
      const std::size_t z = s.zeroStart(fresh);
      if (z < fresh && live.size() > 2) {
        auto first = std::lower_bound(live.begin(), live.end() - 1, z,
                                      [](const Live& c, std::size_t p) { return c.pos < p; });
        const double a_new = base[fresh] - static_cast<double>(fresh) * ln_eps;
        double running_min = kInf;
        for (auto it = first; it != live.end() - 1; ++it) {
          const double a = base[it->pos] - static_cast<double>(it->pos) * ln_eps;
          if (it != first && a >= running_min && a >= a_new) expire[it->pos] = t;
          running_min = std::min(running_min, a);
        }
      }
    }
    double best = kInf;
    std::size_t arg = 0;
    std::size_t kept = 0;
    for (std::size_t i = 0; i < live.size(); ++i) {
      Live c = live[i];
      if (t >= expire[c.pos]) continue;
      c.value = base[c.pos] + s.cost(c.pos, t);
      if (c.value < best) {
        best = c.value;
        arg = c.pos;
      }
      live[kept++] = c;
    }
    live.resize(kept);
    f[t] = best;
    last[t] = arg;
    if (t == n) break;
    base[t] = best + beta;
    // Rule 2.
    for (const auto& c : live) {
      if (expire[c.pos] == kNever && c.value - base[t] >= s.pruneMargin(c.pos, t, c.value - base[c.pos])) {
        expire[c.pos] = t + m;
      }
    }
    // Rule 1; positions past n - m can never start a feasible last segment.
    if (t + m <= n && !s.floorable(t)) {
      lost.clear();
      envelope.arrive(t, lost);
      for (std::size_t p : lost) expire[p] = std::min(expire[p], t + m);
    }
  }
  Segmentation out;
  for (std::size_t t = n; t > 0;) {
    const std::size_t p = last[t];
    if (p > 0) out.changepoints.push_back(p);
    t = p;
  }
  std::reverse(out.changepoints.begin(), out.changepoints.end());
  out.cost = fastCost(s, out.changepoints);
  return out;
}

// Segment-neighbourhood DP with exactly `count` changepoints restricted to `positions`
// (sorted, unique, first 0, last n, interior ones in [m, n - m]). Exact over that set.
Segmentation segmentNeighbourhood(const Series& s, const std::vector<std::size_t>& positions, std::size_t count) {
  const std::size_t p = positions.size();
  const std::size_t m = s.minLength();
  const std::size_t layers = count + 1;
  std::vector<double> f(layers * p, kInf);
  std::vector<std::uint32_t> arg(layers * p, 0);
  std::vector<double> row(p, kInf);
  for (std::size_t i = 1; i < p; ++i) {
    const std::size_t e = positions[i];
    if (e < m) continue;
    // last index l with positions[l] <= e - m
    const auto lim_it = std::upper_bound(positions.begin(), positions.begin() + static_cast<std::ptrdiff_t>(i), e - m);
    const std::size_t lim = static_cast<std::size_t>(lim_it - positions.begin());  // one past
    for (std::size_t l = 0; l < lim; ++l) row[l] = s.cost(positions[l], e);
    // Interior ends serve layers 0..count-1; the series end only the last layer.
    const bool series_end = i + 1 == p;
    if (!series_end) f[i] = row[0];
    for (std::size_t j = series_end ? count : 1; j < (series_end ? count + 1 : count); ++j) {
      const double* prev = &f[(j - 1) * p];
      double best = kInf;
      std::uint32_t best_l = 0;
      for (std::size_t l = 1; l < lim; ++l) {
        const double v = prev[l] + row[l];
        if (v < best) {
          best = v;
          best_l = static_cast<std::uint32_t>(l);
        }
      }
      f[j * p + i] = best;
      arg[j * p + i] = best_l;
    }
  }
  Segmentation out;
  std::size_t i = p - 1;
  for (std::size_t j = count; j > 0; --j) {
    i = arg[j * p + i];
    out.changepoints.push_back(positions[i]);
  }
  std::reverse(out.changepoints.begin(), out.changepoints.end());
  out.cost = fastCost(s, out.changepoints);
  return out;
}

ChangepointResult finish(std::span<const double> d, const Segmentation& seg, double epsilon, bool exact, double lower) {
  ChangepointResult r;
  r.changepoints = seg.changepoints;
  r.cost = segmentationCost(d, r.changepoints, epsilon);
  r.exact = exact;
  r.lower_bound = exact ? r.cost : std::min(lower, r.cost);
  return r;
}

bool closeEnough(double a, double b) { return std::abs(a - b) <= 1e-9 * std::max(1.0, std::abs(b)); }

}  // namespace

double segmentationCost(std::span<const double> d, std::span<const std::size_t> changepoints, double epsilon) {
  if (d.empty()) throw InvalidArgument("changepoints: the series is empty");
  validateSeries(d);
  validateEpsilon(epsilon);
  std::size_t prev = 0;
  for (std::size_t k = 0; k < changepoints.size(); ++k) {
    const std::size_t c = changepoints[k];
    if (c <= prev || c >= d.size()) {
      throw InvalidArgument("changepoints: changepoint " + std::to_string(k) + " = " + std::to_string(c) +
                            " is not strictly ascending inside [1, " + std::to_string(d.size() - 1) + "]");
    }
    prev = c;
  }
  long double total = 0.0L;
  std::size_t a = 0;
  for (std::size_t k = 0; k <= changepoints.size(); ++k) {
    const std::size_t b = k < changepoints.size() ? changepoints[k] : d.size();
    long double sum = 0.0L;
    for (std::size_t i = a; i < b; ++i) sum += static_cast<long double>(d[i]) * static_cast<long double>(d[i]);
    const long double len = static_cast<long double>(b - a);
    total += len * std::log(std::max(static_cast<long double>(epsilon), sum / len));
    a = b;
  }
  return static_cast<double>(total);
}

ChangepointResult findChangepointsPenalized(std::span<const double> d, double beta, const ChangepointOptions& options) {
  validateOptions(options);
  if (!(beta >= 0.0) || !std::isfinite(beta)) {
    throw InvalidArgument("changepoints: the penalty beta must be a non-negative finite number, got " + std::to_string(beta));
  }
  if (d.size() < options.min_length) {
    throw InvalidArgument("changepoints: series of " + std::to_string(d.size()) + " samples is shorter than min_length " +
                          std::to_string(options.min_length));
  }
  validateSeries(d);
  const Series s(d, options);
  if (s.allFloored()) return finish(d, Segmentation{}, options.epsilon, true, 0.0);  // no split can lower the cost
  return finish(d, pelt(s, beta), options.epsilon, true, 0.0);
}

ChangepointResult findChangepoints(std::span<const double> d, std::size_t count, const ChangepointOptions& options) {
  validateOptions(options);
  const std::size_t n = d.size();
  const std::size_t m = options.min_length;
  if (count >= n || (count + 1) > n / m) {
    throw InvalidArgument("changepoints: " + std::to_string(count) + " changepoints need at least " +
                          std::to_string((count + 1) * m) + " samples (min_length " + std::to_string(m) + "), got " +
                          std::to_string(n));
  }
  validateSeries(d);
  const Series s(d, options);
  const auto grid = [&] {
    Segmentation g;
    for (std::size_t k = 1; k <= count; ++k) g.changepoints.push_back(k * m);
    g.cost = fastCost(s, g.changepoints);
    return g;
  };
  if (count == 0 || s.allFloored()) return finish(d, count == 0 ? Segmentation{{}, 0.0} : grid(), options.epsilon, true, 0.0);

  // Lagrangian search. hi: fewest changepoints (< count), lo: most (> count); both penalised optima.
  Segmentation hi{{}, s.cost(0, n)};
  Segmentation lo;
  bool have_lo = false;
  double dual = -kInf;  // max over β of G(β) − β·count, a lower bound of the optimum
  std::vector<std::vector<std::size_t>> seen;  // changepoints of every penalised solution
  const auto solve = [&](double beta) {
    Segmentation sol = pelt(s, beta);
    dual = std::max(dual, sol.cost + beta * (static_cast<double>(sol.count()) - static_cast<double>(count)));
    seen.push_back(sol.changepoints);
    return sol;
  };
  const double beta_floor = 1e-12 * std::max(1.0, std::abs(hi.cost));
  for (double beta = 2.0 * std::log(static_cast<double>(n)); beta > beta_floor; beta /= 4.0) {
    Segmentation sol = solve(beta);
    if (sol.count() == count) return finish(d, sol, options.epsilon, true, 0.0);
    if (sol.count() > count) {
      lo = std::move(sol);
      have_lo = true;
      break;
    }
    if (sol.count() > hi.count()) hi = std::move(sol);
  }
  while (have_lo) {
    // β at which hi and lo have equal penalised cost; a better solution there is a new hull vertex.
    const double beta = (hi.cost - lo.cost) / static_cast<double>(lo.count() - hi.count());
    if (!(beta > 0.0) || !std::isfinite(beta)) break;
    Segmentation sol = solve(beta);
    if (sol.count() == count) return finish(d, sol, options.epsilon, true, 0.0);
    if (sol.count() <= hi.count() || sol.count() >= lo.count()) break;  // count is not a hull vertex
    (sol.count() < count ? hi : lo) = std::move(sol);
  }

  // Fallback: exact DP on short series, DP over a candidate neighbourhood otherwise.
  std::vector<std::size_t> positions;
  const bool full = n <= options.exact_max_samples;
  if (full) {
    positions.reserve(n - 2 * m + 3);
    positions.push_back(0);
    for (std::size_t t = m; t + m <= n; ++t) positions.push_back(t);
    positions.push_back(n);
  } else {
    // Neighbourhoods of the changepoints of the bracketing solutions and of every other
    // penalised solution of comparable size; the window shrinks until the DP stays cheap.
    const std::size_t size_limit = std::max<std::size_t>(4 * count, count + 40);
    const auto build = [&](std::size_t w, bool all_seen) {
      positions.clear();
      const auto add_around = [&](const std::vector<std::size_t>& cps) {
        for (std::size_t c : cps) {
          const std::size_t from = std::max(m, c > w ? c - w : 0);
          const std::size_t to = std::min(n - m, c + w);
          for (std::size_t t = from; t <= to; ++t) positions.push_back(t);
        }
      };
      add_around(hi.changepoints);
      if (have_lo) add_around(lo.changepoints);
      if (all_seen) {
        for (const auto& cps : seen) {
          if (cps.size() <= size_limit) add_around(cps);
        }
      }
      for (std::size_t k = 1; k <= count; ++k) positions.push_back(k * m);  // guarantees a feasible answer
      positions.push_back(0);
      positions.push_back(n);
      std::sort(positions.begin(), positions.end());
      positions.erase(std::unique(positions.begin(), positions.end()), positions.end());
    };
    constexpr std::size_t kMaxPositions = 3000;
    std::size_t w = options.candidate_window;
    build(w, true);
    while (positions.size() > kMaxPositions && w > 0) build(w /= 2, true);
    if (positions.size() > kMaxPositions) build(0, false);
  }
  Segmentation best = segmentNeighbourhood(s, positions, count);
  const bool certified = full || closeEnough(best.cost, dual) || best.cost <= dual;
  return finish(d, best, options.epsilon, certified, dual);
}

}  // namespace cep
