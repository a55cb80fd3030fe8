// The featurized-sample reader of `activesense lspi --format features`: what it reads, what it
// refuses (each bad line with the line's number and what is wrong), and its memory bound.
#include "training/feature_samples.hpp"

#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <vector>

namespace activesense {
namespace {

Status read(const std::string& text, FeatureSamples& samples,
            std::uint64_t budget = kMemoryBudgetBytes) {
  std::istringstream in(text);
  return read_feature_samples(in, samples, budget);
}

TEST(FeatureSamples, ReadsPhiRewardsAndNextFeaturesPerAction) {
  FeatureSamples s(3, 2);
  ASSERT_TRUE(
      read("{\"phi\": [[2, 0.5], [0, 1]], \"r\": -1.5, \"next\": [[[1, 2]], []]}\n"
           "\n"
           "{\"phi\": [[1, 1]], \"r\": 2, \"absorbing\": true}\n",
           s));
  const lspi::Problem& p = s.problem();
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(p.feature_count, 3);
  EXPECT_EQ(p.action_count, 2);
  EXPECT_EQ(p.reward, (std::vector<double>{-1.5, 2}));
  EXPECT_EQ(p.absorbing, (std::vector<std::uint8_t>{0, 1}));
  // φ as written (the solver sorts out order itself).
  EXPECT_EQ(p.phi_index, (std::vector<int>{2, 0, 1}));
  EXPECT_EQ(p.phi_value, (std::vector<double>{0.5, 1, 1}));
  int idx[3];
  double val[3];
  ASSERT_EQ(p.next_features(p.next_state[0], 0, idx, val), 1);
  EXPECT_EQ(idx[0], 1);
  EXPECT_EQ(val[0], 2.0);
  EXPECT_EQ(p.next_features(p.next_state[0], 1, idx, val), 0);
  // An absorbing sample has no next features, for any action.
  EXPECT_EQ(p.next_features(p.next_state[1], 0, idx, val), 0);
  EXPECT_EQ(p.next_features(p.next_state[1], 1, idx, val), 0);
  EXPECT_EQ(p.max_next_nonzeros, 1);
}

TEST(FeatureSamples, LspiSolvesTheHandCaseItReads) {
  // 2 states, 1 action, γ 0.9, one-hot: (s=0, r=1, s'=0) and (s=1, r=-1, s'=1) -> [10, -10].
  FeatureSamples s(2, 1);
  ASSERT_TRUE(
      read("{\"phi\": [[0, 1]], \"r\": 1, \"next\": [[[0, 1]]]}\n"
           "{\"phi\": [[1, 1]], \"r\": -1, \"next\": [[[1, 1]]]}\n",
           s));
  auto w = lspi::lspi(s.problem(), Eigen::VectorXd::Zero(2), lspi::Options{});
  ASSERT_TRUE(w) << w.error();
  EXPECT_NEAR(w->weights[0], 10.0, 1e-9);
  EXPECT_NEAR(w->weights[1], -10.0, 1e-9);
}

TEST(FeatureSamples, BadLinesAreRefusedWithTheirNumberAndWhy) {
  const std::string ok = "{\"phi\": [[0, 1]], \"r\": 0, \"absorbing\": true}\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "no samples"},
      {"\n  \n\t\r\n", "no samples"},
      {ok + "{\"phi\": [[0, 1]], \"r\": 0", "sample line 2: not valid JSON"},
      {"[1, 2]", "line 1: not a JSON object"},
      {std::string("\x89PNG\r\n\x1a\n", 8), "line 1: not valid JSON"},
      // nlohmann-json ends its input at a NUL byte: what follows one would pass unread.
      {ok + "{\"phi\": [], \"r\": 0, \"absorbing\": true}" + std::string(1, '\0') + "{",
       "sample line 2: holds a NUL byte"},
      {"{\"r\": 0}", "needs \"phi\" and \"r\""},
      {"{\"phi\": []}", "needs \"phi\" and \"r\""},
      {"{\"phi\": [], \"r\": \"NaN\", \"absorbing\": true}", "\"r\" must be a finite number"},
      {"{\"phi\": [], \"r\": NaN, \"absorbing\": true}", "not valid JSON"},
      {"{\"phi\": [], \"r\": 1e300, \"absorbing\": true}", "\"r\" must be a finite number"},
      {"{\"phi\": [], \"r\": 1e400, \"absorbing\": true}", "not valid JSON"},
      {"{\"phi\": [], \"r\": 0, \"absorbing\": 1}", "\"absorbing\" must be true or false"},
      {"{\"phi\": {}, \"r\": 0, \"absorbing\": true}", "phi must be an array"},
      {"{\"phi\": [[0]], \"r\": 0, \"absorbing\": true}", "phi entries must be [index, value]"},
      {"{\"phi\": [[0, 1, 2]], \"r\": 0, \"absorbing\": true}", "entries must be [index, value]"},
      {"{\"phi\": [[0.5, 1]], \"r\": 0, \"absorbing\": true}", "entries must be [index, value]"},
      {"{\"phi\": [[\"0\", 1]], \"r\": 0, \"absorbing\": true}", "entries must be [index, value]"},
      {"{\"phi\": [[0, null]], \"r\": 0, \"absorbing\": true}", "entries must be [index, value]"},
      {"{\"phi\": [[2, 1]], \"r\": 0, \"absorbing\": true}", "phi index 2 is outside 0..1"},
      {"{\"phi\": [[-1, 1]], \"r\": 0, \"absorbing\": true}", "phi index -1 is outside 0..1"},
      {"{\"phi\": [[99999999999999999999, 1]], \"r\": 0, \"absorbing\": true}",
       "entries must be [index, value]"},
      {"{\"phi\": [[9223372036854775807, 1]], \"r\": 0, \"absorbing\": true}",
       "index 9223372036854775807 is outside 0..1"},
      {"{\"phi\": [[0, 1e7]], \"r\": 0, \"absorbing\": true}", "values must be finite and at most"},
      {"{\"phi\": [[0, 1], [1, 1], [0, 1]], \"r\": 0, \"absorbing\": true}",
       "phi has too many entries"},
      {"{\"phi\": [], \"r\": 0}", "not absorbing needs \"next\""},
      {"{\"phi\": [], \"r\": 0, \"absorbing\": false, \"next\": null}", "needs \"next\""},
      {"{\"phi\": [], \"r\": 0, \"next\": []}", "one sparse list per action (1)"},
      {"{\"phi\": [], \"r\": 0, \"next\": [[], []]}", "one sparse list per action (1)"},
      {"{\"phi\": [], \"r\": 0, \"next\": {\"0\": []}}", "one sparse list per action (1)"},
      {"{\"phi\": [], \"r\": 0, \"next\": [[[5, 1]]]}", "next[0] index 5 is outside 0..1"},
      {"{\"phi\": [], \"r\": 0, \"next\": [7]}", "next[0] must be an array"},
  };
  for (const auto& [text, words] : cases) {
    FeatureSamples s(2, 1);
    const Status r = read(text, s);
    ASSERT_FALSE(r) << text;
    EXPECT_NE(r.error().find(words), std::string::npos) << text << ": " << r.error();
  }
}

TEST(FeatureSamples, TheMemoryBoundCountsEveryActionsNextOffsets) {
  // Short absorbing lines at 256 actions: each costs 256 offsets (2 KiB) although it lists no
  // entry, so a budget for 100 of them refuses the file by line 101, not after thousands.
  const double per_sample = 64.0 + 256 * sizeof(std::int64_t);
  const auto budget = static_cast<std::uint64_t>(lspi_bytes(1) + 100.5 * per_sample);
  std::string text;
  for (int i = 0; i < 5000; ++i) text += "{\"phi\": [], \"r\": 0, \"absorbing\": true}\n";
  FeatureSamples s(1, 256);
  const Status r = read(text, s, budget);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().find("sample line 101: the samples so far and LSPI need"), std::string::npos)
      << r.error();
  FeatureSamples fits(1, 256);
  EXPECT_TRUE(read(text.substr(0, 100 * text.find('\n') + 100), fits, budget));
  EXPECT_EQ(fits.size(), 100u);
}

TEST(FeatureSamples, ShapesBeyondWhatARunHoldsAreRefused) {
  EXPECT_TRUE(check_feature_shape(1, 1));
  EXPECT_TRUE(check_feature_shape(324, 9));
  EXPECT_TRUE(check_feature_shape(1000, 256));
  const std::vector<std::pair<std::pair<int, int>, std::string>> cases = {
      {{0, 1}, "--features must be between 1 and 1000000, got 0"},
      {{-3, 1}, "--features must be between 1 and 1000000"},
      {{1'000'001, 1}, "--features must be between 1 and 1000000"},
      {{1'000'000, 1}, "--features 1000000 needs 6 matrices of 1000000 x 1000000 doubles"},
      {{40'000, 1}, "more than the 8 GiB a run may hold"},
      {{10, 0}, "--actions must be between 1 and 256, got 0"},
      {{10, 257}, "--actions must be between 1 and 256, got 257"},
  };
  for (const auto& [shape, words] : cases) {
    const Status r = check_feature_shape(shape.first, shape.second);
    ASSERT_FALSE(r) << shape.first << " x " << shape.second;
    EXPECT_NE(r.error().find(words), std::string::npos) << r.error();
  }
}

}  // namespace
}  // namespace activesense
