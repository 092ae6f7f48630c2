#include "cep/trainer/labelling.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "cep/core/error.hpp"
#include "cep/core/motion_features.hpp"
#include "cep/core/threshold_detector.hpp"
#include "trainer/trainer_test_data.hpp"

namespace cep::trainer {
namespace {

struct Fixture {
  std::vector<test::NamedRecording> recs = test::trainerCollection(1);
  std::vector<LabellingInput> inputs;
  LabellingConfig config;

  explicit Fixture(DetectionMethod method) {
    inputs = test::labellingInputs(recs);
    config.method = method;
    config.features.sample_rate_hz = 250.0;
    config.features.window = 40;
    config.features.lag = 5;
    config.channels = recs.front().recording.channels;
    config.stride = 4;
    config.merge_gap = 10;
    config.threads = 2;
  }
  const Recording& byName(const std::string& name) const {
    for (const auto& r : recs) {
      if (r.name == name) return r.recording;
    }
    throw std::runtime_error("no " + name);
  }
  std::size_t indexOf(const std::string& name) const {
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      if (inputs[i].name == name) return i;
    }
    throw std::runtime_error("no input " + name);
  }
};

void dropMeta(Recording& r, const std::string& key) {
  std::erase_if(r.metadata, [&](const auto& kv) { return kv.first == key; });
}

bool inTrueContact(const Recording& r, std::size_t s) { return !r.events.empty() && r.events[s] != 0; }

TEST(Labelling, TbmWindowsComeFromDetectedEventsWithGroundTruthLabels) {
  Fixture f(DetectionMethod::kTbm);
  const Labelling l = labelRecordings(f.inputs, f.config);
  ASSERT_TRUE(l.tbm.has_value());
  EXPECT_FALSE(l.dbm.has_value());
  // The detector is the one fitted on the free-air run alone.
  const std::vector<Recording> free_air{f.byName("task_0_ref")};
  const ThresholdDetector expected = ThresholdDetector::fit(free_air, f.config.tbm_k);
  EXPECT_EQ(l.tbm->mean(), expected.mean());
  EXPECT_EQ(l.tbm->stddev(), expected.stddev());
  ASSERT_EQ(l.recordings.size(), f.inputs.size());
  std::set<int> classes;
  for (std::size_t row = 0; row < l.set.size(); ++row) {
    const std::size_t g = l.set.group[row];
    ASSERT_LT(g, f.inputs.size());
    const Recording& r = *f.inputs[g].recording;
    const std::size_t s = l.set.sample[row];
    // Every window ends inside an event the detector found in that recording.
    const auto& events = l.recordings[g].events;
    EXPECT_TRUE(std::any_of(events.begin(), events.end(), [&](const ContactEvent& e) { return s >= e.begin && s < e.end; }))
        << f.inputs[g].name << " sample " << s;
    // Label: none outside true contact, else the ground truth (or the recording's class).
    if (!inTrueContact(r, s)) {
      EXPECT_EQ(l.set.y[row], toId(ContactClass::kNone));
    } else {
      const auto truth = r.labels[s] ? *r.labels[s] : *recordingClass(r);
      EXPECT_EQ(l.set.y[row], toId(truth)) << f.inputs[g].name << " sample " << s;
    }
    classes.insert(l.set.y[row]);
  }
  EXPECT_TRUE(classes.count(toId(ContactClass::kTaskContact)));
  EXPECT_TRUE(classes.count(toId(ContactClass::kControlContact)));
  EXPECT_TRUE(classes.count(toId(ContactClass::kCollision)));
  for (const auto& lr : l.recordings) EXPECT_EQ(lr.used, lr.windows > 0);
}

TEST(Labelling, StrideThinsTheWindowsOfAnEvent) {
  Fixture f(DetectionMethod::kTbm);
  f.config.stride = 1;
  const Labelling dense = labelRecordings(f.inputs, f.config);
  f.config.stride = 5;
  const Labelling sparse = labelRecordings(f.inputs, f.config);
  ASSERT_GT(dense.set.size(), 50u);
  // Every 5th window of each event: between 1/5 of the rows and 1/5 plus one per event.
  std::size_t events = 0;
  for (const auto& lr : sparse.recordings) events += lr.events.size();
  EXPECT_GE(sparse.set.size() * 5 + 5 * events, dense.set.size());
  EXPECT_LE(sparse.set.size(), dense.set.size() / 5 + events);
}

// With contact tails, the windows of an event past its true contact that still hold contact
// samples take the contact's label instead of none; every other window keeps its label, and
// the set has the same rows. The synthetic contacts end where their signal ends; here the
// ground truth of the control recording ends 20 samples earlier, as a tap's does while the arm
// still rings.
TEST(Labelling, ContactTailsRelabelOnlyTheNoneWindowsThatStillHoldAContact) {
  Fixture f(DetectionMethod::kTbm);
  f.config.stride = 1;
  for (auto& nr : f.recs) {
    if (nr.name != "task_0_control") continue;
    Recording& r = nr.recording;
    for (std::size_t s = 0; s + 1 < r.events.size(); ++s) {
      if (r.events[s] == 0 || r.events[s + 1] != 0) continue;  // s: the last sample of a contact
      for (std::size_t k = 0; k < 20 && k <= s; ++k) {
        r.events[s - k] = 0;
        r.labels[s - k] = ContactClass::kNone;
      }
    }
  }
  const Labelling plain = labelRecordings(f.inputs, f.config);
  f.config.label_contact_tails = true;
  const Labelling tails = labelRecordings(f.inputs, f.config);
  ASSERT_EQ(tails.set.size(), plain.set.size());
  const std::size_t n = f.config.features.window;
  std::size_t relabelled = 0;
  for (std::size_t row = 0; row < plain.set.size(); ++row) {
    ASSERT_EQ(tails.set.sample[row], plain.set.sample[row]);
    const Recording& r = *f.inputs[plain.set.group[row]].recording;
    const std::size_t s = plain.set.sample[row];
    int expected = plain.set.y[row];
    if (expected == toId(ContactClass::kNone) && !inTrueContact(r, s)) {
      // The newest contact sample among the window's other n - 1 samples, if any.
      for (std::size_t back = 1; back < n && back <= s; ++back) {
        if (!inTrueContact(r, s - back)) continue;
        expected = toId(r.labels[s - back].value_or(*recordingClass(r)));
        break;
      }
    }
    EXPECT_EQ(tails.set.y[row], expected) << f.inputs[plain.set.group[row]].name << " sample " << s;
    if (tails.set.y[row] != plain.set.y[row]) ++relabelled;
  }
  EXPECT_GT(relabelled, 0u);
}

TEST(Labelling, ContactHorizonLimitsTaskAndControlWindowsOnly) {
  Fixture f(DetectionMethod::kTbm);
  f.config.stride = 1;
  const Labelling whole = labelRecordings(f.inputs, f.config);
  f.config.contact_horizon_s = 0.05;
  const Labelling early = labelRecordings(f.inputs, f.config);
  for (ContactClass c : {ContactClass::kNone, ContactClass::kCollision}) {
    EXPECT_EQ(early.set.count(c), whole.set.count(c)) << toString(c);
  }
  const std::size_t tc_whole = whole.set.count(ContactClass::kTaskContact) + whole.set.count(ContactClass::kControlContact);
  const std::size_t tc_early = early.set.count(ContactClass::kTaskContact) + early.set.count(ContactClass::kControlContact);
  ASSERT_GT(tc_early, 0u);
  EXPECT_LT(tc_early, tc_whole);
  // Each task/control window ends within 0.05 s of the start of its contact run.
  for (std::size_t row = 0; row < early.set.size(); ++row) {
    const int y = early.set.y[row];
    if (y != toId(ContactClass::kTaskContact) && y != toId(ContactClass::kControlContact)) continue;
    const Recording& r = *f.inputs[early.set.group[row]].recording;
    std::size_t start = early.set.sample[row];
    while (start > 0 && r.events[start - 1] == r.events[start] && r.labels[start - 1] == r.labels[start]) --start;
    EXPECT_LT(r.frames[early.set.sample[row]].t - r.frames[start].t, 0.05 - 1e-9) << f.inputs[early.set.group[row]].name;
  }
  // A reviewed segment (no ground truth) counts from the segment's start.
  const std::size_t control = f.indexOf("task_0_control");
  const ContactEvent seg = whole.recordings[control].events.at(0);
  f.config.reviewed = {{"task_0_control", seg, ContactClass::kControlContact}};
  const Labelling reviewed = labelRecordings(f.inputs, f.config);
  std::size_t rows = 0;
  for (std::size_t row = 0; row < reviewed.set.size(); ++row) {
    if (reviewed.set.group[row] != control) continue;
    ++rows;
    const Recording& r = *f.inputs[control].recording;
    EXPECT_LT(r.frames[reviewed.set.sample[row]].t - r.frames[seg.begin].t, 0.05 - 1e-9);
  }
  EXPECT_GT(rows, 0u);
}

TEST(Labelling, RunsInParallelWithTheSameResult) {
  Fixture f(DetectionMethod::kTbm);
  f.config.threads = 1;
  const Labelling one = labelRecordings(f.inputs, f.config);
  f.config.threads = 3;
  const Labelling three = labelRecordings(f.inputs, f.config);
  EXPECT_EQ(one.set.x, three.set.x);
  EXPECT_EQ(one.set.y, three.set.y);
  EXPECT_EQ(one.set.group, three.set.group);
}

TEST(Labelling, DbmEventsBracketTheContactsAndSkipTaskRecordings) {
  Fixture f(DetectionMethod::kDbm);
  const Labelling l = labelRecordings(f.inputs, f.config);
  ASSERT_TRUE(l.dbm.has_value());
  EXPECT_GT(l.dbm->threshold(), 0.0);
  for (std::size_t i = 0; i < f.inputs.size(); ++i) {
    const Recording& r = *f.inputs[i].recording;
    const auto& lr = l.recordings[i];
    if (r.kind() == RecordingKind::kTaskContact) {
      EXPECT_FALSE(lr.used);
      EXPECT_NE(lr.note.find("task-contact"), std::string::npos);
      continue;
    }
    if (r.isFreeAir()) continue;
    // Changepoint events: one per true contact, each overlapping the true contact.
    const std::size_t contacts = std::stoul(*r.meta("contacts"));
    ASSERT_GE(lr.events.size(), contacts) << lr.name;
    std::size_t overlapping = 0;
    for (const auto& e : lr.events) {
      bool hit = false;
      for (std::size_t s = e.begin; s < e.end && !hit; ++s) hit = inTrueContact(r, s);
      overlapping += hit ? 1 : 0;
    }
    EXPECT_GE(overlapping, contacts) << lr.name;
  }
  for (int y : l.set.y) EXPECT_NE(y, toId(ContactClass::kTaskContact));
}

// Deviation inputs: the same windows and labels as from the sensors, each row the features of
// the recording minus its reference (computed here independently, by extractFeatures over
// deviationRecording). TBM has no reference and refuses them.
TEST(Labelling, DbmDeviationInputTakesTheWindowsOfTheRecordingMinusItsReference) {
  Fixture f(DetectionMethod::kDbm);
  const Labelling sensors = labelRecordings(f.inputs, f.config);
  for (const ClassifierInput input : {ClassifierInput::kDeviation, ClassifierInput::kTauDeviation}) {
    SCOPED_TRACE(std::string(toString(input)));
    f.config.classifier_input = input;
    const Labelling dev = labelRecordings(f.inputs, f.config);
    ASSERT_GT(dev.set.size(), 50U);
    EXPECT_EQ(dev.set.y, sensors.set.y);
    EXPECT_EQ(dev.set.group, sensors.set.group);
    EXPECT_EQ(dev.set.sample, sensors.set.sample);
    std::size_t differ = 0;
    const FeatureConfig fc = f.config.features;
    for (std::size_t g = 0; g < f.inputs.size(); ++g) {
      const LabellingInput& in = f.inputs[g];
      if (in.reference == nullptr) continue;
      const FeatureMatrix x =
          extractFeatures(deviationRecording(*in.recording, *in.reference, deviationOf(input)), fc, f.config.channels);
      for (std::size_t row = 0; row < dev.set.size(); ++row) {
        if (dev.set.group[row] != g) continue;
        const std::size_t r = dev.set.sample[row] - (fc.window - 1);
        for (std::size_t c = 0; c < x.cols(); ++c) {
          ASSERT_EQ(dev.set.x(row, c), x(r, c)) << in.name << " row " << row << " feature " << c;
          differ += dev.set.x(row, c) != sensors.set.x(row, c) ? 1 : 0;
        }
      }
    }
    EXPECT_GT(differ, dev.set.size());  // not the sensors' features
  }
  Fixture t(DetectionMethod::kTbm);
  t.config.classifier_input = ClassifierInput::kTauDeviation;
  EXPECT_THROW(labelRecordings(t.inputs, t.config), InvalidArgument);
}

// The planned-motion features follow each window's own features: the same rows, labels and
// window features, then extractMotionFeatures of the recording against its reference.
TEST(Labelling, DbmMotionFeaturesFollowEveryWindowsOwnFeatures) {
  Fixture f(DetectionMethod::kDbm);
  f.config.classifier_input = ClassifierInput::kTauDeviation;
  const Labelling plain = labelRecordings(f.inputs, f.config);
  f.config.motion_features = true;
  const Labelling motion = labelRecordings(f.inputs, f.config);
  ASSERT_GT(motion.set.size(), 50U);
  ASSERT_EQ(motion.set.x.cols(), plain.set.x.cols() + kMotionFeatureCount);
  EXPECT_EQ(motion.set.y, plain.set.y);
  EXPECT_EQ(motion.set.sample, plain.set.sample);
  const FeatureConfig fc = f.config.features;
  std::size_t checked = 0;
  for (std::size_t g = 0; g < f.inputs.size(); ++g) {
    const LabellingInput& in = f.inputs[g];
    if (in.reference == nullptr) continue;
    const FeatureMatrix m = extractMotionFeatures(*in.recording, *in.reference, fc, f.config.channels);
    for (std::size_t row = 0; row < motion.set.size(); ++row) {
      if (motion.set.group[row] != g) continue;
      const std::size_t r = motion.set.sample[row] - (fc.window - 1);
      for (std::size_t c = 0; c < plain.set.x.cols(); ++c) ASSERT_EQ(motion.set.x(row, c), plain.set.x(row, c));
      for (std::size_t k = 0; k < kMotionFeatureCount; ++k)
        ASSERT_EQ(motion.set.x(row, plain.set.x.cols() + k), m(r, k)) << in.name << " row " << row;
      ++checked;
    }
  }
  EXPECT_EQ(checked, motion.set.size());
  Fixture t(DetectionMethod::kTbm);
  t.config.motion_features = true;
  EXPECT_THROW(labelRecordings(t.inputs, t.config), InvalidArgument);
  Fixture no_q(DetectionMethod::kDbm);
  no_q.config.motion_features = true;
  no_q.config.channels.joint.reset();
  try {
    labelRecordings(no_q.inputs, no_q.config);
    ADD_FAILURE() << "motion features without joint angles were accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("motion_features need a joint with both tau_ext and q"), std::string::npos)
        << e.what();
  }
  // TBM has no reference to be tolerant against either (the training spec refuses it too).
  Fixture tol(DetectionMethod::kTbm);
  tol.config.dbm_relative_tolerance = 0.1;
  EXPECT_THROW(labelRecordings(tol.inputs, tol.config), InvalidArgument);
}

// A task whose reference run contains its own contacts (thesis §2.2): DBM finds the human
// interactions only, trains the task's contacts as none, and leaves the reference out.
TEST(Labelling, DbmAgainstATaskReferenceFindsTheInteractionsAndTrainsTaskContactAsNone) {
  Fixture f(DetectionMethod::kDbm);
  auto task = test::periodicContacts(ContactClass::kTaskContact, 8.0, 0.3, 1.2, 6.0, 2.5);  // 1.0, 3.5, 6.0 s
  Recording ref = test::syntheticRecording(8.0, 250.0, 99, task);
  ref.setMeta("task", "press");
  ref.setMeta("kind", std::string(toString(RecordingKind::kTaskContact)));
  ref.setMeta("role", "reference");
  ref.setMeta("contacts", std::to_string(task.size()));
  auto with_hand = task;
  with_hand.push_back({2.4, 0.7, 12.0, 0.15, ContactClass::kControlContact});
  Recording mixed = test::syntheticRecording(8.0, 250.0, 98, with_hand);
  mixed.setMeta("task", "press");
  mixed.setMeta("kind", "mixed");
  mixed.setMeta("contacts", std::to_string(with_hand.size()));
  mixed.setMeta("interactions", "1");
  mixed.setMeta("reference", "press_ref");
  Recording pure = test::syntheticRecording(8.0, 250.0, 97, task);  // no `interactions`: none
  pure.setMeta("task", "press");
  pure.setMeta("kind", std::string(toString(RecordingKind::kTaskContact)));
  pure.setMeta("contacts", std::to_string(task.size()));
  pure.setMeta("reference", "press_ref");
  f.recs.push_back({"press_ref", ref});
  f.recs.push_back({"press_mixed", mixed});
  f.recs.push_back({"press_pure", pure});
  f.inputs = test::labellingInputs(f.recs);
  const Labelling l = labelRecordings(f.inputs, f.config);

  const auto& lr_ref = l.recordings[f.indexOf("press_ref")];
  EXPECT_FALSE(lr_ref.used);
  EXPECT_NE(lr_ref.note.find("reference run"), std::string::npos) << lr_ref.note;
  // The mixed run: its DBM events cover the hand contact; none of them is a task contact alone.
  const std::size_t im = f.indexOf("press_mixed");
  const Recording& rm = f.byName("press_mixed");
  const auto& lr_mixed = l.recordings[im];
  ASSERT_FALSE(lr_mixed.events.empty());
  const auto hand_begin = static_cast<std::size_t>(2.4 * 250.0), hand_end = static_cast<std::size_t>(3.1 * 250.0);
  EXPECT_TRUE(std::any_of(lr_mixed.events.begin(), lr_mixed.events.end(), [&](const ContactEvent& e) {
    return e.begin < hand_end && hand_begin < e.end;
  }));
  std::size_t control_rows = 0;
  for (std::size_t row = 0; row < l.set.size(); ++row) {
    EXPECT_NE(l.set.y[row], toId(ContactClass::kTaskContact)) << "row " << row;
    if (l.set.group[row] != im) continue;
    const std::size_t s = l.set.sample[row];
    const auto truth = rm.labels[s];
    // Windows in the task's own contact are none for DBM; in the hand's, control.
    if (truth == ContactClass::kTaskContact) {
      EXPECT_EQ(l.set.y[row], toId(ContactClass::kNone)) << s;
    }
    if (truth == ContactClass::kControlContact) {
      EXPECT_EQ(l.set.y[row], toId(ContactClass::kControlContact)) << s;
      ++control_rows;
    }
  }
  EXPECT_GT(control_rows, 0U);
  // The pure task run against the same reference: no interaction, so no changepoint event; any
  // window it gives is none.
  const std::size_t ip = f.indexOf("press_pure");
  for (std::size_t row = 0; row < l.set.size(); ++row) {
    if (l.set.group[row] == ip) {
      EXPECT_EQ(l.set.y[row], toId(ContactClass::kNone));
    }
  }
  EXPECT_EQ(l.recordings[ip].note.find("skipped"), std::string::npos) << l.recordings[ip].note;

  // A mixed run against a task reference must say how many interactions it had.
  for (auto& r : f.recs) {
    if (r.name == "press_mixed") dropMeta(r.recording, "interactions");
  }
  try {
    labelRecordings(f.inputs, f.config);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("press_mixed"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("interactions"), std::string::npos) << e.what();
  }
}

TEST(Labelling, DbmThresholdFactorScalesTheOnlineThreshold) {
  Fixture f(DetectionMethod::kDbm);
  const Labelling full = labelRecordings(f.inputs, f.config);
  f.config.dbm_threshold_factor = 0.5;
  const Labelling half = labelRecordings(f.inputs, f.config);
  ASSERT_TRUE(full.dbm && half.dbm);
  EXPECT_DOUBLE_EQ(half.dbm->threshold(), 0.5 * full.dbm->threshold());
  EXPECT_EQ(half.dbm->scales(), full.dbm->scales());
  for (double bad : {0.0, -1.0, 11.0}) {
    f.config.dbm_threshold_factor = bad;
    EXPECT_THROW(labelRecordings(f.inputs, f.config), InvalidArgument) << bad;
  }
}

// With repeatability scales the DBM's tau_ext and w scales are those of every contact
// recording against its reference; p, o, q keep the free-air spread. TBM refuses the option.
TEST(Labelling, DbmRepeatabilityScalesComeFromTheContactRecordingsAgainstTheirReferences) {
  Fixture f(DetectionMethod::kDbm);
  const Labelling spread = labelRecordings(f.inputs, f.config);
  f.config.dbm_repeatability_scales = true;
  const Labelling rep = labelRecordings(f.inputs, f.config);
  ASSERT_TRUE(spread.dbm && rep.dbm);
  std::vector<DistanceDetector::RunPair> runs;
  for (const auto& in : f.inputs) {
    const auto kind = in.recording->kind();
    if (kind && *kind != RecordingKind::kFreeAir && *kind != RecordingKind::kTaskContact && in.reference != nullptr)
      runs.push_back({in.recording, in.reference});
  }
  ASSERT_FALSE(runs.empty());
  const auto expected = DistanceDetector::fitRepeatabilityScales(runs, f.config.channels, spread.dbm->scales());
  EXPECT_EQ(rep.dbm->scales(), expected);
  EXPECT_NE(rep.dbm->scales(), spread.dbm->scales());
  for (std::size_t k = 0; k < 7; ++k) EXPECT_EQ(rep.dbm->scales()[k], spread.dbm->scales()[k]) << kDistanceDimNames[k];
  Fixture tbm(DetectionMethod::kTbm);
  tbm.config.dbm_repeatability_scales = true;
  EXPECT_THROW(labelRecordings(tbm.inputs, tbm.config), InvalidArgument);
}

// The relative tolerance goes into the fitted detector, whose threshold comes from the
// tolerant distances; out of [0, 1] it is refused.
TEST(Labelling, DbmRelativeToleranceIsTheFittedDetectors) {
  Fixture f(DetectionMethod::kDbm);
  const Labelling spec = labelRecordings(f.inputs, f.config);
  f.config.dbm_relative_tolerance = 0.1;
  const Labelling tolerant = labelRecordings(f.inputs, f.config);
  ASSERT_TRUE(spec.dbm && tolerant.dbm);
  EXPECT_EQ(spec.dbm->relativeTolerance(), 0.0);
  EXPECT_EQ(tolerant.dbm->relativeTolerance(), 0.1);
  EXPECT_EQ(tolerant.dbm->scales(), spec.dbm->scales());
  EXPECT_NE(tolerant.dbm->threshold(), spec.dbm->threshold());
  for (double bad : {-0.1, 1.5}) {
    f.config.dbm_relative_tolerance = bad;
    EXPECT_THROW(labelRecordings(f.inputs, f.config), InvalidArgument) << bad;
  }
}

TEST(Labelling, RejectsMissingFreeAirReferenceOrContacts) {
  {
    Fixture f(DetectionMethod::kTbm);
    std::vector<LabellingInput> no_free_air;
    for (const auto& in : f.inputs) {
      if (!in.recording->isFreeAir()) no_free_air.push_back(in);
    }
    EXPECT_THROW(labelRecordings(no_free_air, f.config), InvalidArgument);
  }
  {
    Fixture f(DetectionMethod::kDbm);
    for (auto& in : f.inputs) {
      if (in.name == "task_0_control") in.reference = nullptr;
    }
    try {
      labelRecordings(f.inputs, f.config);
      FAIL() << "expected InvalidArgument";
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find("task_0_control"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("reference"), std::string::npos) << e.what();
    }
  }
  {
    Fixture f(DetectionMethod::kDbm);
    for (auto& r : f.recs) {
      if (r.name == "task_0_collision") dropMeta(r.recording, "contacts");
    }
    try {
      labelRecordings(f.inputs, f.config);
      FAIL() << "expected InvalidArgument";
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find("contacts"), std::string::npos) << e.what();
    }
  }
}

TEST(Labelling, ReviewedSegmentsReplaceDetectorAndGroundTruth) {
  Fixture f(DetectionMethod::kTbm);
  const Labelling detected = labelRecordings(f.inputs, f.config);
  // A person relabels the control recording: its first segment is a false detection, the
  // second a collision.
  const std::size_t control = f.indexOf("task_0_control");
  const auto& ev = detected.recordings[control].events;
  ASSERT_GE(ev.size(), 2u);
  f.config.reviewed = {{"task_0_control", ev[0], ContactClass::kNone}, {"task_0_control", ev[1], ContactClass::kCollision}};
  const Labelling reviewed = labelRecordings(f.inputs, f.config);
  std::size_t none = 0, collision = 0;
  for (std::size_t row = 0; row < reviewed.set.size(); ++row) {
    if (reviewed.set.group[row] != control) continue;
    const std::size_t s = reviewed.set.sample[row];
    if (s >= ev[0].begin && s < ev[0].end) {
      EXPECT_EQ(reviewed.set.y[row], toId(ContactClass::kNone));
      ++none;
    } else {
      ASSERT_TRUE(s >= ev[1].begin && s < ev[1].end) << s;
      EXPECT_EQ(reviewed.set.y[row], toId(ContactClass::kCollision));
      ++collision;
    }
  }
  EXPECT_GT(none, 0u);
  EXPECT_GT(collision, 0u);
  EXPECT_TRUE(reviewed.warnings.empty());
  // A segment naming no input is reported, not silently dropped.
  f.config.reviewed = {{"task_0_contrl", ev[0], ContactClass::kNone}};
  const Labelling typo = labelRecordings(f.inputs, f.config);
  ASSERT_EQ(typo.warnings.size(), 1u);
  EXPECT_NE(typo.warnings[0].find("'task_0_contrl'"), std::string::npos);
  // A segment outside the recording is an error naming it.
  f.config.reviewed = {{"task_0_control", {0, 999999}, ContactClass::kNone}};
  EXPECT_THROW(labelRecordings(f.inputs, f.config), InvalidArgument);
}

TEST(Labelling, SegmentsCsvRoundTripsAndRejectsMalformedRows) {
  Fixture f(DetectionMethod::kTbm);
  const Labelling l = labelRecordings(f.inputs, f.config);
  const std::string csv = segmentsCsv(l, f.inputs);
  const auto parsed = parseSegmentsCsv(csv, "segments.csv");
  std::size_t expected = 0;
  for (const auto& r : l.recordings) expected += r.events.size();
  ASSERT_EQ(parsed.size(), expected);
  for (const auto& seg : parsed) {
    std::size_t i = 0;
    while (f.inputs[i].name != seg.recording) ++i;
    const auto& events = l.recordings[i].events;
    EXPECT_NE(std::find(events.begin(), events.end(), seg.event), events.end());
    EXPECT_EQ(seg.label, l.recordings[i].recording_class.value_or(ContactClass::kNone));
  }
  auto message = [](const std::string& text) {
    try {
      parseSegmentsCsv(text, "s.csv");
    } catch (const InvalidArgument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string header = "recording,event,begin_sample,end_sample,begin_s,end_s,label\n";
  EXPECT_NE(message(header + "r,1,10,5,0,0,none\n").find("s.csv:2: begin_sample must be < end_sample"), std::string::npos);
  EXPECT_NE(message(header + "r,1,1,5,0,0,poke\n").find("s.csv:2: unknown label 'poke'"), std::string::npos);
  EXPECT_NE(message(header + "r,1,x,5,0,0,none\n").find("s.csv:2: malformed begin_sample 'x'"), std::string::npos);
  EXPECT_NE(message(header + "r,1,1\n").find("s.csv:2: expected 7 columns"), std::string::npos);
}

}  // namespace
}  // namespace cep::trainer
