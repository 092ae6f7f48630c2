#include "cep/core/reaction_policy.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "support/alloc_counter.hpp"

namespace cep {
namespace {

using Tau = std::array<double, kJointCount>;
constexpr ContactClass kNone = ContactClass::kNone;
constexpr ContactClass kTask = ContactClass::kTaskContact;
constexpr ContactClass kControl = ContactClass::kControlContact;
constexpr ContactClass kCollision = ContactClass::kCollision;
constexpr Tau kZeroTau{};
constexpr Tau kPushTau{3.0, 0.0, -4.0, 0.0, 0.0, 0.0, 0.0};  // |tau| = 5 Nm
// Exactly representable sample period, so that hold and tap boundaries fall on exact times.
constexpr double kDt = 1.0 / 64.0;

ReactionCommand continueCmd() { return ReactionCommand{}; }
ReactionCommand stopCmd() {
  ReactionCommand c;
  c.reaction = Reaction::kStop;
  return c;
}
ReactionCommand compliantCmd(double scale) {
  ReactionCommand c;
  c.reaction = Reaction::kCompliant;
  c.stiffness_scale = scale;
  return c;
}
ReactionCommand resumedCmd() {
  ReactionCommand c;
  c.resumed = true;
  return c;
}

/// Feeds `verdict` at frames first..last (inclusive, time = frame * kDt); returns the last command.
ReactionCommand feed(ReactionPolicy& policy, int first, int last, ContactClass verdict, const Tau& tau = kZeroTau) {
  ReactionCommand cmd;
  for (int i = first; i <= last; ++i) cmd = policy.update(i * kDt, verdict, tau);
  return cmd;
}

/// A policy that has just been stopped by a collision at frame 0 and has seen quiet frames 1..4.
ReactionPolicy stoppedAndQuiet(ReactionPolicyConfig config = {}) {
  ReactionPolicy policy(config);
  EXPECT_EQ(policy.update(0.0, kCollision, kPushTau), stopCmd());
  EXPECT_EQ(feed(policy, 1, 4, kNone), stopCmd());
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
  return policy;
}

// ---------------------------------------------------------------- names and configuration

TEST(Reaction, NamesRoundTripAndUnknownNamesAreRejected) {
  for (Reaction r : {Reaction::kContinue, Reaction::kCompliant, Reaction::kStop, Reaction::kRetract}) {
    EXPECT_EQ(parseReaction(toString(r)), r);
  }
  EXPECT_EQ(toString(Reaction::kContinue), "continue");
  EXPECT_EQ(toString(Reaction::kCompliant), "compliant");
  EXPECT_EQ(toString(Reaction::kStop), "stop");
  EXPECT_EQ(toString(Reaction::kRetract), "retract");
  EXPECT_EQ(parseReaction("STOP"), std::nullopt);
  EXPECT_EQ(parseReaction(""), std::nullopt);
  EXPECT_EQ(static_cast<int>(Reaction::kRetract), 3);
}

TEST(PolicyState, HasStableNames) {
  EXPECT_EQ(toString(PolicyState::kNominal), "nominal");
  EXPECT_EQ(toString(PolicyState::kCompliant), "compliant");
  EXPECT_EQ(toString(PolicyState::kRetracting), "retracting");
  EXPECT_EQ(toString(PolicyState::kStopped), "stopped");
}

TEST(ReactionPolicyConfig, DefaultsFollowSpecAndAreValid) {
  const ReactionPolicyConfig config;
  EXPECT_EQ(config.on_collision, Reaction::kStop);
  EXPECT_EQ(config.on_control, Reaction::kCompliant);
  EXPECT_EQ(config.on_task, Reaction::kContinue);
  EXPECT_DOUBLE_EQ(config.tap_max_s, 0.3);  // SPEC §1: a tap is < 0.3 s
  EXPECT_TRUE(config.tap_to_resume);
  EXPECT_NO_THROW(config.validate());
}

TEST(ReactionPolicyConfig, RejectsEachInvalidFieldByName) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    const char* field;
    std::function<void(ReactionPolicyConfig&)> mutate;
  };
  const std::vector<Case> cases = {
      {"on_collision", [](auto& c) { c.on_collision = Reaction::kContinue; }},
      {"on_collision", [](auto& c) { c.on_collision = Reaction::kCompliant; }},
      {"on_control", [](auto& c) { c.on_control = Reaction::kStop; }},
      {"on_control", [](auto& c) { c.on_control = Reaction::kRetract; }},
      {"on_task", [](auto& c) { c.on_task = Reaction::kCompliant; }},
      {"on_task", [](auto& c) { c.on_task = Reaction::kRetract; }},
      {"compliant_stiffness_scale", [](auto& c) { c.compliant_stiffness_scale = 0.0; }},
      {"compliant_stiffness_scale", [](auto& c) { c.compliant_stiffness_scale = 1.5; }},
      {"compliant_stiffness_scale", [nan](auto& c) { c.compliant_stiffness_scale = nan; }},
      {"compliant_hold_s", [](auto& c) { c.compliant_hold_s = -0.1; }},
      {"compliant_hold_s", [inf](auto& c) { c.compliant_hold_s = inf; }},
      {"retract_duration_s", [](auto& c) { c.retract_duration_s = 0.0; }},
      {"retract_duration_s", [nan](auto& c) { c.retract_duration_s = nan; }},
      {"retract_speed_rad_s", [](auto& c) { c.retract_speed_rad_s = -0.1; }},
      {"retract_speed_rad_s", [inf](auto& c) { c.retract_speed_rad_s = inf; }},
      {"retract_min_torque_nm", [](auto& c) { c.retract_min_torque_nm = -1.0; }},
      {"retract_min_torque_nm", [nan](auto& c) { c.retract_min_torque_nm = nan; }},
      {"tap_max_s", [](auto& c) { c.tap_max_s = 0.0; }},
      {"tap_max_s", [inf](auto& c) { c.tap_max_s = inf; }},
      {"tap_min_s", [](auto& c) { c.tap_min_s = -0.01; }},
      {"tap_min_s", [](auto& c) { c.tap_min_s = 0.3; }},  // equal to tap_max_s: no tap could ever qualify
      {"tap_min_s", [nan](auto& c) { c.tap_min_s = nan; }},
  };
  for (const auto& test_case : cases) {
    ReactionPolicyConfig config;
    test_case.mutate(config);
    try {
      config.validate();
      ADD_FAILURE() << "validate() accepted a bad " << test_case.field;
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("ReactionPolicyConfig.") + test_case.field), std::string::npos)
          << e.what();
    }
    EXPECT_THROW(ReactionPolicy{config}, InvalidArgument) << test_case.field;
  }
}

TEST(ReactionPolicyConfig, AcceptsEveryAllowedReactionChoiceAndBoundaryValues) {
  for (Reaction collision : {Reaction::kStop, Reaction::kRetract}) {
    for (Reaction control : {Reaction::kCompliant, Reaction::kContinue}) {
      for (Reaction task : {Reaction::kContinue, Reaction::kStop}) {
        ReactionPolicyConfig config;
        config.on_collision = collision;
        config.on_control = control;
        config.on_task = task;
        config.compliant_stiffness_scale = 1.0;
        config.compliant_hold_s = 0.0;
        config.retract_min_torque_nm = 0.0;
        EXPECT_NO_THROW(config.validate());
        EXPECT_EQ(ReactionPolicy(config).config(), config);
      }
    }
  }
}

// ---------------------------------------------------------------- nominal

TEST(ReactionPolicy, StartsNominalAndContinuesOnNoneAndTaskContact) {
  ReactionPolicy policy;
  EXPECT_EQ(policy.state(), PolicyState::kNominal);
  EXPECT_EQ(policy.update(0.0, kNone, kZeroTau), continueCmd());
  EXPECT_EQ(policy.update(0.002, kTask, kPushTau), continueCmd());
  EXPECT_EQ(policy.state(), PolicyState::kNominal);
}

TEST(ReactionPolicy, StopsOnTaskContactWhenTheCellForbidsIt) {
  ReactionPolicyConfig config;
  config.on_task = Reaction::kStop;
  config.on_collision = Reaction::kRetract;  // a forbidden task contact is a plain stop, never a back-off
  ReactionPolicy policy(config);
  EXPECT_EQ(policy.update(0.0, kNone, kZeroTau), continueCmd());
  EXPECT_EQ(policy.update(0.002, kTask, kPushTau), stopCmd());
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
}

TEST(ReactionPolicy, ControlContactLowersStiffnessToConfiguredScale) {
  ReactionPolicyConfig config;
  config.compliant_stiffness_scale = 0.35;
  ReactionPolicy policy(config);
  EXPECT_EQ(policy.update(0.0, kControl, kPushTau), compliantCmd(0.35));
  EXPECT_EQ(policy.state(), PolicyState::kCompliant);
}

TEST(ReactionPolicy, ControlContactContinuesWhenComplianceIsDisabled) {
  ReactionPolicyConfig config;
  config.on_control = Reaction::kContinue;
  ReactionPolicy policy(config);
  EXPECT_EQ(feed(policy, 0, 100, kControl, kPushTau), continueCmd());
  EXPECT_EQ(policy.state(), PolicyState::kNominal);
}

// ---------------------------------------------------------------- compliant

TEST(ReactionPolicy, StaysCompliantWhileControlVerdictsContinue) {
  ReactionPolicyConfig config;
  config.compliant_hold_s = 0.5;
  ReactionPolicy policy(config);
  // 2 s of control contact, far longer than the hold time: compliant throughout.
  for (int i = 0; i <= 128; ++i) {
    ASSERT_EQ(policy.update(i * kDt, kControl, kPushTau), compliantCmd(0.2)) << "frame " << i;
  }
}

TEST(ReactionPolicy, ReturnsToNominalExactlyHoldTimeAfterLastControlVerdict) {
  ReactionPolicyConfig config;
  config.compliant_hold_s = 0.5;  // 32 frames of 1/64 s
  ReactionPolicy policy(config);
  feed(policy, 0, 64, kControl, kPushTau);  // last control verdict at t = 1.0 s
  EXPECT_EQ(feed(policy, 65, 95, kNone), compliantCmd(0.2));  // t = 1.484375 s: 0.484 s after it
  EXPECT_EQ(policy.state(), PolicyState::kCompliant);
  EXPECT_EQ(policy.update(96 * kDt, kNone, kZeroTau), continueCmd());  // t = 1.5 s: hold has elapsed
  EXPECT_EQ(policy.state(), PolicyState::kNominal);
}

TEST(ReactionPolicy, ControlVerdictDuringHoldRestartsIt) {
  ReactionPolicy policy;  // hold 0.5 s
  feed(policy, 0, 10, kControl);
  feed(policy, 11, 30, kNone);                    // 20 frames < 32 frames of hold
  EXPECT_EQ(policy.update(31 * kDt, kControl, kZeroTau), compliantCmd(0.2));
  EXPECT_EQ(feed(policy, 32, 62, kNone), compliantCmd(0.2));  // 31 frames after frame 31
  EXPECT_EQ(policy.update(63 * kDt, kNone, kZeroTau), continueCmd());  // 32 frames = 0.5 s after frame 31
}

TEST(ReactionPolicy, TaskContactDuringHoldDoesNotExtendIt) {
  ReactionPolicy policy;  // hold 0.5 s, on_task continue
  feed(policy, 0, 0, kControl);
  EXPECT_EQ(feed(policy, 1, 31, kTask), compliantCmd(0.2));
  EXPECT_EQ(policy.update(32 * kDt, kTask, kZeroTau), continueCmd());
  EXPECT_EQ(policy.state(), PolicyState::kNominal);
}

TEST(ReactionPolicy, ZeroHoldResumesNominalStiffnessOnFirstNonControlVerdict) {
  ReactionPolicyConfig config;
  config.compliant_hold_s = 0.0;
  ReactionPolicy policy(config);
  EXPECT_EQ(policy.update(0.0, kControl, kZeroTau), compliantCmd(0.2));
  EXPECT_EQ(policy.update(kDt, kNone, kZeroTau), continueCmd());
}

TEST(ReactionPolicy, CollisionWhileCompliantStops) {
  ReactionPolicy policy;
  feed(policy, 0, 10, kControl);
  EXPECT_EQ(policy.update(11 * kDt, kCollision, kPushTau), stopCmd());
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
}

TEST(ReactionPolicy, CollisionDuringComplianceHoldRetractsWhenConfigured) {
  ReactionPolicyConfig config;
  config.on_collision = Reaction::kRetract;
  ReactionPolicy policy(config);
  feed(policy, 0, 10, kControl);
  feed(policy, 11, 15, kNone);
  ASSERT_EQ(policy.state(), PolicyState::kCompliant);
  const ReactionCommand cmd = policy.update(16 * kDt, kCollision, kPushTau);
  EXPECT_EQ(cmd.reaction, Reaction::kRetract);
  EXPECT_DOUBLE_EQ(cmd.stiffness_scale, 1.0);  // the back-off runs at nominal stiffness, not compliant
  EXPECT_EQ(policy.state(), PolicyState::kRetracting);
}

TEST(ReactionPolicy, ForbiddenTaskContactWhileCompliantStops) {
  ReactionPolicyConfig config;
  config.on_task = Reaction::kStop;
  ReactionPolicy policy(config);
  feed(policy, 0, 3, kControl);
  EXPECT_EQ(policy.update(4 * kDt, kTask, kZeroTau), stopCmd());
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
}

// ---------------------------------------------------------------- stop and retract

TEST(ReactionPolicy, CollisionStopsAndEveryLaterVerdictKeepsItStopped) {
  ReactionPolicy policy;
  feed(policy, 0, 10, kNone);
  EXPECT_EQ(policy.update(11 * kDt, kCollision, kPushTau), stopCmd());
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
  int frame = 12;
  for (ContactClass v : {kCollision, kNone, kTask, kCollision, kTask, kNone}) {
    for (int k = 0; k < 40; ++k, ++frame) {
      ASSERT_EQ(policy.update(frame * kDt, v, kPushTau), stopCmd()) << toString(v) << " at frame " << frame;
    }
  }
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
}

TEST(ReactionPolicy, RetractsAlongExternalTorqueForConfiguredDurationThenHolds) {
  ReactionPolicyConfig config;
  config.on_collision = Reaction::kRetract;
  config.retract_duration_s = 0.25;  // 16 frames
  config.retract_speed_rad_s = 0.15;
  ReactionPolicy policy(config);
  feed(policy, 0, 9, kNone);
  const ReactionCommand first = policy.update(10 * kDt, kCollision, kPushTau);
  EXPECT_EQ(policy.state(), PolicyState::kRetracting);
  ASSERT_EQ(first.reaction, Reaction::kRetract);
  EXPECT_DOUBLE_EQ(first.retract_speed_rad_s, 0.15);
  EXPECT_DOUBLE_EQ(first.stiffness_scale, 1.0);
  EXPECT_FALSE(first.resumed);
  // Direction is tau_ext / |tau_ext| = (3, 0, -4, 0...) / 5.
  const Tau expected{0.6, 0.0, -0.8, 0.0, 0.0, 0.0, 0.0};
  double norm_sq = 0.0, dot = 0.0;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    EXPECT_NEAR(first.retract_direction[j], expected[j], 1e-15) << "joint " << j;
    norm_sq += first.retract_direction[j] * first.retract_direction[j];
    dot += first.retract_direction[j] * kPushTau[j];
  }
  EXPECT_NEAR(norm_sq, 1.0, 1e-15);
  EXPECT_NEAR(dot, 5.0, 1e-14);  // parallel to tau_ext, same sense: yields to the contact
  // The direction is latched: later torques and verdicts (the contact is being relieved) do not change it.
  const Tau relieved{0.1, -0.2, 0.0, 0.0, 0.0, 0.0, 0.05};
  int frame = 11;
  for (ContactClass v : {kCollision, kNone, kControl, kTask}) {
    for (int k = 0; k < 3; ++k, ++frame) {
      ASSERT_EQ(policy.update(frame * kDt, v, relieved), first) << "frame " << frame;
    }
  }
  EXPECT_EQ(feed(policy, frame, 25, kNone, relieved), first);  // t = 25/64: 15 frames after the collision
  EXPECT_EQ(policy.update(26 * kDt, kNone, relieved), stopCmd());  // 16 frames = 0.25 s after it
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
  EXPECT_EQ(feed(policy, 27, 60, kCollision, kPushTau), stopCmd());  // a new collision verdict does not retract again
}

TEST(ReactionPolicy, CollisionVerdictsDuringBackOffDoNotExtendIt) {
  ReactionPolicyConfig config;
  config.on_collision = Reaction::kRetract;
  config.retract_duration_s = 0.125;  // 8 frames
  ReactionPolicy policy(config);
  policy.update(0.0, kCollision, kPushTau);
  EXPECT_EQ(feed(policy, 1, 7, kCollision, kPushTau).reaction, Reaction::kRetract);
  EXPECT_EQ(policy.update(8 * kDt, kCollision, kPushTau), stopCmd());
}

TEST(ReactionPolicy, RetractFallsBackToPlainStopWhenExternalTorqueIsTooSmall) {
  ReactionPolicyConfig config;
  config.on_collision = Reaction::kRetract;
  config.retract_min_torque_nm = 0.5;
  {
    ReactionPolicy policy(config);
    const Tau weak{0.3, 0.0, 0.0, 0.0, 0.0, 0.0, -0.3};  // |tau| = 0.424 Nm
    EXPECT_EQ(policy.update(0.0, kCollision, weak), stopCmd());
    EXPECT_EQ(policy.state(), PolicyState::kStopped);
  }
  {
    ReactionPolicy policy(config);
    const Tau just_enough{0.3, 0.0, 0.0, 0.0, 0.0, 0.0, -0.4};  // |tau| = 0.5 Nm
    EXPECT_EQ(policy.update(0.0, kCollision, just_enough).reaction, Reaction::kRetract);
  }
  config.retract_min_torque_nm = 0.0;
  {
    ReactionPolicy policy(config);  // zero torque has no direction even with no minimum
    EXPECT_EQ(policy.update(0.0, kCollision, kZeroTau), stopCmd());
  }
}

TEST(ReactionPolicy, RetractDirectionIsUnitForExtremeTorqueMagnitudes) {
  ReactionPolicyConfig config;
  config.on_collision = Reaction::kRetract;
  config.retract_min_torque_nm = 0.0;
  for (double scale : {1e-300, 1e-160, 1.0, 1e160, 1e300}) {
    ReactionPolicy policy(config);
    const Tau tau{scale, -scale, 0.0, 0.0, scale, 0.0, 0.0};  // direction (1, -1, 0, 0, 1, 0, 0) / sqrt(3)
    const ReactionCommand cmd = policy.update(0.0, kCollision, tau);
    ASSERT_EQ(cmd.reaction, Reaction::kRetract) << scale;
    const double c = 1.0 / std::sqrt(3.0);
    const Tau expected{c, -c, 0.0, 0.0, c, 0.0, 0.0};
    for (std::size_t j = 0; j < kJointCount; ++j) EXPECT_NEAR(cmd.retract_direction[j], expected[j], 1e-15) << scale;
  }
}

// ---------------------------------------------------------------- tap to resume

TEST(ReactionPolicy, HoldStopsUntilATapThatFollowsAQuietVerdictOrAReset) {
  ReactionPolicy policy;
  feed(policy, 0, 3, kNone);
  policy.hold();
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
  // A control run right away is not a tap: a quiet verdict must come first.
  EXPECT_EQ(feed(policy, 4, 8, kControl), stopCmd());
  EXPECT_EQ(feed(policy, 9, 9, kNone), stopCmd());
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
  // Quiet seen: a short control run then a quiet verdict is a tap and resumes.
  EXPECT_EQ(feed(policy, 10, 13, kControl), stopCmd());
  EXPECT_EQ(policy.update(14 * kDt, kNone, kZeroTau), resumedCmd());
  EXPECT_EQ(policy.state(), PolicyState::kNominal);
  // An operator's reset releases a hold at once.
  policy.hold();
  EXPECT_EQ(policy.update(15 * kDt, kNone, kZeroTau), stopCmd());
  policy.reset();
  EXPECT_EQ(policy.update(16 * kDt, kNone, kZeroTau), continueCmd());
}

TEST(ReactionPolicy, ShortTapWhileStoppedResumesTheTask) {
  ReactionPolicy policy = stoppedAndQuiet();
  EXPECT_EQ(feed(policy, 5, 10, kControl, kPushTau), stopCmd());  // a stopped robot is never made compliant
  EXPECT_EQ(policy.update(11 * kDt, kNone, kZeroTau), resumedCmd());  // run of 6/64 s = 0.094 s < 0.3 s
  EXPECT_EQ(policy.state(), PolicyState::kNominal);
  EXPECT_EQ(policy.update(12 * kDt, kNone, kZeroTau), continueCmd());  // resumed only on that one update
  EXPECT_EQ(policy.update(13 * kDt, kControl, kZeroTau), compliantCmd(0.2));  // and reacts normally again
}

TEST(ReactionPolicy, TapEndedByTaskContactVerdictAlsoResumes) {
  ReactionPolicy policy = stoppedAndQuiet();
  feed(policy, 5, 8, kControl);
  EXPECT_EQ(policy.update(9 * kDt, kTask, kZeroTau), resumedCmd());
}

TEST(ReactionPolicy, LongControlContactWhileStoppedDoesNotResume) {
  ReactionPolicy policy = stoppedAndQuiet();
  EXPECT_EQ(feed(policy, 5, 68, kControl, kPushTau), stopCmd());  // 1 s push
  EXPECT_EQ(policy.update(69 * kDt, kNone, kZeroTau), stopCmd());
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
  // A proper tap afterwards still works.
  feed(policy, 70, 74, kControl);
  EXPECT_EQ(policy.update(75 * kDt, kNone, kZeroTau), resumedCmd());
}

TEST(ReactionPolicy, TapLengthMustBeBelowTapMaxAndAtLeastTapMin) {
  ReactionPolicyConfig config;
  config.tap_max_s = 0.25;    // 16 frames
  config.tap_min_s = 0.0625;  // 4 frames
  struct Case {
    int control_frames;
    bool resumes;
  };
  for (const Case& c : {Case{3, false}, Case{4, true}, Case{15, true}, Case{16, false}}) {
    ReactionPolicy policy = stoppedAndQuiet(config);
    feed(policy, 5, 4 + c.control_frames, kControl);
    const ReactionCommand cmd = policy.update((5 + c.control_frames) * kDt, kNone, kZeroTau);
    EXPECT_EQ(cmd.resumed, c.resumes) << c.control_frames << " control frames";
    EXPECT_EQ(cmd.reaction, c.resumes ? Reaction::kContinue : Reaction::kStop) << c.control_frames;
  }
}

TEST(ReactionPolicy, ControlVerdictsRightAfterTheStoppingCollisionAreNotATap) {
  // The tail of a collision often looks like a control contact to the classifier; it must not resume.
  ReactionPolicy policy;
  EXPECT_EQ(policy.update(0.0, kCollision, kPushTau), stopCmd());
  EXPECT_EQ(feed(policy, 1, 5, kControl), stopCmd());
  EXPECT_EQ(policy.update(6 * kDt, kNone, kZeroTau), stopCmd());
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
}

TEST(ReactionPolicy, ControlRunStartingDuringBackOffIsNotATap) {
  ReactionPolicyConfig config;
  config.on_collision = Reaction::kRetract;
  config.retract_duration_s = 0.125;  // 8 frames
  ReactionPolicy policy(config);
  policy.update(0.0, kCollision, kPushTau);
  feed(policy, 1, 6, kNone);
  feed(policy, 7, 10, kControl);  // starts while retracting, continues after the hold began at frame 8
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
  EXPECT_EQ(policy.update(11 * kDt, kNone, kZeroTau), stopCmd());
  // Once stopped and quiet, a tap resumes.
  feed(policy, 12, 14, kControl);
  EXPECT_EQ(policy.update(15 * kDt, kNone, kZeroTau), resumedCmd());
}

TEST(ReactionPolicy, CollisionWhileStoppedCancelsTapInProgress) {
  ReactionPolicy policy = stoppedAndQuiet();
  feed(policy, 5, 6, kControl);
  EXPECT_EQ(policy.update(7 * kDt, kCollision, kPushTau), stopCmd());
  feed(policy, 8, 9, kControl);
  EXPECT_EQ(policy.update(10 * kDt, kNone, kZeroTau), stopCmd());  // control-collision-control run: no tap
  feed(policy, 11, 12, kControl);
  EXPECT_EQ(policy.update(13 * kDt, kNone, kZeroTau), resumedCmd());  // a clean tap after a quiet frame
}

TEST(ReactionPolicy, TapDoesNotResumeWhenTapToResumeIsOffButResetDoes) {
  ReactionPolicyConfig config;
  config.tap_to_resume = false;
  ReactionPolicy policy = stoppedAndQuiet(config);
  feed(policy, 5, 8, kControl);
  EXPECT_EQ(policy.update(9 * kDt, kNone, kZeroTau), stopCmd());
  EXPECT_EQ(policy.state(), PolicyState::kStopped);
  policy.reset();
  EXPECT_EQ(policy.state(), PolicyState::kNominal);
  EXPECT_EQ(policy.update(10 * kDt, kNone, kZeroTau), continueCmd());
}

TEST(ReactionPolicy, TapResumesAfterBackOffHold) {
  ReactionPolicyConfig config;
  config.on_collision = Reaction::kRetract;
  config.retract_duration_s = 0.125;
  ReactionPolicy policy(config);
  policy.update(0.0, kCollision, kPushTau);
  EXPECT_EQ(feed(policy, 1, 20, kNone), stopCmd());
  feed(policy, 21, 25, kControl);
  EXPECT_EQ(policy.update(26 * kDt, kNone, kZeroTau), resumedCmd());
}

TEST(ReactionPolicy, TapResumesAfterForbiddenTaskContactStop) {
  ReactionPolicyConfig config;
  config.on_task = Reaction::kStop;
  ReactionPolicy policy(config);
  EXPECT_EQ(policy.update(0.0, kTask, kPushTau), stopCmd());
  feed(policy, 1, 3, kNone);
  feed(policy, 4, 6, kControl);
  EXPECT_EQ(policy.update(7 * kDt, kNone, kZeroTau), resumedCmd());
}

// ---------------------------------------------------------------- input checks and reset

TEST(ReactionPolicy, RejectsNonFiniteTimeAndTorqueWithoutChangingState) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  ReactionPolicy policy;
  feed(policy, 0, 3, kControl);
  ASSERT_EQ(policy.state(), PolicyState::kCompliant);
  EXPECT_THROW(policy.update(nan, kCollision, kPushTau), InvalidArgument);
  EXPECT_THROW(policy.update(inf, kCollision, kPushTau), InvalidArgument);
  Tau bad = kPushTau;
  bad[4] = nan;
  try {
    policy.update(4 * kDt, kCollision, bad);
    ADD_FAILURE() << "NaN torque accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("tau_ext[4]"), std::string::npos) << e.what();
  }
  bad[4] = -inf;
  EXPECT_THROW(policy.update(4 * kDt, kCollision, bad), InvalidArgument);
  EXPECT_EQ(policy.state(), PolicyState::kCompliant);  // the rejected collision verdicts did not stop it
  EXPECT_EQ(policy.update(4 * kDt, kControl, kPushTau), compliantCmd(0.2));
}

TEST(ReactionPolicy, RejectsTimeGoingBackwardsButAcceptsRepeatedTime) {
  ReactionPolicy policy;
  policy.update(1.0, kNone, kZeroTau);
  EXPECT_NO_THROW(policy.update(1.0, kNone, kZeroTau));
  try {
    policy.update(0.999, kCollision, kPushTau);
    ADD_FAILURE() << "backward time accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("backwards"), std::string::npos) << e.what();
  }
  EXPECT_EQ(policy.state(), PolicyState::kNominal);
  EXPECT_EQ(policy.update(1.002, kNone, kZeroTau), continueCmd());  // the rejected frame did not move time on
}

TEST(ReactionPolicy, ResetForgetsStateAndTime) {
  ReactionPolicyConfig config;
  config.compliant_stiffness_scale = 0.5;
  ReactionPolicy policy(config);
  policy.update(10.0, kCollision, kPushTau);
  ASSERT_EQ(policy.state(), PolicyState::kStopped);
  policy.reset();
  EXPECT_EQ(policy.state(), PolicyState::kNominal);
  EXPECT_EQ(policy.config(), config);
  EXPECT_EQ(policy.update(0.0, kControl, kZeroTau), compliantCmd(0.5));  // earlier t accepted after reset
}

// ---------------------------------------------------------------- cross-check and allocation

double plainNorm(const Tau& v) {
  double s = 0.0;
  for (double x : v) s += x * x;
  return std::sqrt(s);
}

bool quiet(ContactClass v) { return v == kNone || v == kTask; }

/// Independent offline formulation of the policy over a whole verdict sequence, written with
/// look-backs over the history instead of a state machine:
/// - running segment: compliant iff the verdict is control or the last control verdict of the
///   segment is less than compliant_hold_s old; a collision (or forbidden task contact) opens a stop;
/// - stop at index c: retract while t - t_c < retract_duration_s (if allowed and |tau_c| big enough),
///   the hold starts at the first index r after that (r = c for a plain stop);
/// - resume at the first quiet index i with a control run [k, i-1], k - 1 > r, quiet verdict at k - 1,
///   tap_min_s <= t_i - t_k < tap_max_s.
std::vector<ReactionCommand> referenceCommands(const ReactionPolicyConfig& cfg, const std::vector<double>& ts,
                                               const std::vector<ContactClass>& vs, const std::vector<Tau>& taus) {
  const std::size_t n = ts.size();
  std::vector<ReactionCommand> out(n);
  std::size_t i = 0;
  while (i < n) {
    const std::size_t segment_start = i;
    for (; i < n; ++i) {
      if (vs[i] == kCollision || (vs[i] == kTask && cfg.on_task == Reaction::kStop)) break;
      bool compliant = false;
      if (cfg.on_control == Reaction::kCompliant) {
        for (std::size_t j = i + 1; j-- > segment_start;) {
          if (vs[j] == kControl) {
            compliant = j == i || ts[i] - ts[j] < cfg.compliant_hold_s;
            break;
          }
        }
      }
      out[i] = compliant ? compliantCmd(cfg.compliant_stiffness_scale) : continueCmd();
    }
    if (i >= n) break;
    const std::size_t c = i;
    std::size_t r = c;
    out[c] = stopCmd();
    const double norm = plainNorm(taus[c]);
    if (vs[c] == kCollision && cfg.on_collision == Reaction::kRetract && norm > 0.0 &&
        norm >= cfg.retract_min_torque_nm) {
      ReactionCommand retract;
      retract.reaction = Reaction::kRetract;
      retract.retract_speed_rad_s = cfg.retract_speed_rad_s;
      for (std::size_t j = 0; j < kJointCount; ++j) retract.retract_direction[j] = taus[c][j] / norm;
      for (r = c; r < n && ts[r] - ts[c] < cfg.retract_duration_s; ++r) out[r] = retract;
      if (r >= n) break;
      out[r] = stopCmd();
    }
    std::size_t resume = n;
    for (std::size_t k_end = r + 1; cfg.tap_to_resume && k_end < n && resume == n; ++k_end) {
      if (!quiet(vs[k_end])) continue;
      std::size_t k = k_end;
      while (k - 1 > r && vs[k - 1] == kControl) --k;
      if (k == k_end || k - 1 <= r || !quiet(vs[k - 1])) continue;
      const double length = ts[k_end] - ts[k];
      if (length >= cfg.tap_min_s && length < cfg.tap_max_s) resume = k_end;
    }
    for (std::size_t j = r + 1; j < std::min(resume, n); ++j) out[j] = stopCmd();
    if (resume == n) break;
    out[resume] = resumedCmd();
    i = resume + 1;
  }
  return out;
}

struct RandomStream {
  std::vector<double> ts;
  std::vector<ContactClass> vs;
  std::vector<Tau> taus;
};

// Runs of verdicts (2 ms to 0.4 s long) at 500 Hz with occasional repeated timestamps.
RandomStream randomStream(std::uint32_t seed, std::size_t frames) {
  std::mt19937 rng(seed);
  std::discrete_distribution<int> pick_class({40, 20, 30, 10});
  std::uniform_int_distribution<int> run_length(1, 200);
  std::uniform_real_distribution<double> torque(-3.0, 3.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  RandomStream s;
  double t = 0.0;
  while (s.ts.size() < frames) {
    const auto v = static_cast<ContactClass>(pick_class(rng));
    const int len = unit(rng) < 0.5 ? run_length(rng) % 40 + 1 : run_length(rng);
    const double amplitude = unit(rng) < 0.2 ? 0.1 : 1.0;  // sometimes below retract_min_torque_nm
    for (int k = 0; k < len && s.ts.size() < frames; ++k) {
      s.ts.push_back(t);
      s.vs.push_back(v);
      Tau tau;
      for (double& x : tau) x = amplitude * torque(rng);
      s.taus.push_back(tau);
      if (unit(rng) > 0.03) t += 0.002;
    }
  }
  return s;
}

TEST(ReactionPolicy, MatchesIndependentOfflineFormulationOnRandomStreams) {
  std::vector<ReactionPolicyConfig> configs(5);
  configs[1].on_collision = Reaction::kRetract;
  configs[2].on_collision = Reaction::kRetract;
  configs[2].retract_min_torque_nm = 2.0;
  configs[2].compliant_hold_s = 0.0;
  configs[2].tap_min_s = 0.05;
  configs[3].on_task = Reaction::kStop;
  configs[3].on_control = Reaction::kContinue;
  configs[3].tap_max_s = 0.1;
  configs[4].tap_to_resume = false;
  configs[4].compliant_stiffness_scale = 0.7;
  std::size_t resumes = 0, retracts = 0, compliant = 0, stops = 0;
  for (std::size_t ci = 0; ci < configs.size(); ++ci) {
    for (std::uint32_t seed = 1; seed <= 20; ++seed) {
      const RandomStream s = randomStream(seed * 7919 + static_cast<std::uint32_t>(ci), 6000);
      const auto expected = referenceCommands(configs[ci], s.ts, s.vs, s.taus);
      ReactionPolicy policy(configs[ci]);
      for (std::size_t i = 0; i < s.ts.size(); ++i) {
        const ReactionCommand got = policy.update(s.ts[i], s.vs[i], s.taus[i]);
        const ReactionCommand& want = expected[i];
        const auto where = [&] { return "config " + std::to_string(ci) + " seed " + std::to_string(seed) +
                                        " frame " + std::to_string(i); };
        ASSERT_EQ(got.reaction, want.reaction) << where();
        ASSERT_EQ(got.resumed, want.resumed) << where();
        ASSERT_EQ(got.stiffness_scale, want.stiffness_scale) << where();
        ASSERT_EQ(got.retract_speed_rad_s, want.retract_speed_rad_s) << where();
        for (std::size_t j = 0; j < kJointCount; ++j) {
          ASSERT_NEAR(got.retract_direction[j], want.retract_direction[j], 1e-14) << where();
        }
        resumes += got.resumed;
        retracts += got.reaction == Reaction::kRetract;
        compliant += got.reaction == Reaction::kCompliant;
        stops += got.reaction == Reaction::kStop;
      }
    }
  }
  // The streams must exercise every branch for the comparison to mean something.
  EXPECT_GT(resumes, 50u);
  EXPECT_GT(retracts, 500u);
  EXPECT_GT(compliant, 1000u);
  EXPECT_GT(stops, 1000u);
}

TEST(ReactionPolicy, UpdateAllocatesNothing) {
  ReactionPolicyConfig config;
  config.on_collision = Reaction::kRetract;
  const RandomStream s = randomStream(42, 20000);
  ReactionPolicy policy(config);
  std::size_t resumes = 0;
  test::AllocationScope scope;
  for (std::size_t i = 0; i < s.ts.size(); ++i) resumes += policy.update(s.ts[i], s.vs[i], s.taus[i]).resumed;
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_GT(resumes, 0u);  // went through every state
}

}  // namespace
}  // namespace cep
