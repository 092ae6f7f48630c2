#include "cep/core/json_unique.hpp"

#include <gtest/gtest.h>

#include <string>

namespace cep {
namespace {

TEST(JsonUniqueKeys, ParsesAsNlohmannDoesWhenEveryKeyIsUnique) {
  const std::string text = R"({"a": 1, "b": [1, {"c": 2}, {"c": 3}], "d": {"a": 4}})";
  EXPECT_EQ(parseJsonUniqueKeys(text), nlohmann::json::parse(text));
}

TEST(JsonUniqueKeys, RefusesARepeatedKeyWithItsPath) {
  try {
    (void)parseJsonUniqueKeys(R"({"a": 1, "b": [0, {"c": 2, "c": 3}]})");
    FAIL() << "accepted a repeated key";
  } catch (const JsonDuplicateKey& e) {
    ASSERT_EQ(e.path().size(), 3u);
    EXPECT_FALSE(e.path()[0].in_array);
    EXPECT_EQ(e.path()[0].key, "b");
    EXPECT_TRUE(e.path()[1].in_array);
    EXPECT_EQ(e.path()[1].index, 1u);
    EXPECT_EQ(e.path()[2].key, "c");
  }
  EXPECT_THROW(parseJsonUniqueKeys(R"({"folds": 3, "folds": 50})"), JsonDuplicateKey);
}

TEST(JsonUniqueKeys, MalformedTextKeepsNlohmannsErrorAndSaysWhere) {
  std::vector<JsonStep> where;
  EXPECT_THROW(parseJsonUniqueKeys(R"({"a": [1, 2, 1e400]})", &where), nlohmann::json::out_of_range);
  ASSERT_EQ(where.size(), 2u);
  EXPECT_EQ(where[0].key, "a");
  EXPECT_EQ(where[1].index, 2u);
  EXPECT_THROW(parseJsonUniqueKeys("{\"a\": }"), nlohmann::json::parse_error);
}

}  // namespace
}  // namespace cep
