#include "cep/core/name_rule.hpp"

#include <gtest/gtest.h>

#include <string>

#include "cep/core/error.hpp"

namespace cep {
namespace {

TEST(NameRule, AcceptsDatasetAndScenarioNames) {
  for (const char* name : {"collision_01", "free-air.2", "a", "painting_reference", "X9"}) {
    EXPECT_EQ(nameProblem(name), "") << name;
    EXPECT_NO_THROW(requireValidName("recording name", name));
  }
  EXPECT_EQ(nameProblem(std::string(kMaxNameLength, 'a')), "");
}

TEST(NameRule, RefusesPathsControlBytesAndLongNames) {
  EXPECT_EQ(nameProblem(""), "empty");
  EXPECT_EQ(nameProblem("../../etc/evil"), "character '/' at position 3 is not one of A-Z a-z 0-9 _ - .");
  EXPECT_EQ(nameProblem(".."), "starts with '.'");
  EXPECT_EQ(nameProblem(".hidden"), "starts with '.'");
  EXPECT_EQ(nameProblem("-rf"), "starts with '-'");
  EXPECT_EQ(nameProblem("two\nlines"), "character '\\n' at position 4 is not one of A-Z a-z 0-9 _ - .");
  EXPECT_EQ(nameProblem(std::string("nul\0byte", 8)), "character '\\x00' at position 4 is not one of A-Z a-z 0-9 _ - .");
  EXPECT_EQ(nameProblem(std::string(10000, 'a')), "longer than 128 characters (got 10000)");
  EXPECT_EQ(nameProblem("caf\xc3\xa9"), "character '\\xc3' at position 4 is not one of A-Z a-z 0-9 _ - .");
}

TEST(NameRule, ErrorQuotesAShortEscapedExcerpt) {
  try {
    requireValidName("recording name", std::string(10000, 'x') + "\n");
    FAIL() << "accepted";
  } catch (const InvalidArgument& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("cep: recording name '" + std::string(40, 'x') + "... (10001 bytes)': longer than 128", 0), 0u)
        << msg;
    EXPECT_LT(msg.size(), 300u);
  }
}

TEST(NameRule, ExcerptEscapesEveryNonPrintableByte) {
  EXPECT_EQ(quoteExcerpt("a\\b\t\r\n\x01\x7f\xff"), "a\\\\b\\t\\r\\n\\x01\\x7f\\xff");
  EXPECT_EQ(quoteExcerpt("abcdef", 3), "abc... (6 bytes)");
  EXPECT_EQ(quoteExcerpt("abc", 3), "abc");
  const std::string binary(250, '\x02');
  EXPECT_EQ(quoteExcerpt(binary).size(), 40u * 4 + std::string("... (250 bytes)").size());
}

}  // namespace
}  // namespace cep
