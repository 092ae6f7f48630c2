#include "cep/trainer/replay.hpp"

#include "cep/core/error.hpp"
#include "parallel.hpp"

namespace cep::trainer {
namespace {

ReplayResult replayOne(const std::shared_ptr<const PipelineModel>& model, const LabellingInput& in,
                       const ReplayOptions& options) {
  const Recording& r = *in.recording;
  std::shared_ptr<const Recording> reference;
  if (model->artifact().method != DetectionMethod::kTbm) {
    if (in.reference == nullptr) {
      throw InvalidArgument("replay: recording '" + in.name + "' has no reference run, which a " +
                            std::string(toString(model->artifact().method)) + " model needs");
    }
    reference = std::shared_ptr<const Recording>(in.reference, [](const Recording*) {});  // borrowed
  }
  ContactEventPipeline pipeline(model, r.channels, options.policy, reference);
  if (options.hold_frames) pipeline.setHoldFrames(*options.hold_frames);
  if (options.filter) pipeline.setVerdictFilter(*options.filter);
  ReplayResult out;
  out.name = in.name;
  const std::size_t n = r.frames.size();
  out.detected.reserve(n);
  out.verdicts.reserve(n);
  out.frame_verdicts.reserve(n);
  out.probabilities.reserve(n);
  out.reactions.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const PipelineStep& s = pipeline.process(r.frames[i]);
    out.detected.push_back(s.detected);
    out.verdicts.push_back(s.verdict);
    out.frame_verdicts.push_back(s.frame_verdict);
    out.probabilities.push_back(s.probability);
    out.reactions.push_back(s.command.reaction);
    if (options.resume_after_events && !r.events.empty() && i + 1 < r.frames.size() && r.events[i] != 0 &&
        r.events[i + 1] == 0) {
      pipeline.resumeReactions();
    }
  }
  out.evaluation = analysis::evaluate(r, out.verdicts, out.reactions, options.evaluation);
  return out;
}

}  // namespace

std::vector<ReplayResult> replayRecordings(std::shared_ptr<const PipelineModel> model,
                                           std::span<const LabellingInput> inputs, const ReplayOptions& options) {
  if (!model) throw InvalidArgument("replay: no model");
  std::vector<const LabellingInput*> todo;
  for (const auto& in : inputs) {
    if (in.recording == nullptr) throw InvalidArgument("replay: input '" + in.name + "' has no recording");
    if (!in.recording->labels.empty() || !in.recording->events.empty()) todo.push_back(&in);
  }
  std::vector<ReplayResult> out(todo.size());
  parallelFor(todo.size(), workerCount(options.threads, todo.size()),
              [&](std::size_t i) { out[i] = replayOne(model, *todo[i], options); });
  return out;
}

}  // namespace cep::trainer
