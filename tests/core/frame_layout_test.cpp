#include "cep/core/frame_layout.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "cep/core/error.hpp"

namespace cep {
namespace {

std::string errorOf(const std::vector<std::string>& columns) {
  try {
    FrameLayout::parse(columns);
  } catch (const InvalidArgument& e) {
    return e.what();
  }
  return "";
}

TEST(FrameLayout, MapsValuesInStreamOrderOntoTheFrameFields) {
  const std::vector<std::string> columns = {"fz", "tau3", "q7", "qw", "qx", "qy", "qz", "px", "py", "pz",
                                            "fx", "fy", "mx", "my", "mz"};
  const FrameLayout layout = FrameLayout::parse(columns);
  EXPECT_EQ(layout.size(), columns.size());
  EXPECT_EQ(layout.columnNames(), columns);
  std::vector<double> values(columns.size());
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = 10.0 + static_cast<double>(i);
  Frame f;
  f.tau_ext[0] = -1.0;  // absent channel: kept
  layout.fill(2.5, values, f);
  EXPECT_EQ(f.t, 2.5);
  EXPECT_EQ(f.w[2], 10.0);
  EXPECT_EQ(f.tau_ext[2], 11.0);
  EXPECT_EQ(f.q[6], 12.0);
  EXPECT_EQ(f.o[0], 13.0);
  EXPECT_EQ(f.o[3], 16.0);
  EXPECT_EQ(f.p[0], 17.0);
  EXPECT_EQ(f.p[2], 19.0);
  EXPECT_EQ(f.w[0], 20.0);
  EXPECT_EQ(f.w[5], 24.0);
  EXPECT_EQ(f.tau_ext[0], -1.0);

  const ChannelSet& c = layout.channels();
  EXPECT_TRUE(c.position);
  EXPECT_TRUE(c.orientation);
  EXPECT_TRUE(c.tau[2]);
  EXPECT_EQ(c.tau.count(), 1U);
  EXPECT_EQ(c.wrench.count(), 6U);
  EXPECT_TRUE(c.joint[6]);
  EXPECT_EQ(c.joint.count(), 1U);
}

TEST(FrameLayout, EveryCanonicalColumnRoundTrips) {
  const std::vector<std::string> all = ChannelSet::all().columnNames();
  const FrameLayout layout = FrameLayout::parse(all);
  EXPECT_EQ(layout.channels(), ChannelSet::all());
  EXPECT_EQ(layout.size(), FrameLayout::kMaxColumns);
}

TEST(FrameLayout, ExtractIsTheInverseOfFillInStreamOrder) {
  const std::vector<std::string> columns = {"q2", "fx", "fy", "fz", "mx", "my", "mz", "tau7", "px", "py", "pz"};
  const FrameLayout layout = FrameLayout::parse(columns);
  Frame f;
  f.q[1] = 0.25;
  f.w = {1, 2, 3, 4, 5, 6};
  f.tau_ext[6] = -7.5;
  f.p = {0.1, 0.2, 0.3};
  std::vector<double> values(layout.size());
  layout.extract(f, values);
  EXPECT_EQ(values, (std::vector<double>{0.25, 1, 2, 3, 4, 5, 6, -7.5, 0.1, 0.2, 0.3}));
  Frame back;
  layout.fill(f.t, values, back);
  std::vector<double> again(layout.size());
  layout.extract(back, again);
  EXPECT_EQ(again, values);

  std::vector<double> short_row(3);
  EXPECT_THROW(layout.extract(f, short_row), InvalidArgument);
}

TEST(FrameLayout, OfAChannelSetIsItsCanonicalColumns) {
  ChannelSet c;
  c.tau.set();
  c.wrench.set();
  const FrameLayout layout = FrameLayout::of(c);
  EXPECT_EQ(layout.columnNames(), c.columnNames());
  EXPECT_EQ(layout.channels(), c);
  EXPECT_EQ(layout.size(), 13U);
}

TEST(FrameLayout, RefusesWhatARecordingHeaderWouldRefuse) {
  EXPECT_NE(errorOf({}).find("no columns"), std::string::npos);
  EXPECT_NE(errorOf({"tau1", "torque"}).find("unknown column 'torque'"), std::string::npos);
  EXPECT_NE(errorOf({"tau1", "tau1"}).find("'tau1' repeated"), std::string::npos);
  EXPECT_NE(errorOf({"px", "py"}).find("px, py, pz must come together"), std::string::npos);
  EXPECT_NE(errorOf({"qw"}).find("qw, qx, qy, qz must come together"), std::string::npos);
  EXPECT_NE(errorOf({"fx", "fy", "fz"}).find("fx, fy, fz, mx, my, mz must come together"), std::string::npos);
  EXPECT_NE(errorOf({"t", "tau1"}).find("unknown column 't'"), std::string::npos);
}

TEST(FrameLayout, FillRefusesAWrongValueCount) {
  const FrameLayout layout = FrameLayout::parse(std::vector<std::string>{"tau1", "tau2"});
  Frame f;
  const std::vector<double> three = {1, 2, 3};
  try {
    layout.fill(0.0, three, f);
    FAIL() << "three values for two columns were accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("3 values, the stream declared 2 columns"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cep
