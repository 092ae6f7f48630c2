#include "cep/sim/sensing.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace cep::sim {
namespace {

TEST(SensingLowPass, StepResponseIsFirstOrderWithTheCutoffTimeConstant) {
  const double fc = 60.0, dt = 0.001;
  LowPass<kJointCount> lp(fc, dt);
  EXPECT_NEAR(lp.alpha(), 1.0 - std::exp(-2.0 * std::numbers::pi * fc * dt), 1e-15);
  lp.update(Joints{});
  Joints one{};
  one.fill(1.0);
  double y = 0.0;
  const int n = static_cast<int>(std::lround(1.0 / (2.0 * std::numbers::pi * fc) / dt));  // ~ one time constant
  for (int k = 0; k < n; ++k) y = lp.update(one)[3];
  EXPECT_NEAR(y, 1.0 - std::pow(1.0 - lp.alpha(), n), 1e-12);
  EXPECT_NEAR(y, 1.0 - std::exp(-1.0), 0.05);
}

TEST(SensingLowPass, FirstSampleInitialisesAndZeroCutoffPassesThrough) {
  LowPass<kWrenchDim> lp(100.0, 0.001);
  const Wrench x{1, 2, 3, 4, 5, 6};
  EXPECT_EQ(lp.update(x), x);
  LowPass<kWrenchDim> pass(0.0, 0.001);
  pass.update(x);
  const Wrench z{};
  EXPECT_EQ(pass.update(z), z);
}

TEST(SensingPayloadGravity, HangingAndTiltedPayloadGiveWeightAndLeverTorque) {
  const double m = 1.5;
  const Vec3 c{0.01, 0.0, 0.05};
  const std::array<double, 9> identity{1, 0, 0, 0, 1, 0, 0, 0, 1};
  Wrench w = payloadGravityWrench(m, c, identity);
  EXPECT_NEAR(w[2], -m * 9.81, 1e-12);
  EXPECT_NEAR(w[0], 0.0, 1e-12);
  // torque = c x f = (cy fz - cz fy, cz fx - cx fz, cx fy - cy fx)
  EXPECT_NEAR(w[4], -0.01 * -m * 9.81, 1e-12);
  EXPECT_NEAR(w[3], 0.0, 1e-12);
  // Sensor rotated +90° about world x: sensor y points up, so gravity is along -y in the sensor frame.
  const std::array<double, 9> rx{1, 0, 0, 0, 0, -1, 0, 1, 0};
  w = payloadGravityWrench(m, c, rx);
  EXPECT_NEAR(w[1], -m * 9.81, 1e-12);
  EXPECT_NEAR(w[2], 0.0, 1e-12);
  EXPECT_NEAR(w[3], -c[2] * w[1], 1e-12);
}

TEST(SensingQuaternion, MatchesKnownRotationsAndStaysSignContinuous) {
  const double a = 0.7;
  const std::array<double, 9> rz{std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1};
  auto q = continuousQuaternion(rz, {1, 0, 0, 0});
  EXPECT_NEAR(q[0], std::cos(a / 2), 1e-12);
  EXPECT_NEAR(q[3], std::sin(a / 2), 1e-12);
  q = continuousQuaternion(rz, {-1, 0, 0, 0});
  EXPECT_NEAR(q[0], -std::cos(a / 2), 1e-12);  // follows the previous sign
  // 180° about x (trace -1 branch).
  const std::array<double, 9> rx{1, 0, 0, 0, -1, 0, 0, 0, -1};
  q = continuousQuaternion(rx, {0, -1, 0, 0});
  EXPECT_NEAR(q[1], -1.0, 1e-12);
  EXPECT_NEAR(std::hypot(q[0], q[1], q[2]) + 0.0, 1.0, 1e-12);
}

}  // namespace
}  // namespace cep::sim
