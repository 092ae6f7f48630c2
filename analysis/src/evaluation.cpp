#include "cep/analysis/evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "cep/core/error.hpp"
#include "cep/core/training_set.hpp"

namespace cep::analysis {
namespace {

bool isStop(Reaction r) { return r == Reaction::kStop || r == Reaction::kRetract; }

}  // namespace

double Evaluation::instanceAccuracy() const noexcept {
  return labelled_samples == 0 ? 0.0 : static_cast<double>(correct_samples) / static_cast<double>(labelled_samples);
}

double Evaluation::eventAccuracy() const noexcept {
  if (events.empty()) return 0.0;
  std::size_t ok = 0;
  for (const auto& e : events) ok += e.correct ? 1 : 0;
  return static_cast<double>(ok) / static_cast<double>(events.size());
}

std::optional<double> Evaluation::eventAccuracy(ContactClass c) const noexcept {
  std::size_t n = 0, ok = 0;
  for (const auto& e : events) {
    if (e.truth != c) continue;
    ++n;
    ok += e.correct ? 1 : 0;
  }
  if (n == 0) return std::nullopt;
  return static_cast<double>(ok) / static_cast<double>(n);
}

void Evaluation::merge(const Evaluation& o) {
  labelled_samples += o.labelled_samples;
  correct_samples += o.correct_samples;
  for (std::size_t i = 0; i < kContactClassCount; ++i) {
    for (std::size_t j = 0; j < kContactClassCount; ++j) confusion[i][j] += o.confusion[i][j];
  }
  events.insert(events.end(), o.events.begin(), o.events.end());
  false_stops += o.false_stops;
  missed_collisions += o.missed_collisions;
}

Evaluation evaluate(const Recording& r, std::span<const ContactClass> verdicts, std::span<const Reaction> reactions,
                    const EvaluationOptions& options) {
  const std::size_t n = r.frames.size();
  if (verdicts.size() != n || reactions.size() != n) {
    throw InvalidArgument("evaluate: " + std::to_string(verdicts.size()) + " verdicts and " +
                          std::to_string(reactions.size()) + " reactions for " + std::to_string(n) + " frames");
  }
  if (r.labels.empty() && r.events.empty()) {
    throw InvalidArgument("evaluate: the recording has no ground truth (label or event column)");
  }
  auto checkSize = [n](std::size_t size, const char* what) {
    if (size != 0 && size != n) {
      throw InvalidArgument(std::string("evaluate: the recording's ") + what + " column has " + std::to_string(size) +
                            " values for " + std::to_string(n) + " frames");
    }
  };
  checkSize(r.labels.size(), "label");
  checkSize(r.events.size(), "event");
  checkSize(r.contact_force.size(), "contact_force");
  if (!(options.decision_horizon_s >= 0.0) || !std::isfinite(options.decision_horizon_s)) {
    throw InvalidArgument("evaluate: decision_horizon_s must be a finite time >= 0 s, got " +
                          std::to_string(options.decision_horizon_s));
  }
  Evaluation ev;
  for (std::size_t i = 0; i < r.labels.size(); ++i) {
    if (!r.labels[i]) continue;
    ++ev.labelled_samples;
    const auto t = static_cast<std::size_t>(toId(*r.labels[i]));
    const auto v = static_cast<std::size_t>(toId(verdicts[i]));
    ++ev.confusion[t][v];
    if (t == v) ++ev.correct_samples;
  }

  // Events: maximal runs of one non-zero id.
  const auto kind = recordingClass(r);
  std::vector<bool> in_collision(n, false);
  for (std::size_t i = 0; i < r.events.size();) {
    if (r.events[i] == 0) {
      ++i;
      continue;
    }
    EventOutcome e;
    e.id = r.events[i];
    e.begin = i;
    while (i < n && r.events[i] == e.id) ++i;
    e.end = i;
    std::optional<ContactClass> truth;
    for (std::size_t s = e.begin; s < e.end && !truth && !r.labels.empty(); ++s) {
      if (r.labels[s] && *r.labels[s] != ContactClass::kNone) truth = *r.labels[s];
    }
    if (!truth) truth = kind;
    if (!truth || *truth == ContactClass::kNone) continue;  // an event with no class cannot be scored
    e.truth = *truth;
    std::size_t onset = e.begin;
    if (!r.contact_force.empty()) {
      for (std::size_t s = e.begin; s < e.end; ++s) {
        if (r.contact_force[s] > options.onset_force_n) {
          onset = s;
          break;
        }
      }
    }
    std::size_t labelled = 0, right = 0;
    for (std::size_t s = e.begin; s < e.end; ++s) {
      if (!e.first_verdict && verdicts[s] != ContactClass::kNone) e.first_verdict = verdicts[s];
      if (verdicts[s] != ContactClass::kNone && r.frames[s].t <= r.frames[onset].t + options.decision_horizon_s) {
        e.decision_verdict = verdicts[s];
      }
      if (isStop(reactions[s])) {
        if (!e.stop_issued && e.truth == ContactClass::kCollision) {
          e.latency_s = std::max(0.0, r.frames[s].t - r.frames[onset].t);
        }
        e.stop_issued = true;
      }
      if (e.truth != ContactClass::kCollision && !e.latency_s && verdicts[s] == e.truth && s >= onset) {
        e.latency_s = r.frames[s].t - r.frames[onset].t;
      }
      // Without a label column every event sample counts, with the event's class.
      if (r.labels.empty() || r.labels[s]) {
        const ContactClass truth_s = r.labels.empty() ? e.truth : *r.labels[s];
        ++labelled;
        right += verdicts[s] == truth_s ? 1 : 0;
      }
      if (e.truth == ContactClass::kCollision) in_collision[s] = true;
    }
    e.labelled_accuracy = labelled == 0 ? 0.0 : static_cast<double>(right) / static_cast<double>(labelled);
    const bool first_ok = e.first_verdict && *e.first_verdict == e.truth;
    if (e.truth == ContactClass::kCollision) {
      e.correct = first_ok && e.stop_issued;
      if (!e.stop_issued) ++ev.missed_collisions;
    } else {
      e.correct = first_ok && e.labelled_accuracy >= options.min_labelled_accuracy;
    }
    ev.events.push_back(e);
  }
  for (std::size_t s = 0; s < n; ++s) {
    const bool onset = isStop(reactions[s]) && (s == 0 || !isStop(reactions[s - 1]));
    if (onset && !in_collision[s]) ++ev.false_stops;
  }
  return ev;
}

double Tally::fraction() const noexcept {
  return total == 0 ? 0.0 : static_cast<double>(right) / static_cast<double>(total);
}

const ClassEvents* EvaluationSummary::of(ContactClass c) const noexcept {
  for (const auto& k : classes) {
    if (k.truth == c) return &k;
  }
  return nullptr;
}

namespace {

std::optional<double> median(std::vector<double> v) {
  if (v.empty()) return std::nullopt;
  std::sort(v.begin(), v.end());
  const std::size_t mid = v.size() / 2;
  return v.size() % 2 == 1 ? v[mid] : (v[mid - 1] + v[mid]) / 2.0;
}

ClassEvents classEvents(const Evaluation& e, ContactClass c) {
  ClassEvents k;
  k.truth = c;
  std::vector<double> latency;
  for (const auto& ev : e.events) {
    if (ev.truth != c) continue;
    for (Tally* t : {&k.strict, &k.first_verdict, &k.decision_verdict}) ++t->total;
    k.strict.right += ev.correct ? 1 : 0;
    k.first_verdict.right += ev.first_verdict == c ? 1 : 0;
    k.decision_verdict.right += ev.decision_verdict == c ? 1 : 0;
    if (ev.latency_s) latency.push_back(*ev.latency_s);
  }
  k.median_latency_s = median(std::move(latency));
  return k;
}

template <class RightA, class RightB>
std::optional<TwoWayDecision> twoWay(const Evaluation& e, ContactClass a, ContactClass b, RightA right_a, RightB right_b) {
  TwoWayDecision d;
  d.a = a;
  d.b = b;
  for (const auto& ev : e.events) {
    if (ev.truth == a) {
      ++d.a_right.total;
      d.a_right.right += right_a(ev.decision_verdict) ? 1 : 0;
    } else if (ev.truth == b) {
      ++d.b_right.total;
      d.b_right.right += right_b(ev.decision_verdict) ? 1 : 0;
    }
  }
  if (d.a_right.total == 0 || d.b_right.total == 0) return std::nullopt;
  return d;
}

}  // namespace

EvaluationSummary summarise(const Evaluation& e, double decision_horizon_s) {
  using C = ContactClass;
  using Verdict = std::optional<ContactClass>;
  EvaluationSummary s;
  s.decision_horizon_s = decision_horizon_s;
  for (ContactClass c : kAllContactClasses) {
    ClassEvents k = classEvents(e, c);
    if (k.strict.total == 0) continue;
    if (c == C::kTaskContact || c == C::kControlContact) {
      s.task_and_control.right += k.strict.right;
      s.task_and_control.total += k.strict.total;
    }
    s.classes.push_back(k);
  }
  const ClassEvents* task = s.of(C::kTaskContact);
  const ClassEvents* control = s.of(C::kControlContact);
  if (task != nullptr && control != nullptr) {
    s.first_verdict_task_control_balanced = (task->first_verdict.fraction() + control->first_verdict.fraction()) / 2.0;
    s.decision_task_control_balanced = (task->decision_verdict.fraction() + control->decision_verdict.fraction()) / 2.0;
  }
  s.task_vs_human = twoWay(
      e, C::kTaskContact, C::kControlContact, [](const Verdict& v) { return v == C::kTaskContact; },
      [](const Verdict& v) { return v == C::kControlContact || v == C::kCollision; });
  s.control_vs_collision = twoWay(
      e, C::kControlContact, C::kCollision, [](const Verdict& v) { return v != C::kCollision; },
      [](const Verdict& v) { return v == C::kCollision; });
  return s;
}

}  // namespace cep::analysis
