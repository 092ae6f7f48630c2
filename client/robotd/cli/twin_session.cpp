#include "twin_session.hpp"

#include <algorithm>
#include <cstdio>
#include <ostream>

namespace cep::robotd::cli {
namespace {

/// Reactions applied up to this long after a contact's end still count as its reaction [s].
constexpr double kReactionAfterEndS = 0.5;

}  // namespace

TwinSession::TwinSession(const sim::Scenario& scenario) : scenario_(scenario), twin_(scenario_) {
  recording_.channels = twin_.channels();
  const auto n = static_cast<std::size_t>(scenario_.duration_s * twin_.sampleRateHz()) + 1;
  recording_.frames.reserve(n);
  recording_.labels.reserve(n);
  recording_.events.reserve(n);
  recording_.contact_force.reserve(n);
  changes_.reserve(1024);
}

Frame TwinSession::readFrame() {
  Frame f = twin_.readFrame();
  last_t_ = f.t;
  const sim::GroundTruth& gt = twin_.groundTruth();
  recording_.frames.push_back(f);
  recording_.labels.push_back(gt.label);
  recording_.events.push_back(gt.event);
  recording_.contact_force.push_back(gt.contact_force_n);
  return f;
}

void TwinSession::apply(const ReactionCommand& command) {
  twin_.apply(command);
  if (changes_.empty() || changes_.back().reaction != command.reaction) changes_.push_back({last_t_, command.reaction});
}

Recording TwinSession::recording() const {
  Recording r = recording_;
  sim::bridgeEventGaps(r);
  r.setMeta("robot", scenario_.robot);
  r.setMeta("task", scenario_.task);
  r.setMeta("kind", std::string(toString(scenario_.kind)));
  r.setMeta("sample_rate_hz", std::to_string(twin_.sampleRateHz()));
  r.setMeta("scenario", scenario_.name);
  r.setMeta("closed_loop", "true");
  return r;
}

nlohmann::json TwinSession::contactsJson(const DaemonSummary&) const {
  nlohmann::json out = nlohmann::json::array();
  const Recording r = recording();
  for (const sim::ContactEpisode& e : sim::contactEpisodes(r)) {
    nlohmann::json j;
    j["event"] = e.event;
    auto& classes = j["classes"] = nlohmann::json::array();
    for (ContactClass c : e.classes) classes.push_back(toString(c));
    j["start_s"] = e.start_s;
    j["end_s"] = e.end_s;
    j["peak_force_n"] = e.peak_force_n;
    auto& reactions = j["reactions"] = nlohmann::json::array();
    for (const Applied& a : changes_) {
      if (a.t >= e.start_s && a.t <= e.end_s + kReactionAfterEndS) {
        reactions.push_back({{"reaction", toString(a.reaction)}, {"t", a.t}, {"after_onset_s", a.t - e.start_s}});
      }
    }
    out.push_back(std::move(j));
  }
  return out;
}

void TwinSession::printContacts(const DaemonSummary& summary, std::ostream& out) const {
  for (const nlohmann::json& j : contactsJson(summary)) {
    std::string classes, reactions;
    for (const auto& c : j["classes"]) classes += (classes.empty() ? "" : "+") + c.get<std::string>();
    for (const auto& a : j["reactions"]) {
      char buf[96];
      std::snprintf(buf, sizeof(buf), "%s%s after %.0f ms", reactions.empty() ? "" : ", ",
                    a["reaction"].get<std::string>().c_str(), a["after_onset_s"].get<double>() * 1000.0);
      reactions += buf;
    }
    char line[512];
    std::snprintf(line, sizeof(line), "  contact %d: %s, %.3f s to %.3f s, peak %.1f N; reactions: %s\n",
                  j["event"].get<int>(), classes.empty() ? "unlabelled" : classes.c_str(), j["start_s"].get<double>(),
                  j["end_s"].get<double>(), j["peak_force_n"].get<double>(), reactions.empty() ? "none" : reactions.c_str());
    out << line;
  }
}

}  // namespace cep::robotd::cli
