#pragma once
/// @file
/// JSON text parsed with every key unique in its object. nlohmann::json keeps the last of
/// repeated keys silently, so `{"folds": 3, "folds": 50}` would mean 50; the specs and scenarios
/// people write by hand are refused instead, with the path of the repeat.

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace cep {

/// One step of the path to a value: an object member or an array element.
struct JsonStep {
  bool in_array = false;
  std::size_t index = 0;  ///< in_array: the element's index
  std::string key;        ///< !in_array: the member's key
};

/// A key repeated in one object; path() leads to the repeat.
class JsonDuplicateKey : public std::exception {
 public:
  explicit JsonDuplicateKey(std::vector<JsonStep> path) : path_(std::move(path)) {}
  const char* what() const noexcept override { return "duplicate key"; }
  const std::vector<JsonStep>& path() const noexcept { return path_; }

 private:
  std::vector<JsonStep> path_;
};

/// Parses `text`. Throws JsonDuplicateKey for a repeated key, and nlohmann::json's own
/// exceptions (parse_error with the byte offset, out_of_range for a number beyond double) for
/// malformed text; `where`, when given, then holds the path at which parsing stopped.
nlohmann::json parseJsonUniqueKeys(std::string_view text, std::vector<JsonStep>* where = nullptr);

}  // namespace cep
