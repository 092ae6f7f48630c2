#include "cep/core/json_unique.hpp"

#include <set>

namespace cep {

nlohmann::json parseJsonUniqueKeys(std::string_view text, std::vector<JsonStep>* where) {
  using json = nlohmann::json;
  struct Level {
    JsonStep step;
    std::set<std::string> keys;
  };
  std::vector<Level> stack;
  const auto path = [&] {
    std::vector<JsonStep> p;
    for (const Level& l : stack) p.push_back(l.step);
    return p;
  };
  const auto completed = [&] {
    if (!stack.empty() && stack.back().step.in_array) ++stack.back().step.index;
  };
  const json::parser_callback_t callback = [&](int, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
        stack.push_back(Level{});
        break;
      case json::parse_event_t::array_start:
        stack.push_back(Level{JsonStep{true, 0, {}}, {}});
        break;
      case json::parse_event_t::key:
        stack.back().step.key = parsed.get<std::string>();
        if (!stack.back().keys.insert(stack.back().step.key).second) throw JsonDuplicateKey(path());
        break;
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        stack.pop_back();
        completed();
        break;
      case json::parse_event_t::value:
        completed();
        break;
    }
    return true;
  };
  try {
    return json::parse(text.begin(), text.end(), callback);
  } catch (const json::exception&) {
    if (where != nullptr) *where = path();
    throw;
  }
}

}  // namespace cep
