#include "support/test_model.hpp"

#include "cep/core/distance_detector.hpp"
#include "cep/core/feature_extractor.hpp"
#include "cep/core/motion_features.hpp"
#include "cep/core/svm_model.hpp"
#include "cep/core/threshold_detector.hpp"
#include "cep/core/training_set.hpp"
#include "support/test_data.hpp"

namespace cep::test {

SyntheticTask syntheticTask(std::uint32_t seed, double duration_s, double rate_hz) {
  auto contacts = [&](ContactClass c, double rise, double dur, double amp) {
    std::vector<SyntheticContact> v;
    for (double start = 1.0; start + dur < duration_s - 0.5; start += dur + 1.5) {
      v.push_back({start, dur, amp, rise, c});
    }
    return v;
  };
  SyntheticTask t;
  t.free_air = syntheticRecording(duration_s, rate_hz, seed);
  t.free_air.setMeta("kind", "free_air");
  t.task = syntheticRecording(duration_s, rate_hz, seed, contacts(ContactClass::kTaskContact, 0.3, 1.2, 6.0));
  t.task.setMeta("kind", "task_contact");
  t.control = syntheticRecording(duration_s, rate_hz, seed, contacts(ContactClass::kControlContact, 0.15, 0.8, 12.0));
  t.control.setMeta("kind", "control_contact");
  t.collision = syntheticRecording(duration_s, rate_hz, seed, contacts(ContactClass::kCollision, 0.01, 0.3, 25.0));
  t.collision.setMeta("kind", "collision");
  return t;
}

ModelArtifact trainedTestArtifact(DetectionMethod method, std::uint32_t seed, const ChannelSet& channels) {
  SyntheticTask task = syntheticTask(seed);
  for (Recording* r : {&task.free_air, &task.task, &task.control, &task.collision}) r->channels = channels;
  FeatureConfig cfg;
  cfg.sample_rate_hz = 500.0;
  ModelArtifact a;
  a.method = method;
  a.features = cfg;
  a.channels = channels;
  a.feature_names = featureNames(channels);
  a.merge_gap = 25;
  const std::vector<Recording> free_air{task.free_air};
  std::vector<const Recording*> runs{&task.control, &task.collision};
  if (method == DetectionMethod::kTbm) runs.push_back(&task.task);
  TrainingSet set;
  if (method == DetectionMethod::kTbm) {
    a.tbm = ThresholdDetector::fit(free_air, 8.0);
  } else {
    const auto scales = DistanceDetector::fitScales(free_air, channels);
    std::vector<std::vector<double>> ds;
    std::vector<std::vector<std::size_t>> cps;
    const DistanceDetector probe(channels, scales, 1.0);
    for (const Recording* r : runs) {
      ds.push_back(probe.distances(*r, task.free_air));
      std::size_t contacts = 0;
      for (std::size_t i = 1; i < r->events.size(); ++i) contacts += (r->events[i] != 0 && r->events[i - 1] == 0);
      cps.push_back(findChangepoints(ds.back(), 2 * contacts).changepoints);
    }
    a.dbm.emplace(channels, scales, DistanceDetector::thresholdFromChangepoints(ds, cps));
  }
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const Recording& r = *runs[i];
    const FeatureMatrix x = extractFeatures(r, cfg);
    const auto events = a.tbm ? a.tbm->detect(r, a.merge_gap) : a.dbm->detect(r, task.free_air, a.merge_gap);
    appendEventWindows(set, r, x, cfg.window - 1, events, recordingClass(r), 4, i);
  }
  fitTestClassifier(a, set);
  a.info = {{"created_by", "trainedTestArtifact"}, {"seed", std::to_string(seed)}};
  return a;
}

ModelArtifact motionTestArtifact(std::uint32_t seed, double weight) {
  ModelArtifact a = trainedTestArtifact(DetectionMethod::kDbm, seed);
  const SyntheticTask task = syntheticTask(seed);
  a.motion_features = true;
  a.feature_names = classifierFeatureNames(a.channels, true);
  TrainingSet set;
  const Recording* runs[] = {&task.control, &task.collision};
  for (std::size_t i = 0; i < 2; ++i) {
    const Recording& r = *runs[i];
    const FeatureMatrix x =
        appendColumns(extractFeatures(r, a.features), extractMotionFeatures(r, task.free_air, a.features, a.channels));
    appendEventWindows(set, r, x, a.features.window - 1, a.dbm->detect(r, task.free_air, a.merge_gap),
                       recordingClass(r), 4, i);
  }
  fitTestClassifier(a, set, weight);
  return a;
}

void fitTestClassifier(ModelArtifact& a, const TrainingSet& set, double motion_weight) {
  a.normalizer = Normalizer::fit(set.x);
  // As the trainer does: the planned-motion features weighed up.
  if (a.motion_features) a.normalizer = a.normalizer.weighted(a.normalizer.size() - kMotionFeatureCount, motion_weight);
  FeatureMatrix scaled = set.x;
  a.normalizer.apply(scaled);
  SvmParams p;
  p.c = 8.0;
  p.gamma = 1.0 / 128.0;
  a.svm = SvmModel::train(scaled, set.y, p).data();
}

}  // namespace cep::test
