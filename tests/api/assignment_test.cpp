// The assignment room on a fake clock: who gets a PENDING experiment, re-queueing on silence,
// FAILED after max_attempts with the reason, no learner = stays PENDING, and no silence judged
// before the API has watched for a whole timeout.
#include "assignment.hpp"

#include <gtest/gtest.h>

namespace activesense::api {
namespace {

using S = wire::ExperimentState;
using K = Decision::Kind;

Placement pending(const std::string& id, std::int64_t attempts = 0, std::int64_t max = 3) {
  return {id, S::kPending, "", attempts, max};
}
Placement running(const std::string& id, const std::string& learner, std::int64_t attempts,
                  std::int64_t max = 3) {
  return {id, S::kRunning, learner, attempts, max};
}

TEST(Assignment, NoLearnerLeavesPendingAlone) {
  EXPECT_TRUE(plan_assignments({pending("a"), pending("b")}, {}, {100, 0, 5}).empty());
  // A learner last seen longer ago than the timeout is not live.
  EXPECT_TRUE(plan_assignments({pending("a")}, {{"l1", 90}}, {100, 0, 5}).empty());
}

TEST(Assignment, PendingGoesToTheLeastLoadedLiveLearnerTiesById) {
  const auto d = plan_assignments({running("r", "l2", 1), pending("a"), pending("b"), pending("c")},
                                  {{"l1", 99}, {"l2", 99}, {"l3", 50}}, {100, 0, 5});
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d[0].learner_id, "l1");  // l1 runs nothing, l2 one
  EXPECT_EQ(d[1].learner_id, "l1");  // a tie with l2 at one each: by id
  EXPECT_EQ(d[2].learner_id, "l2");
  for (const auto& x : d) {
    EXPECT_EQ(x.kind, K::kAssign);
    EXPECT_EQ(x.expected_attempts, 0);
  }
}

TEST(Assignment, ASilentLearnersExperimentGoesToAnotherWithTheNextAttempt) {
  const auto d = plan_assignments({running("a", "l1", 1)}, {{"l1", 90}, {"l2", 99}}, {100, 0, 5});
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].kind, K::kAssign);
  EXPECT_EQ(d[0].learner_id, "l2");
  EXPECT_EQ(d[0].expected_attempts, 1);
  // Still heartbeating: nothing changes.
  EXPECT_TRUE(
      plan_assignments({running("a", "l1", 1)}, {{"l1", 97}, {"l2", 99}}, {100, 0, 5}).empty());
}

TEST(Assignment, WithNoOtherLearnerItIsRequeued) {
  const auto d = plan_assignments({running("a", "l1", 1)}, {{"l1", 90}}, {100, 0, 5});
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].kind, K::kRequeue);
  const auto never_seen = plan_assignments({running("a", "l1", 2)}, {}, {100, 0, 5});
  ASSERT_EQ(never_seen.size(), 1u);
  EXPECT_EQ(never_seen[0].kind, K::kRequeue);
}

TEST(Assignment, AfterMaxAttemptsItFailsWithTheReason) {
  const auto d = plan_assignments({running("a", "l1", 3, 3)}, {{"l2", 99}}, {100, 0, 5});
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].kind, K::kFail);
  EXPECT_EQ(d[0].reason, "learner l1 stopped heartbeating; attempt 3 of 3");
  const auto once = plan_assignments({running("a", "l1", 1, 1)}, {}, {100, 0, 5});
  ASSERT_EQ(once.size(), 1u);
  EXPECT_EQ(once[0].kind, K::kFail);
  EXPECT_EQ(once[0].reason, "learner l1 stopped heartbeating; attempt 1 of 1");
}

TEST(Assignment, SilenceIsNotJudgedBeforeTheApiWatchedAWholeTimeout) {
  // Restarted at 98: no heartbeat seen yet, but only 2 s of watching.
  EXPECT_TRUE(plan_assignments({running("a", "l1", 1)}, {}, {100, 98, 5}).empty());
  EXPECT_EQ(plan_assignments({running("a", "l1", 1)}, {}, {103, 98, 5}).size(), 1u);
}

}  // namespace
}  // namespace activesense::api
