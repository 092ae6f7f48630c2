#include "cep/core/contact_event.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace cep {
namespace {

std::vector<bool> parse(const char* pattern) {
  std::vector<bool> f;
  for (const char* c = pattern; *c; ++c) f.push_back(*c == '1');
  return f;
}

using Events = std::vector<ContactEvent>;

TEST(ContactEvent, NoFlagsGiveNoEvents) {
  EXPECT_TRUE(eventsFromFlags(parse("00000"), 3).empty());
  EXPECT_TRUE(eventsFromFlags(std::vector<bool>{}, 3).empty());
}

TEST(ContactEvent, OneRunIsOneHalfOpenEvent) {
  const auto events = eventsFromFlags(parse("0011100"), 0);
  EXPECT_EQ(events, (Events{{2, 5}}));
  EXPECT_EQ(events[0].length(), 3u);
}

TEST(ContactEvent, GapShorterThanMergeGapIsBridged) {
  // Gap of 2 unflagged samples (indices 3, 4) < merge_gap 3.
  EXPECT_EQ(eventsFromFlags(parse("0110011000"), 3), (Events{{1, 7}}));
  // Several short gaps chain into one event.
  EXPECT_EQ(eventsFromFlags(parse("1010101"), 2), (Events{{0, 7}}));
}

TEST(ContactEvent, GapEqualToMergeGapIsNotBridged) {
  EXPECT_EQ(eventsFromFlags(parse("0110011000"), 2), (Events{{1, 3}, {5, 7}}));
}

TEST(ContactEvent, ZeroMergeGapBridgesNothing) {
  EXPECT_EQ(eventsFromFlags(parse("1101"), 0), (Events{{0, 2}, {3, 4}}));
}

TEST(ContactEvent, RunsAtTheStartAndEndAreClosed) {
  EXPECT_EQ(eventsFromFlags(parse("1100000111"), 1), (Events{{0, 2}, {7, 10}}));
  EXPECT_EQ(eventsFromFlags(parse("1111"), 5), (Events{{0, 4}}));
}

TEST(ContactEvent, SpanAndVectorOverloadsAgree) {
  const auto v = parse("0110100111001");
  const bool arr[] = {false, true, true, false, true, false, false, true, true, true, false, false, true};
  EXPECT_EQ(eventsFromFlags(std::span<const bool>(arr), 2), eventsFromFlags(v, 2));
  EXPECT_EQ(eventsFromFlags(v, 2), (Events{{1, 5}, {7, 10}, {12, 13}}));
}

}  // namespace
}  // namespace cep
