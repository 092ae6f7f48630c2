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
  std::vector<bool> detected;
  std::vector<ContactClass> verdicts;
  std::vector<Reaction> reactions;
  detected.reserve(r.frames.size());
  verdicts.reserve(r.frames.size());
  reactions.reserve(r.frames.size());
  for (std::size_t i = 0; i < r.frames.size(); ++i) {
    const PipelineStep& s = pipeline.process(r.frames[i]);
    detected.push_back(s.detected);
    verdicts.push_back(s.verdict);
    reactions.push_back(s.command.reaction);
    if (options.resume_after_events && !r.events.empty() && i + 1 < r.frames.size() && r.events[i] != 0 &&
        r.events[i + 1] == 0) {
      pipeline.resumeReactions();
    }
  }
  Evaluation e = evaluate(r, verdicts, reactions);
  return {in.name, std::move(e), std::move(detected), std::move(verdicts), std::move(reactions)};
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
