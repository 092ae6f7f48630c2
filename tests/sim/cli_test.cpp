// End-to-end tests of the `cep-sim` executable (sim/cli): `run`'s reference role, dummy
// check and contact lines, and `pose` (fk, ik, clearance), on real files.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "cep/io/recording_file.hpp"
#include "cep/sim/arm_geometry.hpp"
#include "cep/sim/kinematics.hpp"
#include "cep/sim/twin.hpp"
#include "support/cli_run.hpp"

namespace cep::sim {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

class SimCli : public testing::Test {
 protected:
  void SetUp() override { dir_ = test::freshTestDir("cep_sim_cli"); }
  void TearDown() override { fs::remove_all(dir_); }

  test::CliRun sim(const std::string& args) { return test::runCli(fs::path(CEP_BIN_DIR) / "cep-sim", args, dir_); }

  fs::path write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p;
  }

  fs::path dir_;
};

std::vector<std::string> linesOf(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// A scenario whose dummy shoulder is `gap_m` from the gripper's surface at the home pose.
std::string dummyScenario(double gap_m) {
  const ArmPoints a = armPoints(kHomeQ, kStylusLengthM);
  const double x = a.gripper[0] + kGripperRadiusM + 0.08 + gap_m;
  std::ostringstream s;
  s.precision(17);
  s << R"({"name": "near", "kind": "collision", "duration_s": 0.3, "dummy": {"enabled": true, "yaw_rad": 1.5708, )"
    << R"("pos_m": [)" << x << ", " << a.gripper[1] << ", " << a.gripper[2] << "]}}";
  return s.str();
}

TEST_F(SimCli, RunOfAReferenceScenarioWritesRoleReferenceMetadata) {
  const fs::path ref = write("ref.json", R"({"name": "press_ref", "task": "press", "kind": "task_contact",
    "role": "reference", "duration_s": 0.4})");
  const test::CliRun r = sim("run " + ref.string() + " --out " + (dir_ / "ref.csv").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Recording rec = io::readRecordingFile(dir_ / "ref.csv");
  EXPECT_TRUE(rec.hasReferenceRole());
  EXPECT_NE(test::slurp(dir_ / "ref.csv").find("# role: reference\n"), std::string::npos);
  // Without the field, no role; with another value, the scenario is refused at /role.
  const fs::path run = write("run.json", R"({"name": "press_01", "task": "press", "duration_s": 0.4})");
  ASSERT_EQ(sim("run " + run.string() + " --out " + (dir_ / "run.csv").string()).exit_code, 0);
  EXPECT_FALSE(io::readRecordingFile(dir_ / "run.csv").meta("role").has_value());
  const fs::path bad = write("bad.json", R"({"role": "baseline"})");
  const test::CliRun b = sim("run " + bad.string() + " --out " + (dir_ / "bad.csv").string());
  EXPECT_EQ(b.exit_code, 2);
  EXPECT_NE(b.err.find("/role: must be \"reference\""), std::string::npos) << b.err;
}

TEST_F(SimCli, RunRefusesADummyThatOverlapsTheArmNamingItAndTheDepth) {
  const fs::path s = write("overlap.json", dummyScenario(-0.02));
  const test::CliRun r = sim("run " + s.string() + " --out " + (dir_ / "o.csv").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("dummy overlaps the arm at t = 0"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("dummy_shoulder_geom"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("20 mm inside gripper"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "o.csv"));
}

TEST_F(SimCli, RunAcceptsADummyThatComesCloseWithoutTouching) {
  const fs::path s = write("near.json", dummyScenario(0.004));
  const test::CliRun r = sim("run " + s.string() + " --out " + (dir_ / "n.csv").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(io::readRecordingFile(dir_ / "n.csv").meta("contacts"), "0");
}

TEST_F(SimCli, RunPrintsWhenEachContactStartsAndEnds) {
  const fs::path out = dir_ / "push.csv";
  const test::CliRun r =
      sim("run " + std::string(CEP_SOURCE_DIR) + "/sim/scenarios/control_push.json --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::vector<std::string> lines = linesOf(r.out);
  const std::vector<ContactEpisode> episodes = contactEpisodes(io::readRecordingFile(out));
  ASSERT_EQ(episodes.size(), 4U);
  ASSERT_EQ(lines.size(), 1 + episodes.size()) << r.out;
  EXPECT_NE(lines[0].find("4 contact events"), std::string::npos);
  const std::regex line(R"(  event (\d+): (\w+), ([0-9.]+) s to ([0-9.]+) s, peak contact force ([0-9.]+) N)");
  for (std::size_t i = 0; i < episodes.size(); ++i) {
    std::smatch m;
    ASSERT_TRUE(std::regex_match(lines[i + 1], m, line)) << lines[i + 1];
    EXPECT_EQ(std::stoi(m[1]), episodes[i].event);
    EXPECT_EQ(m[2], "control_contact");
    EXPECT_NEAR(std::stod(m[3]), episodes[i].start_s, 1e-3);
    EXPECT_NEAR(std::stod(m[4]), episodes[i].end_s, 1e-3);
    EXPECT_NEAR(std::stod(m[5]), episodes[i].peak_force_n, 0.05);
  }
  // The scenario's interactions: a push from 2 s for 1.2 s with a 20 N peak.
  EXPECT_NEAR(episodes[0].start_s, 2.0, 0.01);
  EXPECT_NEAR(episodes[0].end_s, 3.2, 0.01);
  EXPECT_NEAR(episodes[0].peak_force_n, 20.0, 0.01);
}

TEST_F(SimCli, PoseFkGivesTheToolPoseAndJointPositions) {
  const test::CliRun r = sim("pose fk 0.4 -0.7 1.1 1.3 -0.6 0.9 2.0 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  const ArmPoints a = armPoints({0.4, -0.7, 1.1, 1.3, -0.6, 0.9, 2.0}, kStylusLengthM);
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_DOUBLE_EQ(j["tip_m"][k].get<double>(), a.tip[k]);
    EXPECT_DOUBLE_EQ(j["elbow_m"][k].get<double>(), a.link[3][k]);
  }
  const Quat o = toolOrientation(a);
  for (std::size_t k = 0; k < 4; ++k) EXPECT_DOUBLE_EQ(j["orientation_wxyz"][k].get<double>(), o[k]);
  EXPECT_EQ(j["joints_m"].size(), 7U);
  // Readable by default; the tool from a scenario; a joint beyond its limit is refused.
  const test::CliRun text = sim("pose fk 0 0.5 0 1.4 0 1.2415926535897931 0");
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.out.find("tool tip      0.5608 0.0000 0.3370 m"), std::string::npos) << text.out;
  const fs::path roller = write("roller.json", R"({"robot_params": {"tool": {"kind": "roller", "length_m": 0.15}}})");
  const json jr = json::parse(sim("pose fk 0 0 0 0 0 0 0 --json --scenario " + roller.string()).out);
  EXPECT_DOUBLE_EQ(jr["tool_length_m"].get<double>(), 0.15);
  EXPECT_NEAR(jr["tip_m"][2].get<double>(), 0.31 + 0.4 + 0.39 + 0.078 + 0.15, 1e-12);
  const test::CliRun limit = sim("pose fk 0 2.5 0 0 0 0 0");
  EXPECT_EQ(limit.exit_code, 2);
  EXPECT_NE(limit.err.find("joint 2 at 2.5 rad is beyond its limit"), std::string::npos) << limit.err;
  EXPECT_EQ(sim("pose fk 0 1").exit_code, 2);
}

TEST_F(SimCli, PoseIkSolvesAToolPoseAndRefusesUnreachableOnes) {
  const test::CliRun r = sim("pose ik 0.5 0.1 0.2 --quat 0 0 1 0 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  Joints q{};
  for (std::size_t k = 0; k < kJointCount; ++k) q[k] = j["q_rad"][k].get<double>();
  const ArmPoints a = armPoints(q, kStylusLengthM);
  EXPECT_NEAR(a.tip[0], 0.5, 1e-6);
  EXPECT_NEAR(a.tip[1], 0.1, 1e-6);
  EXPECT_NEAR(a.tip[2], 0.2, 1e-6);
  EXPECT_NEAR(a.rot[6][8], -1.0, 1e-9);  // pointing down
  EXPECT_LT(j["position_error_m"].get<double>(), 1e-6);
  EXPECT_LT(j["orientation_error_rad"].get<double>(), 1e-6);
  const test::CliRun text = sim("pose ik 0.5 0.1 0.2");
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.out.find("residual"), std::string::npos);
  EXPECT_NE(text.out.find("(position only)"), std::string::npos);
  const test::CliRun far = sim("pose ik 1.5 0 0.3");
  EXPECT_EQ(far.exit_code, 2);
  EXPECT_NE(far.err.find("out of reach"), std::string::npos) << far.err;
  const test::CliRun behind = sim("pose ik -0.3 0 0.2 --quat 0 0 1 0");
  EXPECT_EQ(behind.exit_code, 2);
  EXPECT_NE(behind.err.find("beyond its limit"), std::string::npos) << behind.err;
}

TEST_F(SimCli, PoseClearanceListsTheDistancesOfBodyPairs) {
  const fs::path s = write("near.json", dummyScenario(0.004));
  const test::CliRun r = sim("pose clearance " + s.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  bool gripper = false, tool = false;
  for (const json& p : j["pairs"]) {
    if (p["arm_body"] == "gripper" && p["world_body"] == "dummy_shoulder") {
      gripper = true;
      EXPECT_NEAR(p["distance_m"].get<double>(), 0.004, 1e-9);
    }
    if (p["arm_body"] == "tool" && p["world_body"] == "table") {
      tool = true;
      EXPECT_NEAR(p["distance_m"].get<double>(), armPoints(kHomeQ, kStylusLengthM).tip[2], 1e-9);
    }
  }
  EXPECT_TRUE(gripper);
  EXPECT_TRUE(tool);
  EXPECT_LE(j["pairs"][0]["distance_m"].get<double>(), j["pairs"][1]["distance_m"].get<double>());
  // The readable list names the closest pair first; an overlapping dummy is marked.
  const fs::path o = write("overlap.json", dummyScenario(-0.01));
  const test::CliRun text = sim("pose clearance " + o.string() + " --t 0");
  ASSERT_EQ(text.exit_code, 0) << text.err;
  const std::vector<std::string> lines = linesOf(text.out);
  ASSERT_GE(lines.size(), 2U);
  EXPECT_TRUE(std::regex_search(lines[1], std::regex(R"(^  gripper +dummy_shoulder +-0\.0100 m  OVERLAP)")))
      << text.out;
}

}  // namespace
}  // namespace cep::sim
