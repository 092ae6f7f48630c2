#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cep/core/error.hpp"
#include "cep/sim/scenario.hpp"

namespace cep::sim {
namespace {

using nlohmann::json;

/// Message of the InvalidArgument thrown by `fn`, or a marker when nothing (or something else) is thrown.
template <typename Fn>
std::string invalidArgumentMessage(Fn&& fn) {
  try {
    fn();
  } catch (const InvalidArgument& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("<other exception: ") + e.what() + ">";
  }
  return "<no exception>";
}

std::filesystem::path scenarioDir() {
  return std::filesystem::path(CEP_SOURCE_DIR) / "sim" / "scenarios";
}

std::vector<std::filesystem::path> exampleFiles() {
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(scenarioDir())) {
    if (entry.path().extension() == ".json") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::string readFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// A valid scenario that exercises every list: three interactions, two boxes, a dummy.
Scenario richScenario() {
  Scenario s;
  s.name = "rich";
  s.kind = RecordingKind::kMixed;
  s.reference = "free_air";
  s.description = "test scenario";
  s.seed = 42;
  s.duration_s = 8.0;
  s.trajectory = {{0.0, kHomeQ}, {2.0, {0.3, 0.6, 0.1, 1.5, -0.2, 1.0, 0.4}}, {4.0, kHomeQ}};
  s.boxes = {{"a", {0.5, 0.1, 0.04}, {0.04, 0.04, 0.04}, 0.3, 0.6},
             {"b", {0.6, -0.1, 0.05}, {0.05, 0.05, 0.05}, 0.9, 0.5}};
  s.dummy.enabled = true;
  s.dummy.mount = DummyMount::kSpring;
  s.interactions.resize(3);
  s.interactions[0].type = InteractionType::kPull;
  s.interactions[1].type = InteractionType::kTap;
  s.interactions[1].duration_s = 0.1;
  s.interactions[1].start_s = 3.0;
  s.interactions[2].type = InteractionType::kGuide;
  s.interactions[2].body = "tool";
  s.interactions[2].start_s = 5.0;
  s.interactions[2].direction = {0.0, 0.6, 0.8};
  return s;
}

TEST(ScenarioJson, DefaultsAreValidAndRoundTrip) {
  const Scenario defaults;
  EXPECT_NO_THROW(validateScenario(defaults));
  EXPECT_EQ(parseScenario(toJson(defaults)), defaults);
}

TEST(ScenarioJson, MissingFieldsTakeDefaults) {
  EXPECT_EQ(parseScenario("{}"), Scenario{});
  const Scenario s = parseScenario(R"({"seed": 7, "sensing": {"q_noise_rad": 0}})");
  Scenario expected;
  expected.seed = 7;
  expected.sensing.q_noise_rad = 0.0;
  EXPECT_EQ(s, expected);
}

TEST(ScenarioJson, RichScenarioRoundTripsExactly) {
  const Scenario s = richScenario();
  ASSERT_NO_THROW(validateScenario(s));
  const Scenario back = parseScenario(toJson(s));
  EXPECT_EQ(back, s);
  // A field changed after parsing makes the comparison fail: operator== looks at it.
  Scenario changed = back;
  changed.interactions[2].turn_rad = 0.5;
  EXPECT_NE(changed, s);
}

TEST(ScenarioJson, AwkwardDoublesRoundTripBitForBit) {
  Scenario s = richScenario();
  s.sensing.tau_noise_nm = {0.1 + 0.2, 1.0 / 3.0, 1e-300, 5e-324, 2.2250738585072014e-308, 0.07, 9.999999999999999};
  s.sensing.tau_bias_nm[0] = -0.0;
  s.sensing.ft_force_bias_n = {std::nextafter(1.0, 2.0), -std::nextafter(0.3, 0.0), 12.345678901234567};
  s.seed = std::numeric_limits<std::uint64_t>::max();
  const Scenario back = parseScenario(toJson(s));
  EXPECT_EQ(back, s);
  for (std::size_t j = 0; j < kJointCount; ++j) {
    EXPECT_EQ(std::bit_cast<std::uint64_t>(back.sensing.tau_noise_nm[j]),
              std::bit_cast<std::uint64_t>(s.sensing.tau_noise_nm[j]));
  }
  EXPECT_TRUE(std::signbit(back.sensing.tau_bias_nm[0]));
  EXPECT_EQ(back.seed, std::numeric_limits<std::uint64_t>::max());
}

TEST(ScenarioJson, ToJsonIsDeterministicAndCanonical) {
  const Scenario s = richScenario();
  const std::string a = toJson(s);
  const Scenario copy = s;
  EXPECT_EQ(toJson(copy), a);
  EXPECT_EQ(toJson(parseScenario(a)), a);  // canonical: a fixed point
  // Every field is written, in declaration order.
  const json j = json::parse(a);
  EXPECT_EQ(j.size(), 18u);
  EXPECT_EQ(j["sensing"].size(), 16u);
  EXPECT_EQ(j["dummy"].size(), 8u);
  EXPECT_EQ(j["interactions"][0].size(), 9u);
  EXPECT_LT(a.find("\"name\""), a.find("\"robot\""));
  EXPECT_LT(a.find("\"robot_params\""), a.find("\"controller\""));
  EXPECT_LT(a.find("\"trajectory\""), a.find("\"interactions\""));
  EXPECT_EQ(j["interactions"][1]["type"], "tap");
  EXPECT_EQ(j["dummy"]["mount"], "spring");
  EXPECT_EQ(j["robot_params"]["tool"]["kind"], "stylus");
}

TEST(ScenarioJson, RoleIsEmptyByDefaultAndRoundTripsAsReference) {
  EXPECT_EQ(parseScenario("{}").role, "");
  const Scenario ref = parseScenario(R"({"name": "press_ref", "kind": "task_contact", "role": "reference"})");
  EXPECT_EQ(ref.role, kReferenceRole);
  EXPECT_EQ(ref.kind, RecordingKind::kTaskContact);
  const json j = json::parse(toJson(ref));
  EXPECT_EQ(j["role"], "reference");
  EXPECT_EQ(j["kind"], "task_contact");
  EXPECT_EQ(parseScenario(toJson(ref)), ref);
}

TEST(ScenarioValidate, RefusesAKindOutsideTheEnumAndARoleOtherThanReference) {
  Scenario s;
  s.kind = static_cast<RecordingKind>(9);
  EXPECT_NE(invalidArgumentMessage([&] { validateScenario(s, "gen"); }).find("gen: /kind: must be one of free_air"),
            std::string::npos);
  s = Scenario{};
  s.role = "Reference";
  EXPECT_NE(invalidArgumentMessage([&] { validateScenario(s, "gen"); }).find("gen: /role: must be \"reference\""),
            std::string::npos);
}

TEST(ScenarioJson, NormalisesInteractionDirectionOnLoad) {
  const Scenario s = parseScenario(R"({"interactions": [{"direction": [0, 3, -4]}]})");
  ASSERT_EQ(s.interactions.size(), 1u);
  EXPECT_DOUBLE_EQ(s.interactions[0].direction[0], 0.0);
  EXPECT_DOUBLE_EQ(s.interactions[0].direction[1], 0.6);
  EXPECT_DOUBLE_EQ(s.interactions[0].direction[2], -0.8);
  EXPECT_EQ(parseScenario(toJson(s)), s);
}

TEST(ScenarioFiles, ExamplesExistParseAndRoundTrip) {
  const auto files = exampleFiles();
  std::vector<std::string> names;
  for (const auto& f : files) names.push_back(f.stem().string());
  for (const char* expected : {"free_air", "control_push", "collision_head", "task_press"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
  }
  for (const auto& f : files) {
    SCOPED_TRACE(f.string());
    Scenario s;
    ASSERT_NO_THROW(s = loadScenario(f));
    EXPECT_EQ(s.name, f.stem().string());
    EXPECT_EQ(parseScenario(toJson(s)), s);
    EXPECT_EQ(parseScenario(readFile(f)), s);
    EXPECT_GE(s.trajectory.size(), 2u);
  }
}

TEST(ScenarioFiles, ExamplesHaveTheirKindsInteractionsAndWorld) {
  const Scenario free_air = loadScenario(scenarioDir() / "free_air.json");
  const Scenario push = loadScenario(scenarioDir() / "control_push.json");
  const Scenario head = loadScenario(scenarioDir() / "collision_head.json");
  const Scenario press = loadScenario(scenarioDir() / "task_press.json");
  EXPECT_EQ(free_air.kind, RecordingKind::kFreeAir);
  EXPECT_TRUE(free_air.interactions.empty());
  EXPECT_EQ(push.kind, RecordingKind::kControlContact);
  EXPECT_EQ(push.reference, "free_air");
  EXPECT_EQ(push.trajectory, free_air.trajectory);  // paired with its reference
  EXPECT_EQ(push.interactions.size(), 4u);
  EXPECT_EQ(head.kind, RecordingKind::kCollision);
  EXPECT_TRUE(head.dummy.enabled);
  EXPECT_EQ(press.kind, RecordingKind::kTaskContact);
  EXPECT_EQ(press.robot_params.tool.kind, ToolKind::kStylus);
}

TEST(ScenarioFiles, LoadNamesTheMissingFile) {
  const std::string msg = invalidArgumentMessage([] { loadScenario("/nonexistent/dir/x.json"); });
  EXPECT_NE(msg.find("/nonexistent/dir/x.json: cannot open"), std::string::npos) << msg;
}

TEST(ScenarioFiles, ErrorsFromAFileStartWithItsPath) {
  const auto path = std::filesystem::temp_directory_path() / "cep_scenario_test_bad.json";
  {
    std::ofstream out(path);
    out << R"({"duration_s": -1})";
  }
  const std::string msg = invalidArgumentMessage([&] { loadScenario(path); });
  std::filesystem::remove(path);
  EXPECT_EQ(msg.rfind("cep: " + path.string() + ": /duration_s: must be in (0, 600] s", 0), 0u) << msg;
}

TEST(ScenarioValidate, ChecksScenariosBuiltInCode) {
  Scenario s = richScenario();
  s.interactions[1].peak_n = 500.0;
  const std::string msg = invalidArgumentMessage([&] { validateScenario(s, "gen"); });
  EXPECT_EQ(msg.rfind("cep: gen: /interactions/1/peak_n: must be in [0, 200] N, got 500", 0), 0u) << msg;
}

// ---------------------------------------------------------------------------------------
// Each bad scenario is rejected with its source, JSON pointer and the rule it broke.

struct BadCase {
  std::string name;
  std::function<std::string()> text;  ///< the scenario JSON text
  std::string prefix;                 ///< expected message start after "cep: test: "
  std::string mentions;               ///< a fragment the message must contain (the allowed range or values)
};

std::string richWith(const std::function<void(json&)>& edit) {
  json j = json::parse(toJson(richScenario()));
  edit(j);
  return j.dump();
}

std::vector<BadCase> badCases() {
  using P = json::json_pointer;
  auto set = [](std::string pointer, json value) {
    return [pointer, value] { return richWith([&](json& j) { j[P(pointer)] = value; }); };
  };
  auto raw = [](std::string text) { return [text] { return text; }; };
  return {
      {"MalformedJson", raw("{\n  \"seed\": 1,\n  \"name\": }\n"), "line 3, column 11: malformed JSON", "syntax error"},
      {"TopLevelNotObject", raw("[1, 2]"), "/: must be an object", "array"},
      {"UnknownTopLevelField", raw(R"({"durations_s": 5})"), "/durations_s: unknown field (did you mean 'duration_s'?)",
       "allowed here: name, robot"},
      {"UnknownNestedField", raw(R"({"sensing": {"tau_noise": [0,0,0,0,0,0,0]}})"),
       "/sensing/tau_noise: unknown field (did you mean 'tau_noise_nm'?)", "sample_rate_hz"},
      {"UnknownFieldEscapedInPointer", raw(R"({"table": {"a/b~c": 1}})"), "/table/a~1b~0c: unknown field", "enabled"},
      {"DuplicateKey", raw(R"({"dummy": {"yaw_rad": 1, "yaw_rad": 2}})"), "/dummy/yaw_rad: duplicate key", ""},
      {"DuplicateKeyInArrayElement", raw(R"({"boxes": [{}, {"name": "x", "mass_kg": 1, "mass_kg": 1}]})"),
       "/boxes/1/mass_kg: duplicate key", ""},
      {"NumberGivenAsString", set("/duration_s", "10"), "/duration_s: must be a number", "a string"},
      {"BoolGivenAsNumber", set("/table/enabled", 1), "/table/enabled: must be true or false", "a number"},
      {"JointArrayTooShort", set("/controller/stiffness_nm_per_rad", json::array({1, 2, 3, 4, 5, 6})),
       "/controller/stiffness_nm_per_rad: must be an array of exactly 7 numbers", "got 6 element(s)"},
      {"JointArrayElementNotNumber", set("/trajectory/1/q_rad/3", nullptr), "/trajectory/1/q_rad/3: must be a number",
       "null"},
      {"Vec3TooLong", set("/dummy/pos_m", json::array({1, 2, 3, 4})), "/dummy/pos_m: must be an array of exactly 3",
       "x, y, z"},
      {"PeakForceOutOfRange", set("/interactions/2/peak_n", 250), "/interactions/2/peak_n: must be in [0, 200] N",
       "got 250"},
      {"LinkMassZero", set("/robot_params/link_mass_kg/4", 0), "/robot_params/link_mass_kg/4: must be in (0, 50] kg",
       "got 0"},
      {"StiffnessTooHigh", set("/controller/stiffness_nm_per_rad/0", 20000),
       "/controller/stiffness_nm_per_rad/0: must be in [0, 10000] N·m/rad", ""},
      {"PhysicsRateTooLow", set("/controller/physics_rate_hz", 500),
       "/controller/physics_rate_hz: must be in [1000, 10000] Hz", ""},
      {"SampleRateNotADivisor", set("/sensing/sample_rate_hz", 300),
       "/sensing/sample_rate_hz: /controller/physics_rate_hz", "integer multiple"},
      {"SampleRateAbovePhysicsRate", set("/sensing/sample_rate_hz", 2000),
       "/sensing/sample_rate_hz: must be in (0, 1000] Hz", ""},
      {"NegativeNoise", set("/sensing/tau_noise_nm/2", -0.01), "/sensing/tau_noise_nm/2: must be in [0, 10] N·m", ""},
      {"FilterAboveNyquist", set("/sensing/ft_filter_hz", 600), "/sensing/ft_filter_hz: must be in (0, 500] Hz", ""},
      {"DurationTooLong", set("/duration_s", 601), "/duration_s: must be in (0, 600] s", ""},
      {"SeedNegative", set("/seed", -1), "/seed: must be an integer", "got -1"},
      {"SeedFractional", set("/seed", 1.5), "/seed: must be an integer", "got 1.5"},
      {"KindUnknown", set("/kind", "contact"), "/kind: must be one of free_air, task_contact", "got 'contact'"},
      {"KindNotAString", set("/kind", 3), "/kind: must be one of free_air, task_contact", "collision or mixed, got a number"},
      {"RoleUnknown", set("/role", "ref"), "/role: must be \"reference\"", "or empty, got 'ref'"},
      {"RoleNotAString", set("/role", true), "/role: must be a string", "a boolean"},
      {"ToolKindUnknown", set("/robot_params/tool/kind", "brush"),
       "/robot_params/tool/kind: must be one of none, stylus or roller", "'brush'"},
      {"MountUnknown", set("/dummy/mount", "hinge"), "/dummy/mount: must be one of fixed or spring", ""},
      {"InteractionTypeUnknown", set("/interactions/0/type", "shove"),
       "/interactions/0/type: must be one of push, pull, tap or guide", ""},
      {"BodyUnknown", set("/interactions/0/body", "link8"), "/interactions/0/body: must be one of link1",
       "gripper or tool"},
      {"ToolBodyWithoutTool", set("/robot_params/tool/kind", "none"), "/interactions/2/body: is 'tool'", "none"},
      {"DirectionZero", set("/interactions/1/direction", json::array({0, 0, 0})),
       "/interactions/1/direction: must be a non-zero", ""},
      {"TapTooLong", set("/interactions/1/duration_s", 0.5), "/interactions/1/duration_s: must be in [0.05, 0.2] s",
       ""},
      {"RiseLongerThanHalfDuration", set("/interactions/0/rise_s", 0.6), "/interactions/0/rise_s: must be in (0, 0.5]",
       "half of duration_s"},
      {"RiseZero", set("/interactions/0/rise_s", 0), "/interactions/0/rise_s: must be in (0, ", ""},
      {"InteractionEndsAfterScenario", set("/interactions/2/duration_s", 4),
       "/interactions/2/duration_s: the interaction ends at 9", "/duration_s = 8"},
      {"InteractionStartsAfterEnd", set("/interactions/0/start_s", 8), "/interactions/0/start_s: must be in [0, 8)",
       ""},
      {"GuideTurnTooLarge", set("/interactions/2/turn_rad", 1.0), "/interactions/2/turn_rad: must be in [-0.785",
       "±45°"},
      {"TooFewWaypoints", set("/trajectory", json::array({{{"t_s", 0}, {"q_rad", {0, 0, 0, 0, 0, 0, 0}}}})),
       "/trajectory: needs at least 2 waypoints", "got 1"},
      {"FirstWaypointNotAtZero", set("/trajectory/0/t_s", 0.5),
       "/trajectory/0/t_s: the first waypoint must be at t = 0", ""},
      {"WaypointTimesNotIncreasing", set("/trajectory/2/t_s", 2.0),
       "/trajectory/2/t_s: waypoint times must strictly increase", ""},
      {"WaypointMissingTime", set("/trajectory/1", json{{"q_rad", {0, 0, 0, 0, 0, 0, 0}}}),
       "/trajectory/1/t_s: is required", ""},
      {"Joint2BeyondLimit", set("/trajectory/1/q_rad/1", 2.2), "/trajectory/1/q_rad/1: joint 2 must be in [-2.09",
       "±120°"},
      {"Joint1BeyondLimit", set("/trajectory/2/q_rad/0", -3.0), "/trajectory/2/q_rad/0: joint 1 must be in [-2.96",
       "±170°"},
      {"TrajectoryTooFast", set("/trajectory/1/q_rad/0", 2.9), "/trajectory/1/t_s: joint 1 would reach 2.7",
       "give the segment more time"},
      {"DuplicateBoxName", set("/boxes/1/name", "a"), "/boxes/1/name: duplicate box name 'a'", ""},
      {"BoxNameWithSpace", set("/boxes/0/name", "my box"), "/boxes/0/name: must be 1 to 128 characters", ""},
      {"NameWithSlash", set("/name", "a/b"), "/name: must be 1 to 128 characters", "names files"},
      {"NameStartingWithDot", set("/name", ".hidden"), "/name: must be 1 to 128 characters", "starts with '.'"},
      {"NameStartingWithDash", set("/name", "-rf"), "/name: must be 1 to 128 characters", "starts with '-'"},
      {"NameTooLong", set("/name", std::string(129, 'a')), "/name: must be 1 to 128 characters", "(got 129)"},
      {"NameWithNewlineIsQuotedEscaped", set("/name", "a\nb"), "/name: must be 1 to 128", "got 'a\\nb'"},
      {"BoxNameStartingWithDot", set("/boxes/0/name", ".a"), "/boxes/0/name: must be 1 to 128", "starts with '.'"},
      {"TaskWithNewline", set("/task", "a\nb"), "/task: must be 1 to 128", "got 'a\\nb'"},
      {"TaskWithSpace", set("/task", "pick place"), "/task: must be 1 to 128", "(it keys the task's reference"},
      {"ReferenceOutsideTheNameRule", set("/reference", "../free_air"), "/reference: must be 1 to 128", ""},
      {"ToolTooShortForGripper", set("/robot_params/tool/length_m", 0.05),
       "/robot_params/tool/length_m: must be in (0.1, 0.5] m", ""},
      {"NumberBeyondDoubleRange", raw(R"({"boxes": [{}, {"pos_m": [1, -1e999, 0]}]})"),
       "/boxes/1/pos_m/1: number overflow", "-1e999"},
      {"ListNotArray", set("/boxes", json::object()), "/boxes: must be an array", ""},
      {"NestedNotObject", set("/controller", 3), "/controller: must be an object", ""},
  };
}

class ScenarioRejects : public testing::TestWithParam<BadCase> {};

TEST_P(ScenarioRejects, NamesJsonPathAndRule) {
  const BadCase& c = GetParam();
  const std::string text = c.text();
  const std::string msg = invalidArgumentMessage([&] { parseScenario(text, "test"); });
  EXPECT_EQ(msg.rfind("cep: test: " + c.prefix, 0), 0u) << "message: " << msg << "\ninput: " << text;
  EXPECT_NE(msg.find(c.mentions), std::string::npos) << "message: " << msg;
}

INSTANTIATE_TEST_SUITE_P(Scenario, ScenarioRejects, testing::ValuesIn(badCases()),
                         [](const testing::TestParamInfo<BadCase>& param_info) { return param_info.param.name; });

TEST(ScenarioParse, TheBaseOfTheBadCasesIsValid) {
  EXPECT_NO_THROW(parseScenario(richWith([](json&) {}), "test"));
}

TEST(ScenarioParse, NeverCrashesOnTruncatedText) {
  // Every prefix of a valid file is either valid or rejected with InvalidArgument.
  const std::string text = toJson(richScenario());
  for (std::size_t n = 0; n < text.size(); n += 7) {
    if (text.find_first_not_of(" \n", n) == std::string::npos) continue;  // the whole text but its last newline
    const std::string msg = invalidArgumentMessage([&] { parseScenario(text.substr(0, n), "cut"); });
    EXPECT_EQ(msg.rfind("cep: cut: ", 0), 0u) << n << ": " << msg;
  }
}

}  // namespace
}  // namespace cep::sim
