#pragma once
/// @file
/// Small trained model artifacts on synthetic data, for tests and benchmarks.

#include <vector>

#include "cep/core/model_artifact.hpp"
#include "cep/core/recording.hpp"
#include "cep/core/training_set.hpp"

namespace cep::test {

/// Synthetic recordings of each kind for one task: free-air reference (seed), and
/// task/control/collision executions of the same motion with contacts added.
struct SyntheticTask {
  Recording free_air;
  Recording task;
  Recording control;
  Recording collision;
};
SyntheticTask syntheticTask(std::uint32_t seed, double duration_s = 8.0, double rate_hz = 500.0);

/// A TBM (4 classes) or DBM (3 classes) artifact trained on syntheticTask(seed) recordings,
/// restricted to `channels` (e.g. a 6-joint arm or a robot without wrist sensor).
ModelArtifact trainedTestArtifact(DetectionMethod method, std::uint32_t seed = 7,
                                  const ChannelSet& channels = ChannelSet::all());

/// A DBM artifact as trainedTestArtifact(kDbm, seed) whose windows also carry the planned-motion
/// features against the free-air run (motion_features.hpp), normalised with `weight`.
ModelArtifact motionTestArtifact(std::uint32_t seed = 7, double weight = 10.0);

/// Fits `a`'s normaliser and RBF SVM (C = 8, gamma = 1/128, with probabilities) to `set`.
/// With a.motion_features, the planned-motion features are normalised to [0, motion_weight].
void fitTestClassifier(ModelArtifact& a, const TrainingSet& set, double motion_weight = 1.0);

}  // namespace cep::test
