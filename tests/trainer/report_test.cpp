#include "cep/trainer/report.hpp"

#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "cep/core/error.hpp"

namespace cep::trainer {
namespace {

std::size_t countOf(const std::string& haystack, const std::string& needle) {
  std::size_t n = 0;
  for (std::size_t pos = haystack.find(needle); pos != std::string::npos; pos = haystack.find(needle, pos + 1)) ++n;
  return n;
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// A printed NaN ("nan", "-nan", "NaN") as a word of its own, not inside e.g. "dominant-baseline".
bool mentionsNan(const std::string& html) {
  const std::string l = lower(html);
  for (std::size_t pos = l.find("nan"); pos != std::string::npos; pos = l.find("nan", pos + 1)) {
    const bool letter_before = pos > 0 && std::isalpha(static_cast<unsigned char>(l[pos - 1]));
    const bool letter_after = pos + 3 < l.size() && std::isalpha(static_cast<unsigned char>(l[pos + 3]));
    if (!letter_before && !letter_after) return true;
  }
  return false;
}

ConfusionReport sampleConfusion() {
  ConfusionReport c;
  c.title = "10-fold CV, random windows";
  c.classes = {"none", "task_contact", "collision"};
  c.counts = {{390, 8, 2}, {5, 191, 4}, {1, 3, 36}};  // none: 390 / 400 = 97.5 %
  c.reference_diagonal_percent = {99.1, std::nullopt, 88.4};
  c.reference_label =
      "thesis (SPEC \xC2\xA7"
      "8)";
  return c;
}

GridReport sampleGrid() {
  GridReport g;
  g.title = "grouped 10-fold CV, mean class recall";
  g.log2_c = {-1, 1, 3};
  g.log2_gamma = {-7, -5, -3, -1};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  g.accuracy = {{0.71, 0.80, 0.83, nan}, {0.78, 0.90, 0.925, 0.86}, {0.80, 0.91, 0.88, 0.84}};
  g.best_c = 1;
  g.best_gamma = 2;
  return g;
}

ReportInput sampleInput() {
  ReportInput in;
  in.title = "CEP model v3 (tbm)";
  in.summary = {{"version", "3"}, {"method", "TBM"}, {"N", "32"}};
  in.dataset = {{"recordings", "24"}, {"windows none", "400"}};
  in.confusions = {sampleConfusion()};
  in.grids = {sampleGrid()};
  SweepReport s;
  s.parameter = "N [samples]";
  s.values = {8, 16, 32, 64, 128};
  s.accuracy = {0.81, 0.88, 0.93, 0.92, 0.90};
  s.chosen = 32;
  in.sweeps = {s};
  in.rankings = {{"MRMR", {{"F_ext,z rms", 0.41}, {"tau_3 max", 0.22}, {"q_dot_1 std", 0.05}}},
                 {"ReliefF", {{"tau_3 max", 0.031}, {"F_ext,z rms", 0.012}, {"noise", -0.004}}}};
  in.notes = {"Thesis-style CV is optimistic: neighbouring windows overlap."};
  return in;
}

TEST(EscapeHtml, EscapesTheFiveSpecialCharacters) {
  EXPECT_EQ(escapeHtml("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&#39;");
  EXPECT_EQ(escapeHtml("plain text \xCE\xBA"), "plain text \xCE\xBA");
  EXPECT_EQ(escapeHtml("&amp;"), "&amp;amp;");
  EXPECT_EQ(escapeHtml(""), "");
}

TEST(RenderReportHtml, EscapesEveryText) {
  ReportInput in = sampleInput();
  in.title = "<script>alert('x')</script> & \"quoted\"";
  in.summary.push_back({"<b>key</b>", "<script>v</script>"});
  in.confusions[0].classes[1] = "<script>";
  in.sweeps[0].parameter = "<script>p";
  in.rankings[0].features[0].first = "<img src=x>";
  in.notes.push_back("</p><script>n</script>");
  const std::string html = renderReportHtml(in);
  EXPECT_EQ(lower(html).find("<script"), std::string::npos);
  EXPECT_EQ(html.find("<img"), std::string::npos);
  EXPECT_EQ(html.find("<b>key"), std::string::npos);
  EXPECT_NE(html.find("&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt; &amp; &quot;quoted&quot;"), std::string::npos);
  EXPECT_NE(html.find("&lt;img src=x&gt;"), std::string::npos);
  // Title in <title> and in <h1>.
  EXPECT_EQ(countOf(html, "&lt;script&gt;alert"), 2u);
}

TEST(RenderReportHtml, IsAnHtml5DocumentWithoutExternalResources) {
  const std::string html = renderReportHtml(sampleInput());
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(html.find("<meta charset=\"utf-8\">"), std::string::npos);
  EXPECT_NE(html.find("<style>"), std::string::npos);
  EXPECT_NE(html.find("</html>"), std::string::npos);
  const std::string l = lower(html);
  for (const char* forbidden : {"<script", "http:", "https:", "//", "@import", "<link", "<img", "<iframe", "<object",
                                "<embed", "src=", "href="}) {
    EXPECT_EQ(l.find(forbidden), std::string::npos) << forbidden;
  }
  // url(...) only refers to in-document fragments (the legend gradient).
  for (std::size_t pos = l.find("url("); pos != std::string::npos; pos = l.find("url(", pos + 1)) {
    EXPECT_EQ(l.compare(pos, 5, "url(#"), 0) << l.substr(pos, 40);
  }
}

TEST(RenderReportHtml, SvgIsBalanced) {
  const std::string html = renderReportHtml(sampleInput());
  const std::size_t open = countOf(html, "<svg "), close = countOf(html, "</svg>");
  EXPECT_EQ(open, 2u);  // one heat map, one sweep
  EXPECT_EQ(open, close);
  // Every <svg> closes before the next one opens.
  std::size_t pos = 0;
  while ((pos = html.find("<svg ", pos)) != std::string::npos) {
    const std::size_t end = html.find("</svg>", pos);
    ASSERT_NE(end, std::string::npos);
    const std::size_t next = html.find("<svg ", pos + 1);
    EXPECT_TRUE(next == std::string::npos || next > end);
    const std::string svg = html.substr(pos, end - pos);
    EXPECT_EQ(countOf(svg, "<g"), countOf(svg, "</g>")) << "groups balanced";
    EXPECT_EQ(countOf(svg, "<text"), countOf(svg, "</text>"));
    EXPECT_EQ(countOf(svg, "<linearGradient"), countOf(svg, "</linearGradient>"));
    pos = end;
  }
  EXPECT_EQ(countOf(html, "<section"), countOf(html, "</section>"));
  EXPECT_EQ(countOf(html, "<table"), countOf(html, "</table>"));
  EXPECT_EQ(countOf(html, "<tr>"), countOf(html, "</tr>"));
}

TEST(RenderReportHtml, SectionsAppearOnlyWhenNonEmpty) {
  ReportInput empty;
  empty.title = "bare";
  const std::string bare = renderReportHtml(empty);
  for (const char* id : {"summary", "dataset", "confusion", "grid", "sweeps", "rankings", "notes"}) {
    EXPECT_EQ(bare.find("<section id=\"" + std::string(id) + "\""), std::string::npos) << id;
  }
  EXPECT_EQ(bare.find("<svg"), std::string::npos);
  EXPECT_EQ(bare.find("<table"), std::string::npos);

  const std::string full = renderReportHtml(sampleInput());
  for (const char* id : {"summary", "dataset", "confusion", "grid", "sweeps", "rankings", "notes"}) {
    EXPECT_EQ(countOf(full, "<section id=\"" + std::string(id) + "\""), 1u) << id;
  }

  // One section at a time.
  ReportInput only_notes;
  only_notes.notes = {"just a note"};
  const std::string n = renderReportHtml(only_notes);
  EXPECT_EQ(countOf(n, "<section"), 1u);
  EXPECT_NE(n.find("just a note"), std::string::npos);
  ReportInput only_ranking;
  only_ranking.rankings = {{"ReliefF", {{"a", 0.1}}}, {"MRMR", {}}};
  const std::string r = renderReportHtml(only_ranking);
  EXPECT_EQ(countOf(r, "<section"), 1u);
  EXPECT_NE(r.find("ReliefF"), std::string::npos);
  EXPECT_EQ(r.find("MRMR"), std::string::npos) << "an empty ranking is left out";
  ReportInput empty_parts;
  empty_parts.grids = {GridReport{}};
  empty_parts.sweeps = {SweepReport{}};
  empty_parts.confusions = {ConfusionReport{}};
  EXPECT_EQ(renderReportHtml(empty_parts).find("<section"), std::string::npos);
}

TEST(RenderReportHtml, ConfusionShowsCountsRowPercentagesAndReference) {
  const std::string html = renderReportHtml(sampleInput());
  EXPECT_NE(html.find("10-fold CV, random windows"), std::string::npos);
  EXPECT_NE(html.find(">390<"), std::string::npos);
  EXPECT_NE(html.find("97.5 %"), std::string::npos);  // 390 / 400
  EXPECT_NE(html.find("95.5 %"), std::string::npos);  // 191 / 200
  EXPECT_NE(html.find("90.0 %"), std::string::npos);  // 36 / 40
  EXPECT_NE(html.find("2.5 %"), std::string::npos);   // 1 / 40
  EXPECT_EQ(countOf(html, "class=\"cell diag\""), 3u);
  // Reference diagonal and its label, a missing reference as n/a, the difference in points.
  EXPECT_NE(html.find("thesis (SPEC \xC2\xA7"
                      "8)"),
            std::string::npos);
  EXPECT_NE(html.find("99.1 %"), std::string::npos);
  EXPECT_NE(html.find("88.4 %"), std::string::npos);
  EXPECT_NE(html.find("-1.6 pp"), std::string::npos);  // 97.5 - 99.1
  EXPECT_NE(html.find("+1.6 pp"), std::string::npos);  // 90.0 - 88.4
  EXPECT_NE(html.find("<td class=\"ref\">n/a</td>"), std::string::npos);
  // Overall: 617 / 640.
  EXPECT_NE(html.find("640 windows; accuracy 96.4 %"), std::string::npos);

  ReportInput no_ref;
  no_ref.confusions = {sampleConfusion()};
  no_ref.confusions[0].reference_diagonal_percent.clear();
  const std::string h = renderReportHtml(no_ref);
  EXPECT_EQ(h.find("class=\"ref\""), std::string::npos);
  EXPECT_EQ(h.find("99.1"), std::string::npos);
}

TEST(RenderReportHtml, ConfusionWithAnEmptyRowDoesNotDivideByZero) {
  ReportInput in;
  in.confusions = {sampleConfusion()};
  in.confusions[0].counts[2] = {0, 0, 0};
  const std::string html = renderReportHtml(in);
  EXPECT_FALSE(mentionsNan(html));
  EXPECT_EQ(html.find("n/a %"), std::string::npos);
  EXPECT_EQ(countOf(html, "<span class=\"pct\">n/a</span>"), 3u) << "the row shares of the empty row";
  EXPECT_NE(html.find("<b>n/a</b>"), std::string::npos) << "the recall of the empty row";
}

TEST(RenderReportHtml, GridHeatMapRendersNanAsNotAvailableAndMarksTheChosenCell) {
  const std::string html = renderReportHtml(sampleInput());
  EXPECT_NE(html.find(">n/a</text>"), std::string::npos);
  EXPECT_FALSE(mentionsNan(html));
  EXPECT_EQ(countOf(html, "class=\"chosen\""), 2u);  // the grid cell and the sweep's chosen value
  EXPECT_NE(html.find("(log2 C = 1, log2 \xCE\xB3 = -3, 92.5 %)"), std::string::npos);
  EXPECT_NE(html.find(">92.5</text>"), std::string::npos);
  EXPECT_NE(html.find("<linearGradient id=\"cep-grid-scale-0\""), std::string::npos);
  EXPECT_NE(html.find("fill=\"url(#cep-grid-scale-0)\""), std::string::npos);
  // Legend from the lowest to the highest evaluated accuracy.
  EXPECT_NE(html.find(">71.0 %</text>"), std::string::npos);
  EXPECT_NE(html.find(">92.5 %</text>"), std::string::npos);
  // Viridis ends: darkest for the minimum (0.71), yellow for the maximum (0.925).
  EXPECT_NE(html.find("fill=\"#440154\""), std::string::npos);
  EXPECT_NE(html.find("fill=\"#fde725\""), std::string::npos);

  // An all-NaN grid and an out-of-range choice do not crash.
  ReportInput in;
  GridReport g = sampleGrid();
  for (auto& row : g.accuracy) {
    for (double& a : row) a = std::numeric_limits<double>::quiet_NaN();
  }
  g.best_c = 99;
  in.grids = {g};
  const std::string h = renderReportHtml(in);
  EXPECT_EQ(countOf(h, ">n/a</text>"), 12u);
  EXPECT_EQ(h.find("class=\"chosen\""), std::string::npos);
}

TEST(RenderReportHtml, SweepHasAxesTicksAndTheChosenValue) {
  const std::string html = renderReportHtml(sampleInput());
  const std::size_t start = html.find("<svg class=\"sweep\"");
  ASSERT_NE(start, std::string::npos);
  const std::string svg = html.substr(start, html.find("</svg>", start) - start);
  EXPECT_NE(svg.find(">N [samples]</text>"), std::string::npos);
  EXPECT_NE(svg.find(">accuracy [%]</text>"), std::string::npos);
  EXPECT_NE(svg.find(">chosen: 32</text>"), std::string::npos);
  EXPECT_EQ(countOf(svg, "<circle"), 5u);
  EXPECT_NE(svg.find("<path d=\"M"), std::string::npos);
  // Ticks 0, 20, ..., 140 on x; about 5 ticks on y covering 81 .. 93 %.
  for (const char* tick : {">0</text>", ">20</text>", ">140</text>"})
    EXPECT_NE(svg.find(tick), std::string::npos) << tick;
  EXPECT_GE(countOf(svg, "stroke=\"#e5e7eb\""), 4u);
}

TEST(RenderReportHtml, RankingsAreTablesWithBars) {
  const std::string html = renderReportHtml(sampleInput());
  EXPECT_NE(html.find("F_ext,z rms"), std::string::npos);
  EXPECT_NE(html.find(">0.41<"), std::string::npos);
  EXPECT_NE(html.find("style=\"width: 100.0%\""), std::string::npos);  // the best of each ranking
  EXPECT_NE(html.find("style=\"width: 53.7%\""), std::string::npos);   // 0.22 / 0.41
  EXPECT_NE(html.find("<span class=\"neg\""), std::string::npos);      // negative ReliefF weight
}

TEST(RenderReportHtml, RejectsInconsistentShapes) {
  ReportInput in;
  in.confusions = {sampleConfusion()};
  in.confusions[0].counts.pop_back();
  EXPECT_THROW(renderReportHtml(in), InvalidArgument);
  in.confusions = {sampleConfusion()};
  in.confusions[0].reference_diagonal_percent.pop_back();
  EXPECT_THROW(renderReportHtml(in), InvalidArgument);
  in.confusions.clear();
  in.grids = {sampleGrid()};
  in.grids[0].accuracy[1].pop_back();
  EXPECT_THROW(renderReportHtml(in), InvalidArgument);
  in.grids.clear();
  in.sweeps = {SweepReport{"kappa", {1, 2}, {0.5}, std::nullopt}};
  EXPECT_THROW(renderReportHtml(in), InvalidArgument);
}

}  // namespace
}  // namespace cep::trainer
