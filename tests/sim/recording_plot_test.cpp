#include "cep/sim/recording_plot.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "cep/core/error.hpp"

namespace cep::sim {
namespace {

Recording labelledRecording(std::size_t n) {
  Recording r;
  r.channels = ChannelSet::all();
  r.setMeta("task", "press");
  r.setMeta("kind", "task_contact");
  r.frames.resize(n);
  r.labels.assign(n, ContactClass::kNone);
  r.contact_force.assign(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    r.frames[i].t = 0.002 * static_cast<double>(i);
    r.frames[i].tau_ext[1] = std::sin(0.01 * static_cast<double>(i));
    if (i > n / 3 && i < n / 2) {
      r.labels[i] = ContactClass::kTaskContact;
      r.contact_force[i] = 12.5;
    }
  }
  return r;
}

std::size_t count(const std::string& s, const std::string& what) {
  std::size_t c = 0;
  for (auto p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++c;
  return c;
}

TEST(RecordingPlot, DrawsOnePolylinePerChannelAndTheLabelBand) {
  const std::string svg = plotRecordingSvg(labelledRecording(5000));
  EXPECT_EQ(svg.rfind("<?xml", 0), 0u);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  EXPECT_EQ(count(svg, "<polyline"), 7u + 3u + 3u + 1u);  // tau, force, torque, contact force
  EXPECT_NE(svg.find("fill='#8fd18f'"), std::string::npos);  // a task_contact segment
  EXPECT_NE(svg.find("press — task_contact"), std::string::npos);
}

TEST(RecordingPlot, ReducesLongSeriesToTheRequestedPointCount) {
  PlotOptions o;
  o.max_points = 200;
  const std::string svg = plotRecordingSvg(labelledRecording(50000), o);
  const auto start = svg.find("<polyline");
  const auto end = svg.find("'/>", start);
  const std::string first = svg.substr(start, end - start);
  EXPECT_LE(count(first, ","), 200u);
  EXPECT_GE(count(first, ","), 100u);
}

TEST(RecordingPlot, OmitsAbsentChannelsAndEscapesTheTitle) {
  Recording r = labelledRecording(100);
  r.channels.wrench.reset();
  r.labels.clear();
  PlotOptions o;
  o.title = "a<b & c";
  const std::string svg = plotRecordingSvg(r, o);
  EXPECT_EQ(count(svg, "<polyline"), 7u + 1u);
  EXPECT_NE(svg.find("a&lt;b &amp; c"), std::string::npos);
  EXPECT_EQ(svg.find("ground truth"), std::string::npos);
}

TEST(RecordingPlot, RejectsAnEmptyRecording) {
  EXPECT_THROW(plotRecordingSvg(Recording{}), InvalidArgument);
}

TEST(RecordingPlot, CepSimPlotWritesTheSvgOfARecordingFile) {
  const auto out = std::filesystem::temp_directory_path() / ("cep_plot_" + std::to_string(::getpid()) + ".svg");
  const std::string cmd = std::string(CEP_BIN_DIR) + "/cep-sim plot " + CEP_SOURCE_DIR +
                          "/data/samples/test_collision.csv --out " + out.string() + " > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(out);
  std::stringstream svg;
  svg << in.rdbuf();
  EXPECT_NE(svg.str().find("fill='#e57f7f'"), std::string::npos);  // the collision segments
  std::filesystem::remove(out);
  const std::string bad = std::string(CEP_BIN_DIR) + "/cep-sim plot /nonexistent.csv --out /tmp/x.svg 2> /dev/null";
  EXPECT_NE(std::system(bad.c_str()), 0);
}

}  // namespace
}  // namespace cep::sim
