// LogRepeats (services/shared): which repeats of a log message are written, and what happens
// beyond its table of distinct messages.
#include "log_repeats.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace activesense::service {
namespace {

std::vector<std::uint64_t> written_counts(LogRepeats& r, const std::string& m, int times) {
  std::vector<std::uint64_t> counts;
  for (int i = 0; i < times; ++i)
    if (auto line = r.occurred(m)) counts.push_back(line->count);
  return counts;
}

TEST(LogRepeats, AMessageIsWrittenAtEachPowerOfTenOfItsCount) {
  LogRepeats r;
  EXPECT_EQ(written_counts(r, "handshake failed", 1000),
            (std::vector<std::uint64_t>{1, 10, 100, 1000}));
  EXPECT_EQ(written_counts(r, "another", 9), (std::vector<std::uint64_t>{1}));
}

TEST(LogRepeats, BeyondTheTableNewMessagesShareOneThinnedCount) {
  LogRepeats r;
  for (std::size_t i = 0; i < LogRepeats::kMaxDistinct; ++i) {
    auto line = r.occurred("peer " + std::to_string(i));
    ASSERT_TRUE(line);
    EXPECT_FALSE(line->overflow);
  }
  // A flood of ever new messages: 10,000 of them write 5 lines, not 10,000.
  std::vector<std::uint64_t> counts;
  for (int i = 0; i < 10000; ++i)
    if (auto line = r.occurred("new peer " + std::to_string(i))) {
      EXPECT_TRUE(line->overflow);
      counts.push_back(line->count);
    }
  EXPECT_EQ(counts, (std::vector<std::uint64_t>{1, 10, 100, 1000, 10000}));
  // The messages counted before still count on their own.
  auto again = r.occurred("peer 7");
  EXPECT_FALSE(again);
  EXPECT_EQ(written_counts(r, "peer 8", 9).size(), 1u);  // its 10th occurrence
}

TEST(LogRepeats, TheWrittenLineSaysTheCount) {
  EXPECT_EQ(counted_line("m", {1, false}), "m");
  EXPECT_EQ(counted_line("m", {10, false}), "m (10 times)");
  EXPECT_EQ(counted_line("m", {100, true}),
            "m (new message 100 beyond the 4096 distinct ones counted; others not shown)");
}

}  // namespace
}  // namespace activesense::service
