#include "cep/sim/recording_plot.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <sstream>
#include <vector>

#include "cep/core/error.hpp"

namespace cep::sim {
namespace {

constexpr double kMarginLeft = 70.0;
constexpr double kMarginRight = 110.0;
constexpr double kGap = 28.0;
constexpr std::array<const char*, 7> kColours = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728",
                                                 "#9467bd", "#8c564b", "#e377c2"};

const char* classColour(const std::optional<ContactClass>& c) {
  if (!c) return "#dddddd";
  switch (*c) {
    case ContactClass::kNone: return "#ffffff";
    case ContactClass::kTaskContact: return "#8fd18f";
    case ContactClass::kControlContact: return "#7fb2e5";
    case ContactClass::kCollision: return "#e57f7f";
  }
  return "#dddddd";
}

std::string escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

/// A "nice" tick step for a range (1, 2 or 5 × 10^k).
double niceStep(double range, int ticks) {
  if (!(range > 0.0)) return 1.0;
  const double raw = range / ticks;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (raw <= m * mag) return m * mag;
  }
  return 10.0 * mag;
}

struct Panel {
  std::string title;
  std::vector<std::string> names;
  std::vector<std::function<double(std::size_t)>> series;
};

class SvgWriter {
 public:
  SvgWriter(const Recording& r, const PlotOptions& o) : r_(r), o_(o) {
    t0_ = r.frames.front().t;
    t1_ = r.frames.back().t;
    if (!(t1_ > t0_)) t1_ = t0_ + 1.0;
    plot_w_ = o.width_px - kMarginLeft - kMarginRight;
  }

  double x(double t) const { return kMarginLeft + (t - t0_) / (t1_ - t0_) * plot_w_; }

  void panel(const Panel& p, double top) {
    const double h = o_.panel_height_px;
    double lo = INFINITY, hi = -INFINITY;
    const std::size_t n = r_.frames.size();
    for (const auto& s : p.series) {
      for (std::size_t i = 0; i < n; ++i) {
        lo = std::min(lo, s(i));
        hi = std::max(hi, s(i));
      }
    }
    if (!(hi > lo)) {
      lo -= 1.0;
      hi += 1.0;
    }
    const double pad = 0.05 * (hi - lo);
    lo -= pad;
    hi += pad;
    auto y = [&](double v) { return top + h - (v - lo) / (hi - lo) * h; };
    out_ << "<rect x='" << kMarginLeft << "' y='" << top << "' width='" << plot_w_ << "' height='" << h
         << "' fill='none' stroke='#888'/>\n";
    out_ << "<text x='" << kMarginLeft << "' y='" << top - 6 << "' font-size='13'>" << escape(p.title) << "</text>\n";
    const double step = niceStep(hi - lo, 4);
    for (double v = std::ceil(lo / step) * step; v <= hi; v += step) {
      if (std::abs(v) < 1e-9 * step) v = 0.0;  // no "-0" tick from accumulated rounding
      out_ << "<line x1='" << kMarginLeft - 4 << "' x2='" << kMarginLeft + plot_w_ << "' y1='" << y(v) << "' y2='"
           << y(v) << "' stroke='#eee'/><text x='" << kMarginLeft - 6 << "' y='" << y(v) + 4
           << "' font-size='10' text-anchor='end'>" << v << "</text>\n";
    }
    // Reduce each series to min/max per bucket so spikes survive the reduction.
    const std::size_t buckets = std::max<std::size_t>(1, std::min(n, o_.max_points / 2));
    for (std::size_t k = 0; k < p.series.size(); ++k) {
      out_ << "<polyline fill='none' stroke-width='1' stroke='" << kColours[k % kColours.size()] << "' points='";
      for (std::size_t b = 0; b < buckets; ++b) {
        const std::size_t i0 = b * n / buckets, i1 = std::max(i0 + 1, (b + 1) * n / buckets);
        std::size_t imin = i0, imax = i0;
        for (std::size_t i = i0; i < i1; ++i) {
          if (p.series[k](i) < p.series[k](imin)) imin = i;
          if (p.series[k](i) > p.series[k](imax)) imax = i;
        }
        for (std::size_t i : {std::min(imin, imax), std::max(imin, imax)}) {
          out_ << x(r_.frames[i].t) << ',' << y(p.series[k](i)) << ' ';
        }
      }
      out_ << "'/>\n";
      out_ << "<text x='" << kMarginLeft + plot_w_ + 8 << "' y='" << top + 14 + 14.0 * static_cast<double>(k)
           << "' font-size='11' fill='" << kColours[k % kColours.size()] << "'>" << escape(p.names[k]) << "</text>\n";
    }
  }

  void labels(double top) {
    const double h = 26.0;
    out_ << "<text x='" << kMarginLeft << "' y='" << top - 6 << "' font-size='13'>ground truth</text>\n";
    const std::size_t n = r_.frames.size();
    std::size_t start = 0;
    for (std::size_t i = 1; i <= n; ++i) {
      if (i < n && r_.labels[i] == r_.labels[start]) continue;
      const double xa = x(r_.frames[start].t), xb = x(r_.frames[i - 1].t);
      out_ << "<rect x='" << xa << "' y='" << top << "' width='" << std::max(0.5, xb - xa) << "' height='" << h
           << "' fill='" << classColour(r_.labels[start]) << "'/>\n";
      start = i;
    }
    out_ << "<rect x='" << kMarginLeft << "' y='" << top << "' width='" << plot_w_ << "' height='" << h
         << "' fill='none' stroke='#888'/>\n";
    double lx = kMarginLeft;
    for (auto c : {std::optional(ContactClass::kTaskContact), std::optional(ContactClass::kControlContact),
                   std::optional(ContactClass::kCollision), std::optional<ContactClass>()}) {
      out_ << "<rect x='" << lx << "' y='" << top + h + 8 << "' width='12' height='12' fill='" << classColour(c)
           << "' stroke='#888'/><text x='" << lx + 16 << "' y='" << top + h + 18 << "' font-size='11'>"
           << (c ? std::string(toString(*c)) : std::string("unlabelled")) << "</text>\n";
      lx += 130.0;
    }
  }

  void timeAxis(double top) {
    const double step = niceStep(t1_ - t0_, 10);
    for (double t = std::ceil(t0_ / step) * step; t <= t1_ + 1e-9; t += step) {
      out_ << "<text x='" << x(t) << "' y='" << top << "' font-size='10' text-anchor='middle'>" << t << "</text>\n";
    }
    out_ << "<text x='" << kMarginLeft + plot_w_ / 2 << "' y='" << top + 16
         << "' font-size='12' text-anchor='middle'>t [s]</text>\n";
  }

  std::ostringstream out_;

 private:
  const Recording& r_;
  const PlotOptions& o_;
  double t0_ = 0.0, t1_ = 1.0, plot_w_ = 0.0;
};

}  // namespace

std::string plotRecordingSvg(const Recording& r, const PlotOptions& o) {
  if (r.frames.empty()) throw InvalidArgument("plot: the recording has no frames");
  if (!(o.width_px > kMarginLeft + kMarginRight + 10.0) || !(o.panel_height_px > 10.0) || o.max_points < 2) {
    throw InvalidArgument("plot: width, panel height or point count too small");
  }
  std::vector<Panel> panels;
  Panel tau{"external joint torques tau_ext [N·m]", {}, {}};
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (!r.channels.tau[j]) continue;
    tau.names.emplace_back(kSensorChannelNames[j]);
    tau.series.emplace_back([&r, j](std::size_t i) { return r.frames[i].tau_ext[j]; });
  }
  Panel force{"wrist force [N]", {}, {}};
  Panel moment{"wrist torque [N·m]", {}, {}};
  for (std::size_t d = 0; d < kWrenchDim; ++d) {
    if (!r.channels.wrench[d]) continue;
    Panel& p = d < 3 ? force : moment;
    p.names.emplace_back(kSensorChannelNames[kJointCount + d]);
    p.series.emplace_back([&r, d](std::size_t i) { return r.frames[i].w[d]; });
  }
  for (Panel* p : {&tau, &force, &moment}) {
    if (!p->series.empty()) panels.push_back(std::move(*p));
  }
  if (!r.contact_force.empty()) {
    panels.push_back({"true contact force [N]", {"contact_force"}, {[&r](std::size_t i) { return r.contact_force[i]; }}});
  }
  const bool has_labels = !r.labels.empty();
  const double height = 40.0 + static_cast<double>(panels.size()) * (o.panel_height_px + kGap) +
                        (has_labels ? 80.0 : 0.0) + 40.0;
  SvgWriter w(r, o);
  w.out_ << "<?xml version='1.0' encoding='UTF-8'?>\n<svg xmlns='http://www.w3.org/2000/svg' width='" << o.width_px
         << "' height='" << height << "' viewBox='0 0 " << o.width_px << ' ' << height
         << "' font-family='sans-serif'>\n<rect width='100%' height='100%' fill='white'/>\n";
  const std::string title =
      o.title.empty() ? r.meta("task").value_or("recording") + " — " + r.meta("kind").value_or("") : o.title;
  w.out_ << "<text x='" << kMarginLeft << "' y='22' font-size='16' font-weight='bold'>" << escape(title)
         << "</text>\n";
  double top = 50.0;
  for (const Panel& p : panels) {
    w.panel(p, top);
    top += o.panel_height_px + kGap;
  }
  if (has_labels) {
    w.labels(top);
    top += 62.0;
  }
  w.timeAxis(top);
  w.out_ << "</svg>\n";
  return w.out_.str();
}

}  // namespace cep::sim
