#include "cep/trainer/report.hpp"

#include <algorithm>
#include <cctype>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "cep/core/error.hpp"

namespace cep::trainer {
namespace {

// ---------------------------------------------------------------- formatting

/// Fixed-point with `decimals` digits ("n/a" for NaN or infinity). snprintf in the "C" locale
/// (CEP never calls setlocale), so the decimal separator is always '.'.
std::string fixed(double value, int decimals) {
  if (!std::isfinite(value)) return "n/a";
  std::array<char, 64> buf{};
  std::snprintf(buf.data(), buf.size(), "%.*f", decimals, value);
  std::string s = buf.data();
  if (s == "-0" || s.find_first_not_of("-0.") == std::string::npos) s.erase(0, s[0] == '-' ? 1 : 0);
  return s;
}

/// Shortest readable form of an axis or parameter value: up to 4 significant decimals, no trailing zeros.
std::string number(double value) {
  if (!std::isfinite(value)) return "n/a";
  std::array<char, 64> buf{};
  std::snprintf(buf.data(), buf.size(), "%.6g", value);
  std::string s = buf.data();
  return s == "-0" ? "0" : s;
}

/// A coordinate in SVG user units (two decimals are plenty).
std::string px(double value) {
  return fixed(value, 2);
}

/// "97.5 %" for a fraction in [0, 1].
std::string percent(double fraction) {
  if (!std::isfinite(fraction)) return "n/a";
  return fixed(100.0 * fraction, 1) + " %";
}

// ---------------------------------------------------------------- colours

struct Rgb {
  double r, g, b;  ///< [0, 1]
};

/// Viridis, linearly interpolated between nine samples of the matplotlib map. t in [0, 1].
Rgb viridis(double t) {
  static constexpr std::array<std::array<int, 3>, 9> kStops{{{0x44, 0x01, 0x54},
                                                             {0x47, 0x2d, 0x7b},
                                                             {0x3b, 0x52, 0x8b},
                                                             {0x2c, 0x72, 0x8e},
                                                             {0x21, 0x91, 0x8c},
                                                             {0x28, 0xae, 0x80},
                                                             {0x5e, 0xc9, 0x62},
                                                             {0xad, 0xdc, 0x30},
                                                             {0xfd, 0xe7, 0x25}}};
  t = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0);
  const double pos = t * static_cast<double>(kStops.size() - 1);
  const std::size_t i = std::min(kStops.size() - 2, static_cast<std::size_t>(pos));
  const double f = pos - static_cast<double>(i);
  const auto mix = [&](std::size_t c) { return ((1.0 - f) * kStops[i][c] + f * kStops[i + 1][c]) / 255.0; };
  return {mix(0), mix(1), mix(2)};
}

std::string hex(const Rgb& c) {
  const auto byte = [](double v) { return static_cast<unsigned>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0)); };
  std::array<char, 8> buf{};
  std::snprintf(buf.data(), buf.size(), "#%02x%02x%02x", byte(c.r), byte(c.g), byte(c.b));
  return buf.data();
}

/// Dark or light text, whichever reads better on `background` (relative luminance).
const char* textOn(const Rgb& background) {
  const auto lin = [](double v) { return v <= 0.03928 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4); };
  const double lum = 0.2126 * lin(background.r) + 0.7152 * lin(background.g) + 0.0722 * lin(background.b);
  return lum > 0.22 ? "#1a1a1a" : "#ffffff";
}

// ---------------------------------------------------------------- axes

struct Ticks {
  double lo = 0, hi = 1, step = 1;
  std::vector<double> values;
};

/// "Nice" ticks (1, 2, 5 x 10^k) covering [lo, hi] with about `target` intervals; the range is
/// widened to whole steps.
Ticks niceTicks(double lo, double hi, int target) {
  if (!(hi > lo)) {
    const double pad = std::abs(lo) > 0 ? std::abs(lo) * 0.1 : 1.0;
    lo -= pad;
    hi += pad;
  }
  const double raw = (hi - lo) / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = 10.0 * mag;
  for (const double m : {1.0, 2.0, 5.0}) {
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  }
  Ticks t;
  t.step = step;
  t.lo = std::floor(lo / step + 1e-9) * step;
  t.hi = std::ceil(hi / step - 1e-9) * step;
  for (double v = t.lo; v <= t.hi + step * 1e-6; v += step) t.values.push_back(std::abs(v) < step * 1e-9 ? 0.0 : v);
  return t;
}

// ---------------------------------------------------------------- HTML pieces

constexpr const char* kStyle = R"css(
:root { color-scheme: light; }
* { box-sizing: border-box; }
body { margin: 0; background: #f6f7f9; color: #1f2328;
  font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif; }
main { max-width: 1080px; margin: 0 auto; padding: 24px 28px 48px; }
header { background: #1f2937; color: #f9fafb; padding: 22px 28px; }
header h1 { margin: 0 auto; max-width: 1024px; font-size: 1.55rem; font-weight: 600; }
header p { margin: 4px auto 0; max-width: 1024px; color: #cbd5e1; font-size: .9rem; }
section { background: #fff; border: 1px solid #e3e6ea; border-radius: 8px; padding: 16px 22px 20px; margin: 18px 0; }
h2 { font-size: 1.2rem; margin: 0 0 12px; font-weight: 600; }
h3 { font-size: 1rem; margin: 18px 0 8px; font-weight: 600; color: #374151; }
table { border-collapse: collapse; font-variant-numeric: tabular-nums; margin: 4px 0 8px; }
th, td { padding: 5px 10px; border: 1px solid #e5e7eb; text-align: right; white-space: nowrap; }
th { background: #f3f4f6; font-weight: 600; }
th.row, td.key { text-align: left; }
table.kv td.key { color: #4b5563; background: #f9fafb; font-weight: 500; }
table.kv td { text-align: left; white-space: normal; }
table.confusion td.cell { min-width: 76px; }
table.confusion td.diag { font-weight: 600; outline: 2px solid #15803d; outline-offset: -2px; }
td .pct { display: block; font-size: .8rem; color: #374151; }
td.ref, th.ref { background: #fefce8; }
td.ref .delta { display: block; font-size: .8rem; color: #6b7280; }
.corner { font-weight: 400; color: #6b7280; font-size: .8rem; }
.caption { color: #4b5563; font-size: .88rem; margin: 2px 0 10px; }
.charts { display: flex; flex-wrap: wrap; gap: 18px 28px; }
.chart { flex: 0 1 auto; max-width: 100%; }
svg { max-width: 100%; height: auto; font-family: inherit; }
svg text { fill: #1f2328; }
.rankings { display: flex; flex-wrap: wrap; gap: 18px 36px; align-items: flex-start; }
table.ranking td.name { text-align: left; font-family: ui-monospace, "SFMono-Regular", Menlo, Consolas, monospace;
  font-size: .85rem; }
td.bar { width: 220px; padding: 5px 8px; }
.barbox { position: relative; height: 12px; background: #f1f5f9; border-radius: 2px; }
.barbox span { position: absolute; top: 0; left: 0; height: 12px; border-radius: 2px; background: #2c728e; }
.barbox span.neg { background: #d97706; }
p.note { margin: 6px 0; max-width: 78ch; }
footer { color: #6b7280; font-size: .8rem; text-align: center; margin-top: 24px; }
)css";

void keyValueSection(std::string& out, const char* id, const char* heading,
                     const std::vector<std::pair<std::string, std::string>>& rows) {
  if (rows.empty()) return;
  out += "<section id=\"" + std::string(id) + "\">\n<h2>" + heading + "</h2>\n<table class=\"kv\">\n";
  for (const auto& [key, value] : rows) {
    out += "<tr><td class=\"key\">" + escapeHtml(key) + "</td><td>" + escapeHtml(value) + "</td></tr>\n";
  }
  out += "</table>\n</section>\n";
}

void confusionTable(std::string& out, const ConfusionReport& c, std::size_t index) {
  const std::size_t k = c.classes.size();
  if (c.counts.size() != k) {
    throw InvalidArgument("renderReportHtml: confusion " + std::to_string(index) + " has " +
                          std::to_string(c.counts.size()) + " rows of counts for " + std::to_string(k) + " classes");
  }
  for (const auto& row : c.counts) {
    if (row.size() != k) {
      throw InvalidArgument("renderReportHtml: confusion " + std::to_string(index) + " has a row of " +
                            std::to_string(row.size()) + " counts for " + std::to_string(k) + " classes");
    }
  }
  if (!c.reference_diagonal_percent.empty() && c.reference_diagonal_percent.size() != k) {
    throw InvalidArgument("renderReportHtml: confusion " + std::to_string(index) + " has " +
                          std::to_string(c.reference_diagonal_percent.size()) + " reference values for " +
                          std::to_string(k) + " classes");
  }
  const bool has_reference = !c.reference_diagonal_percent.empty();
  const std::string ref_label = c.reference_label.empty() ? "reference" : escapeHtml(c.reference_label);

  if (!c.title.empty()) out += "<h3>" + escapeHtml(c.title) + "</h3>\n";
  out += "<table class=\"confusion\">\n<tr><th class=\"row\"><span class=\"corner\">truth \\ predicted</span></th>";
  for (const auto& name : c.classes) out += "<th>" + escapeHtml(name) + "</th>";
  out += "<th>total</th><th>recall</th>";
  if (has_reference) out += "<th class=\"ref\">" + ref_label + "</th>";
  out += "</tr>\n";

  std::size_t total = 0, correct = 0;
  double recall_sum = 0.0;
  std::size_t recall_rows = 0;
  for (std::size_t t = 0; t < k; ++t) {
    std::size_t row_total = 0;
    for (const std::size_t v : c.counts[t]) row_total += v;
    total += row_total;
    correct += c.counts[t][t];
    out += "<tr><th class=\"row\">" + escapeHtml(c.classes[t]) + "</th>";
    for (std::size_t p = 0; p < k; ++p) {
      const std::size_t v = c.counts[t][p];
      const double frac = row_total > 0 ? static_cast<double>(v) / static_cast<double>(row_total)
                                        : std::numeric_limits<double>::quiet_NaN();
      // Diagonal in green, confusions in red, the tint proportional to the row share.
      const double alpha = std::isfinite(frac) ? 0.08 + 0.55 * frac : 0.0;
      const char* rgb = t == p ? "22, 163, 74" : "220, 38, 38";
      out += "<td class=\"cell" + std::string(t == p ? " diag" : "") + "\" style=\"background: rgba(" + rgb + ", " +
             fixed(v > 0 ? alpha : 0.0, 3) + ")\">" + std::to_string(v) + "<span class=\"pct\">" + percent(frac) +
             "</span></td>";
    }
    const double recall = row_total > 0 ? static_cast<double>(c.counts[t][t]) / static_cast<double>(row_total)
                                        : std::numeric_limits<double>::quiet_NaN();
    if (row_total > 0) {
      recall_sum += recall;
      ++recall_rows;
    }
    out += "<td>" + std::to_string(row_total) + "</td><td><b>" + percent(recall) + "</b></td>";
    if (has_reference) {
      const auto& ref = c.reference_diagonal_percent[t];
      out += "<td class=\"ref\">";
      if (ref && std::isfinite(*ref)) {
        out += fixed(*ref, 1) + " %";
        if (std::isfinite(recall)) {
          const double delta = 100.0 * recall - *ref;
          out += "<span class=\"delta\">" + std::string(delta >= 0 ? "+" : "") + fixed(delta, 1) + " pp</span>";
        }
      } else {
        out += "n/a";
      }
      out += "</td>";
    }
    out += "</tr>\n";
  }
  out += "</table>\n<p class=\"caption\">" + std::to_string(total) + " windows; accuracy " +
         percent(total > 0 ? static_cast<double>(correct) / static_cast<double>(total)
                           : std::numeric_limits<double>::quiet_NaN()) +
         ", mean class recall " +
         percent(recall_rows > 0 ? recall_sum / static_cast<double>(recall_rows)
                                 : std::numeric_limits<double>::quiet_NaN()) +
         ". Cells: count and share of the true class (row %).";
  if (has_reference) out += " Last column: " + ref_label + " diagonal, and the difference in percentage points.";
  out += "</p>\n";
}

void gridHeatMap(std::string& out, const GridReport& g, std::size_t index) {
  const std::size_t rows = g.log2_c.size(), cols = g.log2_gamma.size();
  if (g.accuracy.size() != rows) {
    throw InvalidArgument("renderReportHtml: grid " + std::to_string(index) + " has " +
                          std::to_string(g.accuracy.size()) + " rows of accuracy for " + std::to_string(rows) +
                          " values of log2 C");
  }
  for (const auto& row : g.accuracy) {
    if (row.size() != cols) {
      throw InvalidArgument("renderReportHtml: grid " + std::to_string(index) + " has a row of " +
                            std::to_string(row.size()) + " accuracies for " + std::to_string(cols) +
                            " values of log2 gamma");
    }
  }
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& row : g.accuracy) {
    for (const double a : row) {
      if (std::isfinite(a)) {
        lo = std::min(lo, a);
        hi = std::max(hi, a);
      }
    }
  }
  const bool any = std::isfinite(lo);
  if (!any) lo = 0.0, hi = 1.0;
  if (hi - lo < 1e-9) lo = std::max(0.0, hi - 0.01);
  if (hi - lo < 1e-9) hi = lo + 0.01;

  const double cw = 58, ch = 32;                  // cell size
  const double left = 74, top = 14, bottom = 56;  // margins around the cells
  const double legend_x = left + cw * static_cast<double>(cols) + 26, legend_w = 16;
  const double plot_h = ch * static_cast<double>(rows);
  const double width = legend_x + legend_w + 62, height = top + plot_h + bottom;
  const std::string grad = "cep-grid-scale-" + std::to_string(index);

  if (!g.title.empty()) out += "<h3>" + escapeHtml(g.title) + "</h3>\n";
  out += "<div class=\"chart\"><svg class=\"heatmap\" viewBox=\"0 0 " + px(width) + " " + px(height) + "\" width=\"" +
         px(width) + "\" height=\"" + px(height) + "\" role=\"img\" aria-label=\"" +
         escapeHtml("accuracy over the (log2 C, log2 gamma) grid" + (g.title.empty() ? "" : ": " + g.title)) + "\">\n";
  out += "<defs><linearGradient id=\"" + grad + "\" x1=\"0\" y1=\"1\" x2=\"0\" y2=\"0\">";
  for (int s = 0; s <= 8; ++s) {
    out += "<stop offset=\"" + fixed(s / 8.0, 3) + "\" stop-color=\"" + hex(viridis(s / 8.0)) + "\"/>";
  }
  out += "</linearGradient></defs>\n";
  out += "<g font-size=\"11\" text-anchor=\"middle\" dominant-baseline=\"central\">\n";
  // log2 C grows upwards: row i is drawn at rows - 1 - i.
  for (std::size_t i = 0; i < rows; ++i) {
    const double y = top + ch * static_cast<double>(rows - 1 - i);
    for (std::size_t j = 0; j < cols; ++j) {
      const double x = left + cw * static_cast<double>(j);
      const double a = g.accuracy[i][j];
      if (std::isfinite(a)) {
        const Rgb colour = viridis((a - lo) / (hi - lo));
        out += "<rect x=\"" + px(x) + "\" y=\"" + px(y) + "\" width=\"" + px(cw) + "\" height=\"" + px(ch) +
               "\" fill=\"" + hex(colour) +
               "\" stroke=\"#ffffff\" stroke-width=\"1\"><title>log2 C = " + number(g.log2_c[i]) +
               ", log2 gamma = " + number(g.log2_gamma[j]) + ": " + percent(a) + "</title></rect>";
        out += "<text x=\"" + px(x + cw / 2) + "\" y=\"" + px(y + ch / 2) + "\" style=\"fill: " + textOn(colour) +
               "\">" + fixed(100.0 * a, 1) + "</text>\n";
      } else {
        out += "<rect x=\"" + px(x) + "\" y=\"" + px(y) + "\" width=\"" + px(cw) + "\" height=\"" + px(ch) +
               "\" fill=\"#e5e7eb\" stroke=\"#ffffff\" stroke-width=\"1\"><title>log2 C = " + number(g.log2_c[i]) +
               ", log2 gamma = " + number(g.log2_gamma[j]) + ": not evaluated</title></rect>";
        out += "<text x=\"" + px(x + cw / 2) + "\" y=\"" + px(y + ch / 2) + "\" style=\"fill: #6b7280\">n/a</text>\n";
      }
    }
  }
  out += "</g>\n";
  if (g.best_c < rows && g.best_gamma < cols) {
    const double x = left + cw * static_cast<double>(g.best_gamma);
    const double y = top + ch * static_cast<double>(rows - 1 - g.best_c);
    out += "<rect class=\"chosen\" x=\"" + px(x + 1.5) + "\" y=\"" + px(y + 1.5) + "\" width=\"" + px(cw - 3) +
           "\" height=\"" + px(ch - 3) + "\" fill=\"none\" stroke=\"#ffffff\" stroke-width=\"3\"/>";
    out += "<rect x=\"" + px(x + 0.5) + "\" y=\"" + px(y + 0.5) + "\" width=\"" + px(cw - 1) + "\" height=\"" +
           px(ch - 1) + "\" fill=\"none\" stroke=\"#e11d48\" stroke-width=\"2\"><title>chosen</title></rect>\n";
  }
  // Axes: tick labels are the grid values themselves.
  out += "<g font-size=\"11\" fill=\"#374151\">\n";
  for (std::size_t j = 0; j < cols; ++j) {
    out += "<text x=\"" + px(left + cw * (static_cast<double>(j) + 0.5)) + "\" y=\"" + px(top + plot_h + 15) +
           "\" text-anchor=\"middle\">" + number(g.log2_gamma[j]) + "</text>";
  }
  for (std::size_t i = 0; i < rows; ++i) {
    out += "<text x=\"" + px(left - 8) + "\" y=\"" + px(top + ch * (static_cast<double>(rows - 1 - i) + 0.5)) +
           "\" text-anchor=\"end\" dominant-baseline=\"central\">" + number(g.log2_c[i]) + "</text>";
  }
  out += "\n<text x=\"" + px(left + cw * static_cast<double>(cols) / 2) + "\" y=\"" + px(top + plot_h + 40) +
         "\" text-anchor=\"middle\" font-size=\"12\">log2 \xCE\xB3</text>";
  out += "<text transform=\"translate(" + px(18) + " " + px(top + plot_h / 2) +
         ") rotate(-90)\" text-anchor=\"middle\" font-size=\"12\">log2 C</text>\n</g>\n";
  // Colour legend with min, middle and max.
  out += "<rect x=\"" + px(legend_x) + "\" y=\"" + px(top) + "\" width=\"" + px(legend_w) + "\" height=\"" +
         px(plot_h) + "\" fill=\"url(#" + grad + ")\" stroke=\"#9ca3af\" stroke-width=\"0.5\"/>\n<g font-size=\"10\">";
  for (int s = 0; s <= 2; ++s) {
    const double f = s / 2.0;
    const double y = top + plot_h * (1.0 - f);
    out += "<line x1=\"" + px(legend_x + legend_w) + "\" y1=\"" + px(y) + "\" x2=\"" + px(legend_x + legend_w + 4) +
           "\" y2=\"" + px(y) + "\" stroke=\"#6b7280\"/><text x=\"" + px(legend_x + legend_w + 7) + "\" y=\"" + px(y) +
           "\" dominant-baseline=\"central\">" + percent(lo + f * (hi - lo)) + "</text>";
  }
  out += "</g>\n</svg></div>\n";
  std::string metric = g.metric.empty() ? std::string("accuracy") : g.metric;
  metric[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(metric[0])));
  out += "<p class=\"caption\">" + escapeHtml(metric) + " [%] per (log2 C, log2 \xCE\xB3); outlined: the chosen cell";
  if (g.best_c < rows && g.best_gamma < cols) {
    out += " (log2 C = " + number(g.log2_c[g.best_c]) + ", log2 \xCE\xB3 = " + number(g.log2_gamma[g.best_gamma]) +
           ", " + percent(g.accuracy[g.best_c][g.best_gamma]) + ")";
  }
  out += any ? "." : "; no cell was evaluated.";
  out += " Grey: not evaluated (n/a).</p>\n";
}

void sweepChart(std::string& out, const SweepReport& s, std::size_t index) {
  if (s.accuracy.size() != s.values.size()) {
    throw InvalidArgument("renderReportHtml: sweep " + std::to_string(index) + " has " +
                          std::to_string(s.accuracy.size()) + " accuracies for " + std::to_string(s.values.size()) +
                          " values");
  }
  std::vector<std::pair<double, double>> points;
  for (std::size_t i = 0; i < s.values.size(); ++i) {
    if (std::isfinite(s.values[i]) && std::isfinite(s.accuracy[i])) points.emplace_back(s.values[i], s.accuracy[i]);
  }
  std::stable_sort(points.begin(), points.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  double xlo = std::numeric_limits<double>::infinity(), xhi = -xlo, ylo = xlo, yhi = -xlo;
  for (const auto& [v, a] : points) {
    xlo = std::min(xlo, v);
    xhi = std::max(xhi, v);
    if (std::isfinite(a)) {
      ylo = std::min(ylo, 100.0 * a);
      yhi = std::max(yhi, 100.0 * a);
    }
  }
  if (s.chosen && std::isfinite(*s.chosen)) {
    xlo = std::min(xlo, *s.chosen);
    xhi = std::max(xhi, *s.chosen);
  }
  if (!std::isfinite(xlo)) xlo = 0.0, xhi = 1.0;
  if (!std::isfinite(ylo)) ylo = 0.0, yhi = 100.0;
  const Ticks xt = niceTicks(xlo, xhi, 6);
  Ticks yt = niceTicks(std::max(0.0, ylo - 1.0), std::min(100.0, yhi + 1.0), 5);

  const double width = 520, height = 290, ml = 58, mr = 18, mt = 16, mb = 50;
  const double pw = width - ml - mr, ph = height - mt - mb;
  const auto sx = [&](double v) { return ml + pw * (v - xt.lo) / (xt.hi - xt.lo); };
  const auto sy = [&](double a) { return mt + ph * (1.0 - (a - yt.lo) / (yt.hi - yt.lo)); };

  out += "<div class=\"chart\"><h3>" + escapeHtml(s.parameter.empty() ? "sweep" : s.parameter) + "</h3>\n";
  out += "<svg class=\"sweep\" viewBox=\"0 0 " + px(width) + " " + px(height) + "\" width=\"" + px(width) +
         "\" height=\"" + px(height) + "\" role=\"img\" aria-label=\"" + escapeHtml((s.metric.empty() ? std::string("accuracy") : s.metric) + " against " + s.parameter) +
         "\">\n";
  // Grid lines and ticks.
  out += "<g font-size=\"11\" fill=\"#374151\">\n";
  for (const double v : yt.values) {
    const double y = sy(v);
    out += "<line x1=\"" + px(ml) + "\" y1=\"" + px(y) + "\" x2=\"" + px(ml + pw) + "\" y2=\"" + px(y) +
           "\" stroke=\"#e5e7eb\"/><line x1=\"" + px(ml - 5) + "\" y1=\"" + px(y) + "\" x2=\"" + px(ml) + "\" y2=\"" +
           px(y) + "\" stroke=\"#6b7280\"/><text x=\"" + px(ml - 8) + "\" y=\"" + px(y) +
           "\" text-anchor=\"end\" dominant-baseline=\"central\">" + number(v) + "</text>\n";
  }
  for (const double v : xt.values) {
    const double x = sx(v);
    out += "<line x1=\"" + px(x) + "\" y1=\"" + px(mt + ph) + "\" x2=\"" + px(x) + "\" y2=\"" + px(mt + ph + 5) +
           "\" stroke=\"#6b7280\"/><text x=\"" + px(x) + "\" y=\"" + px(mt + ph + 17) + "\" text-anchor=\"middle\">" +
           number(v) + "</text>\n";
  }
  out += "<line x1=\"" + px(ml) + "\" y1=\"" + px(mt + ph) + "\" x2=\"" + px(ml + pw) + "\" y2=\"" + px(mt + ph) +
         "\" stroke=\"#374151\"/><line x1=\"" + px(ml) + "\" y1=\"" + px(mt) + "\" x2=\"" + px(ml) + "\" y2=\"" +
         px(mt + ph) + "\" stroke=\"#374151\"/>\n";
  out += "<text x=\"" + px(ml + pw / 2) + "\" y=\"" + px(height - 8) + "\" text-anchor=\"middle\" font-size=\"12\">" +
         escapeHtml(s.parameter) + "</text>";
  out += "<text transform=\"translate(" + px(16) + " " + px(mt + ph / 2) +
         ") rotate(-90)\" text-anchor=\"middle\" font-size=\"12\">" + escapeHtml(s.metric.empty() ? std::string("accuracy") : s.metric) + " [%]</text>\n</g>\n";
  // The chosen value.
  if (s.chosen && std::isfinite(*s.chosen)) {
    const double x = sx(*s.chosen);
    out += "<line class=\"chosen\" x1=\"" + px(x) + "\" y1=\"" + px(mt) + "\" x2=\"" + px(x) + "\" y2=\"" +
           px(mt + ph) + "\" stroke=\"#e11d48\" stroke-width=\"1.5\" stroke-dasharray=\"5 4\"/><text x=\"" +
           px(x + (x > ml + pw * 0.75 ? -5 : 5)) + "\" y=\"" + px(mt + 11) + "\" font-size=\"11\" text-anchor=\"" +
           (x > ml + pw * 0.75 ? "end" : "start") + "\" style=\"fill: #e11d48\">chosen: " + number(*s.chosen) +
           "</text>\n";
  }
  // The curve: NaN accuracies break the line.
  std::string path;
  bool pen_down = false;
  for (const auto& [v, a] : points) {
    if (!std::isfinite(a)) {
      pen_down = false;
      continue;
    }
    path += (pen_down ? " L" : " M") + px(sx(v)) + " " + px(sy(100.0 * a));
    pen_down = true;
  }
  if (!path.empty()) {
    out += "<path d=\"" + path.substr(1) + "\" fill=\"none\" stroke=\"#2c728e\" stroke-width=\"2\"/>\n";
  }
  for (const auto& [v, a] : points) {
    if (!std::isfinite(a)) continue;
    out += "<circle cx=\"" + px(sx(v)) + "\" cy=\"" + px(sy(100.0 * a)) +
           "\" r=\"3.5\" fill=\"#ffffff\" stroke=\"#2c728e\" stroke-width=\"2\"><title>" + escapeHtml(s.parameter) +
           " = " + number(v) + ": " + percent(a) + "</title></circle>";
  }
  out += "\n</svg></div>\n";
}

void rankingTable(std::string& out, const RankingReport& r) {
  double scale = 0.0;
  for (const auto& [name, score] : r.features) {
    if (std::isfinite(score)) scale = std::max(scale, std::abs(score));
  }
  out += "<div><h3>" + escapeHtml(r.method.empty() ? "ranking" : r.method) + "</h3>\n<table class=\"ranking\">\n";
  out += "<tr><th>#</th><th class=\"row\">feature</th><th>score</th><th class=\"row\">relative</th></tr>\n";
  for (std::size_t i = 0; i < r.features.size(); ++i) {
    const auto& [name, score] = r.features[i];
    const double frac = scale > 0.0 && std::isfinite(score) ? std::abs(score) / scale : 0.0;
    out += "<tr><td>" + std::to_string(i + 1) + "</td><td class=\"name\">" + escapeHtml(name) + "</td><td>" +
           (std::isfinite(score) ? number(score) : std::string("n/a")) +
           "</td><td class=\"bar\"><div class=\"barbox\"><span" + (score < 0 ? " class=\"neg\"" : "") +
           " style=\"width: " + fixed(100.0 * frac, 1) + "%\"></span></div></td></tr>\n";
  }
  out += "</table></div>\n";
}

}  // namespace

std::string escapeHtml(const std::string& text) {
  std::string out;
  out.reserve(text.size() + text.size() / 8);
  for (const char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string renderReportHtml(const ReportInput& input) {
  std::string out;
  out.reserve(64 * 1024);
  const std::string title = input.title.empty() ? "CEP model report" : input.title;
  out += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  out += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  out += "<title>" + escapeHtml(title) + "</title>\n<style>" + kStyle + "</style>\n</head>\n<body>\n";
  out += "<header><h1>" + escapeHtml(title) + "</h1><p>Contact type classifier &middot; training report</p></header>\n";
  out += "<main>\n";

  keyValueSection(out, "summary", "Summary", input.summary);
  keyValueSection(out, "dataset", "Dataset", input.dataset);

  bool any_confusion = false;
  for (const auto& c : input.confusions) any_confusion = any_confusion || !c.classes.empty();
  if (any_confusion) {
    out += "<section id=\"confusion\">\n<h2>Confusion matrices</h2>\n";
    for (std::size_t i = 0; i < input.confusions.size(); ++i) {
      if (!input.confusions[i].classes.empty()) confusionTable(out, input.confusions[i], i);
    }
    out += "</section>\n";
  }

  bool any_grid = false;
  for (const auto& g : input.grids) any_grid = any_grid || (!g.log2_c.empty() && !g.log2_gamma.empty());
  if (any_grid) {
    out += "<section id=\"grid\">\n<h2>Cross-validation grid</h2>\n";
    for (std::size_t i = 0; i < input.grids.size(); ++i) {
      const auto& g = input.grids[i];
      if (!g.log2_c.empty() && !g.log2_gamma.empty()) gridHeatMap(out, g, i);
    }
    out += "</section>\n";
  }

  bool any_sweep = false;
  for (const auto& s : input.sweeps) any_sweep = any_sweep || !s.values.empty();
  if (any_sweep) {
    out += "<section id=\"sweeps\">\n<h2>Parameter sweeps</h2>\n<div class=\"charts\">\n";
    for (std::size_t i = 0; i < input.sweeps.size(); ++i) {
      if (!input.sweeps[i].values.empty()) sweepChart(out, input.sweeps[i], i);
    }
    out += "</div>\n</section>\n";
  }

  bool any_ranking = false;
  for (const auto& r : input.rankings) any_ranking = any_ranking || !r.features.empty();
  if (any_ranking) {
    out += "<section id=\"rankings\">\n<h2>Feature rankings</h2>\n<div class=\"rankings\">\n";
    for (const auto& r : input.rankings) {
      if (!r.features.empty()) rankingTable(out, r);
    }
    out += "</div>\n</section>\n";
  }

  if (!input.notes.empty()) {
    out += "<section id=\"notes\">\n<h2>Notes</h2>\n";
    for (const auto& note : input.notes) out += "<p class=\"note\">" + escapeHtml(note) + "</p>\n";
    out += "</section>\n";
  }
  out += "<footer>Generated by cep-trainer. Self-contained: no scripts, no external resources.</footer>\n";
  out += "</main>\n</body>\n</html>\n";
  return out;
}

}  // namespace cep::trainer
