#include "cep/core/training_set.hpp"

#include <gtest/gtest.h>

#include "cep/core/error.hpp"

namespace cep {
namespace {

Recording recordingOf(std::size_t n, const std::string& kind) {
  Recording r;
  r.channels = ChannelSet::all();
  r.frames.resize(n);
  for (std::size_t i = 0; i < n; ++i) r.frames[i].t = 0.002 * static_cast<double>(i);
  r.setMeta("kind", kind);
  return r;
}

FeatureMatrix rowsNumbered(std::size_t rows, std::size_t first_sample) {
  FeatureMatrix x(rows, 2);
  for (std::size_t i = 0; i < rows; ++i) {
    x(i, 0) = static_cast<double>(first_sample + i);  // the sample the row belongs to
    x(i, 1) = -1.0;
  }
  return x;
}

TEST(TrainingSet, RecordingClassFromKind) {
  EXPECT_EQ(recordingClass(recordingOf(1, "free_air")), ContactClass::kNone);
  EXPECT_EQ(recordingClass(recordingOf(1, "collision")), ContactClass::kCollision);
  EXPECT_EQ(recordingClass(recordingOf(1, "task_contact")), ContactClass::kTaskContact);
  EXPECT_FALSE(recordingClass(recordingOf(1, "mixed")).has_value());
  EXPECT_FALSE(recordingClass(Recording{}).has_value());
  EXPECT_EQ(recordingClass(recordingOf(1, "control_contact")), ContactClass::kControlContact);
  EXPECT_THROW(recordingClass(recordingOf(1, "none")), InvalidArgument);  // a class name, not a SPEC §3 kind
}

TEST(TrainingSet, TaskReferenceIsAReferenceRunWithContactsOfItsOwn) {
  Recording r = recordingOf(1, "task_contact");
  EXPECT_FALSE(isTaskReference(r));  // an execution of the task
  EXPECT_TRUE(referenceHasTaskContacts(r));
  r.setMeta("role", "reference");
  EXPECT_TRUE(isTaskReference(r));
  Recording free = recordingOf(1, "free_air");
  free.setMeta("role", "reference");
  EXPECT_FALSE(isTaskReference(free));  // a free-air reference is free-air data as well
  EXPECT_FALSE(referenceHasTaskContacts(free));
  EXPECT_FALSE(referenceHasTaskContacts(Recording{}));  // no kind: read as free air
}

TEST(TrainingSet, WithoutGroundTruthEventWindowsTakeTheRecordingClass) {
  const Recording r = recordingOf(100, "control_contact");
  const FeatureMatrix x = rowsNumbered(91, 9);  // window N = 10: first row is sample 9
  TrainingSet set;
  const std::vector<ContactEvent> events{{5, 20}, {50, 53}};
  appendEventWindows(set, r, x, 9, events, recordingClass(r), 2, 4);
  // Event 1 clipped to samples 9..19 (stride 2: 9,11,...,19), event 2: 50, 52.
  const std::vector<std::size_t> expected{9, 11, 13, 15, 17, 19, 50, 52};
  ASSERT_EQ(set.sample, expected);
  for (std::size_t i = 0; i < set.size(); ++i) {
    EXPECT_EQ(set.x(i, 0), static_cast<double>(set.sample[i]));  // the right row was taken
    EXPECT_EQ(set.y[i], toId(ContactClass::kControlContact));
    EXPECT_EQ(set.group[i], 4u);
  }
}

TEST(TrainingSet, DetectionsOutsideTrueContactBecomeNone) {
  Recording r = recordingOf(60, "collision");
  r.events.assign(60, 0);
  r.labels.assign(60, ContactClass::kNone);
  for (std::size_t i = 30; i < 50; ++i) {
    r.events[i] = 1;
    r.labels[i] = i < 40 ? std::optional(ContactClass::kCollision) : std::nullopt;  // SPEC §7: only the impact
  }
  const FeatureMatrix x = rowsNumbered(60, 0);
  TrainingSet set;
  const std::vector<ContactEvent> events{{25, 55}};
  appendEventWindows(set, r, x, 0, events, recordingClass(r), 1, 0);
  ASSERT_EQ(set.size(), 30u);
  EXPECT_EQ(set.count(ContactClass::kNone), 10u);       // 25..29 and 50..54
  EXPECT_EQ(set.count(ContactClass::kCollision), 20u);  // labelled and unlabelled parts of the event

  TrainingSet skipped;  // skip_unlabelled_contact: only the labelled impact is trained
  appendEventWindows(skipped, r, x, 0, events, recordingClass(r), 1, 0, true);
  ASSERT_EQ(skipped.size(), 20u);
  EXPECT_EQ(skipped.count(ContactClass::kNone), 10u);
  EXPECT_EQ(skipped.count(ContactClass::kCollision), 10u);
  for (std::size_t i = 0; i < skipped.size(); ++i) {
    if (skipped.y[i] == toId(ContactClass::kCollision)) {
      EXPECT_GE(skipped.sample[i], 30u);
      EXPECT_LT(skipped.sample[i], 40u);
    }
  }
}

TEST(TrainingSet, SkippingUnlabelledContactKeepsRecordingsWithoutLabels) {
  // Without a label column there is nothing to honour: the recording's class still applies.
  const Recording r = recordingOf(40, "control_contact");
  TrainingSet set;
  const std::vector<ContactEvent> events{{10, 20}};
  appendEventWindows(set, r, rowsNumbered(40, 0), 0, events, recordingClass(r), 1, 0, true);
  EXPECT_EQ(set.count(ContactClass::kControlContact), 10u);
}

TEST(TrainingSet, MixedRecordingUsesGroundTruthLabels) {
  Recording r = recordingOf(20, "mixed");
  r.labels.assign(20, ContactClass::kNone);
  r.events.assign(20, 0);
  for (std::size_t i = 5; i < 10; ++i) {
    r.labels[i] = ContactClass::kTaskContact;
    r.events[i] = 1;
  }
  for (std::size_t i = 10; i < 15; ++i) {
    r.labels[i] = ContactClass::kControlContact;
    r.events[i] = 1;
  }
  TrainingSet set;
  const std::vector<ContactEvent> events{{5, 15}};
  appendEventWindows(set, r, rowsNumbered(20, 0), 0, events, recordingClass(r), 1, 0);
  EXPECT_EQ(set.count(ContactClass::kTaskContact), 5u);
  EXPECT_EQ(set.count(ContactClass::kControlContact), 5u);
}

TEST(TrainingSet, ContactHorizonKeepsTheFirstSamplesOfEachContactRun) {
  // A task contact at 5..15 with a hand (control) from 15 to 30 in the same event, then a
  // collision at 32..40 (all labelled): a horizon of 4 samples keeps task 5..8 and control
  // 15..18, and every collision and none window.
  Recording r = recordingOf(45, "mixed");
  r.labels.assign(45, ContactClass::kNone);
  r.events.assign(45, 0);
  auto mark = [&](std::size_t a, std::size_t b, ContactClass c, int id) {
    for (std::size_t i = a; i < b; ++i) {
      r.labels[i] = c;
      r.events[i] = id;
    }
  };
  mark(5, 15, ContactClass::kTaskContact, 1);
  mark(15, 30, ContactClass::kControlContact, 1);
  mark(32, 40, ContactClass::kCollision, 2);
  const std::vector<ContactEvent> events{{2, 31}, {31, 44}};
  TrainingSet all, early;
  appendEventWindows(all, r, rowsNumbered(45, 0), 0, events, recordingClass(r), 1, 0);
  appendEventWindows(early, r, rowsNumbered(45, 0), 0, events, recordingClass(r), 1, 0, false, 4);
  EXPECT_EQ(all.count(ContactClass::kTaskContact), 10u);
  EXPECT_EQ(all.count(ContactClass::kControlContact), 15u);
  EXPECT_EQ(early.count(ContactClass::kTaskContact), 4u);
  EXPECT_EQ(early.count(ContactClass::kControlContact), 4u);
  EXPECT_EQ(early.count(ContactClass::kCollision), all.count(ContactClass::kCollision));
  EXPECT_EQ(early.count(ContactClass::kNone), all.count(ContactClass::kNone));
  for (std::size_t i = 0; i < early.size(); ++i) {
    const std::size_t s = early.sample[i];
    if (early.y[i] == toId(ContactClass::kTaskContact)) {
      EXPECT_TRUE(s >= 5 && s < 9) << s;
    }
    if (early.y[i] == toId(ContactClass::kControlContact)) {
      EXPECT_TRUE(s >= 15 && s < 19) << s;
    }
  }
  // Without ground truth the horizon counts from the detected event's start.
  const Recording plain = recordingOf(40, "control_contact");
  TrainingSet p;
  appendEventWindows(p, plain, rowsNumbered(40, 0), 0, std::vector<ContactEvent>{{10, 30}}, recordingClass(plain), 2, 0,
                     false, 5);
  ASSERT_EQ(p.size(), 3u);  // samples 10, 12, 14
  EXPECT_EQ(p.sample.back(), 14u);
}

TEST(TrainingSet, ContactTailLabelsTheWindowsThatStillHoldAContact) {
  // A tap (control) at 10..13 and a collision at 30..32 followed by its unlabelled rest
  // (32..34), in one detected event 8..45. Without a tail, the windows past a contact are none;
  // with a tail of 5 samples, windows ending at 13..17 still hold the tap and are control, those
  // ending at 34..38 hold the collision's unlabelled rest (labelled as that rest is: the
  // recording's class, or skipped with skip_unlabelled_contact), and the rest stay none.
  Recording r = recordingOf(50, "control_contact");
  r.labels.assign(50, ContactClass::kNone);
  r.events.assign(50, 0);
  for (std::size_t i = 10; i < 13; ++i) {
    r.labels[i] = ContactClass::kControlContact;
    r.events[i] = 1;
  }
  for (std::size_t i = 30; i < 34; ++i) {
    r.labels[i] = i < 32 ? std::optional<ContactClass>(ContactClass::kCollision) : std::nullopt;
    r.events[i] = 2;
  }
  const std::vector<ContactEvent> events{{8, 45}};
  TrainingSet plain, tail, tail_skip;
  appendEventWindows(plain, r, rowsNumbered(50, 0), 0, events, recordingClass(r), 1, 0);
  appendEventWindows(tail, r, rowsNumbered(50, 0), 0, events, recordingClass(r), 1, 0, false, 0, 5);
  appendEventWindows(tail_skip, r, rowsNumbered(50, 0), 0, events, recordingClass(r), 1, 0, true, 0, 5);
  auto labelAt = [](const TrainingSet& t, std::size_t s) -> std::optional<int> {
    for (std::size_t i = 0; i < t.size(); ++i)
      if (t.sample[i] == s) return t.y[i];
    return std::nullopt;
  };
  const int none = toId(ContactClass::kNone), control = toId(ContactClass::kControlContact);
  EXPECT_EQ(plain.count(ContactClass::kControlContact), 5u);  // 10..12 and the rest 32, 33
  EXPECT_EQ(labelAt(plain, 13), none);
  for (std::size_t s = 10; s < 18; ++s) EXPECT_EQ(labelAt(tail, s), control) << s;
  EXPECT_EQ(labelAt(tail, 18), none);  // the tap's last sample (12) is 6 samples back
  EXPECT_EQ(labelAt(tail, 9), none);   // nothing before the tap
  EXPECT_EQ(labelAt(tail, 31), toId(ContactClass::kCollision));
  for (std::size_t s = 34; s < 39; ++s) {
    EXPECT_EQ(labelAt(tail, s), control) << s;  // the recording's class, as the rest itself
    EXPECT_EQ(labelAt(tail_skip, s), std::nullopt) << s;
  }
  EXPECT_EQ(labelAt(tail, 39), none);
  EXPECT_EQ(tail.size(), plain.size());  // every sample of the event gives one window
  EXPECT_EQ(tail.count(ContactClass::kControlContact), plain.count(ContactClass::kControlContact) + 10u);
}

TEST(TrainingSet, RejectsZeroStrideAndMismatchedFeatures) {
  const Recording r = recordingOf(10, "collision");
  TrainingSet set;
  const std::vector<ContactEvent> events{{0, 5}};
  EXPECT_THROW(appendEventWindows(set, r, rowsNumbered(10, 0), 0, events, ContactClass::kCollision, 0, 0),
               InvalidArgument);
  EXPECT_THROW(appendEventWindows(set, r, rowsNumbered(10, 5), 5, events, ContactClass::kCollision, 1, 0),
               InvalidArgument);
}

}  // namespace
}  // namespace cep
