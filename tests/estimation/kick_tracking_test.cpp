// The physics premise of the paper's opponent scenario, checked on the filter, head and world
// alone: a ball kicked at the opponent's speed from 40–150 cm is kept when the camera is on it at
// the kick, and lost far more often when a landmark is looked at during the kick; the estimated
// ball speed v_b shows a watched kick within a few frames. The kicker stands in the world (its
// body hides and blocks what lies behind it) and the filter expects kicks only while the
// episode's own bound says the opponent may be at the ball (estimation/opponent_view). Paired
// trials: both conditions run on the same seeded starts and kicks.
#include <gtest/gtest.h>

#include <cmath>

#include <iostream>

#include "support/kick_trial.hpp"

namespace activesense {
namespace {

struct Counts {
  int trials = 0;
  int kept = 0;             // watching: seen in every 0.5 s, mean error within two diameters
  int seen = 0;             // watching: seen in every 0.5 s
  int within_at_marks = 0;  // watching: within two diameters at every 0.5 s mark (stricter)
  int lost_watching = 0, lost_landmark = 0;
  int near = 0, speed_seen_near = 0;  // kicks from 40–95 cm
  int far = 0, speed_seen_far = 0;    // kicks from 95–150 cm
  // v_b over 100 cm/s within 10 frames, within one decision's 15 frames (0.5 s) and at the 15th
  // frame itself, near and far
  int speed_by_10_near = 0, speed_by_15_near = 0, speed_by_10_far = 0, speed_by_15_far = 0;
  int speed_at_15_near = 0, speed_at_15_far = 0;
  // Summed over trials, frames 1-15 with v_b over 100 cm/s: over 15, the trials in which the first
  // decision after the kick, at a uniform moment, reads a fast ball (expected count)
  int speed_frames_near = 0, speed_frames_far = 0;
  // By the reference observers (KickObserver): kick time unknown with the true pose, the same
  // with the filter's pose estimate, kick time known.
  int unknown_seen_near = 0, unknown_seen_far = 0;
  int unknown_estimated_pose_seen_near = 0, unknown_estimated_pose_seen_far = 0;
  int known_seen_near = 0, known_seen_far = 0;
  int unknown_mean_velocity_seen_near = 0, unknown_mean_velocity_seen_far = 0;  // read as v_b
  // Far trials the filter's v_b shows but the reference does not, and the other way round.
  int far_filter_not_reference = 0, far_reference_not_filter = 0;
  int far_detections = 0;         // of the ball in the 5 frames from the kick, over the far trials
  int far_ruled_out_at_kick = 0;  // far trials whose kick bound kept the kicked mode out then
  int both_seen_before = 0, read_over_40cm_before = 0;  // over all watched trials
  int hit_our_robot = 0, kept_of_hit = 0, hidden_by_kicker = 0, kept_of_hidden = 0;
  // Seen in every 0.5 s but off by more than two diameters at some mark: at which mark first,
  // and of those, how many trail the ball by more than a diameter or have it beyond 150 cm.
  int off_though_seen = 0, off_at_mark[5] = {}, off_trailing = 0, off_beyond_150cm = 0;
};

class KickTracking : public ::testing::Test {
 protected:
  // 200 paired trials with the ball 40–150 cm away when the conditions part, just before the kick
  // (a start that walks closer or stays farther is skipped: the kick's range is the issue's, not
  // the start's; read before the conditions differ, so the selection cannot favour either),
  // shared by the three tests (about 3 s of CPU).
  static void SetUpTestSuite() {
    const double two_diameters_cm = 4.0 * WorldParams{}.ball_radius_cm;
    counts_ = Counts{};
    const auto seen_by = [](const KickTrial& t, int frames) {
      return t.speed_first_frame > 0 && t.speed_first_frame <= frames;
    };
    const auto in_range = [](const KickTrial& t) {
      return t.kick_range_cm >= 40.0 && t.kick_range_cm <= 150.0;
    };
    for (int i = 0; counts_.trials < 200; ++i) {
      const std::uint64_t seed = 77000 + 10 * static_cast<std::uint64_t>(i);
      const KickTrial watched = run_kick_trial(seed, true);
      const KickTrial away = run_kick_trial(seed, false);
      if (!in_range(watched)) continue;  // the same range as `away`'s (KickTrial::kick_range_cm)
      Counts& c = counts_;
      const bool kept = watched.seen_every_window && watched.mean_error_cm <= two_diameters_cm;
      ++c.trials;
      c.seen += watched.seen_every_window;
      c.kept += kept;
      c.within_at_marks += watched.seen_every_window && watched.within_at_every_mark;
      if (watched.seen_every_window && !watched.within_at_every_mark) {
        ++c.off_though_seen;
        ++c.off_at_mark[watched.first_off_mark];
        c.off_trailing += watched.off_along_path_cm < -2.0 * WorldParams{}.ball_radius_cm;
        c.off_beyond_150cm += watched.off_range_cm > 150.0;
      }
      c.lost_watching += watched.lost;
      c.lost_landmark += away.lost;
      if (watched.kick_range_cm < 95.0) {
        ++c.near;
        c.speed_seen_near += watched.speed_seen;
        c.speed_by_10_near += seen_by(watched, 10);
        c.speed_by_15_near += seen_by(watched, 15);
        c.speed_at_15_near += watched.speed_over_at_one_decision;
        c.speed_frames_near += watched.speed_over_frames_in_decision;
        c.unknown_seen_near += watched.unknown_time_seen;
        c.unknown_estimated_pose_seen_near += watched.unknown_time_estimated_pose_seen;
        c.known_seen_near += watched.known_time_seen;
        c.unknown_mean_velocity_seen_near += watched.unknown_time_mean_velocity_seen;
      } else {
        ++c.far;
        c.speed_seen_far += watched.speed_seen;
        c.speed_by_10_far += seen_by(watched, 10);
        c.speed_by_15_far += seen_by(watched, 15);
        c.speed_at_15_far += watched.speed_over_at_one_decision;
        c.speed_frames_far += watched.speed_over_frames_in_decision;
        c.unknown_seen_far += watched.unknown_time_seen;
        c.unknown_estimated_pose_seen_far += watched.unknown_time_estimated_pose_seen;
        c.known_seen_far += watched.known_time_seen;
        c.unknown_mean_velocity_seen_far += watched.unknown_time_mean_velocity_seen;
        c.far_filter_not_reference += watched.speed_seen && !watched.unknown_time_seen;
        c.far_reference_not_filter += !watched.speed_seen && watched.unknown_time_seen;
        c.far_detections += watched.detections_in_five_frames;
        c.far_ruled_out_at_kick += watched.kick_ruled_out_at_kick;
      }
      c.both_seen_before += watched.both_seen_before;
      c.read_over_40cm_before += watched.read_over_40cm_before;
      c.hit_our_robot += watched.hit_our_robot;
      c.kept_of_hit += watched.hit_our_robot && kept;
      c.hidden_by_kicker += watched.hidden_by_kicker;
      c.kept_of_hidden += watched.hidden_by_kicker && kept;
    }
  }
  static Counts counts_;
};
Counts KickTracking::counts_;

// Measured at the defaults (200 trials): kept 147, seen 152. Most of the rest are kicks the
// kicker's own body hid (48 trials, 15 of them kept: the ball rolls on behind it, unseen) or that
// met our robot (24, 15 kept). The stricter reading — within two diameters at every 0.5 s mark
// as well — holds in 109, asserted a majority (114 before the at-rest ball mode, 117 before the
// kick bound allowed for the detections' noise, docs/kick-far-2026-12-24.md, 102 before the
// estimate averaged the ball in each particle's frame, docs/filter-lows-2026-12-24.md; a binomial
// sd is 7 trials). Of the 91 others, 48 are not seen in every 0.5 s (the kicker's body, our
// body); 43 are seen but off at a mark: first at 0.5 s in 17 (the estimate still trailing the
// kick), and with the ball beyond 150 cm in 30 — the kicked ball outruns the walking robot.
TEST_F(KickTracking, AWatchedKickedBallIsSeenEveryHalfSecondWithItsMeanErrorWithinTwoDiameters) {
  const Counts& c = counts_;
  std::cout << "watched kick: seen in every 0.5 s for 2 s and mean error within 16.8 cm in "
            << c.kept << " of " << c.trials << " (seen " << c.seen
            << "; within 16.8 cm at every 0.5 s mark too: " << c.within_at_marks
            << "); hidden by the kicker's body " << c.hidden_by_kicker << " (kept "
            << c.kept_of_hidden << "), met our robot " << c.hit_our_robot << " (kept "
            << c.kept_of_hit << ")\n"
            << "seen in every 0.5 s but off by more than 16.8 cm at a mark: " << c.off_though_seen
            << "; first off at 0.5 / 1 / 1.5 / 2 s: " << c.off_at_mark[1] << " / "
            << c.off_at_mark[2] << " / " << c.off_at_mark[3] << " / " << c.off_at_mark[4]
            << "; there the estimate trails the ball by more than a diameter in " << c.off_trailing
            << ", the ball is beyond 150 cm in " << c.off_beyond_150cm << "\n";
  EXPECT_GT(c.kept, c.trials * 6 / 10) << c.kept << " of " << c.trials;
  EXPECT_GT(2 * c.within_at_marks, c.trials)
      << "within 16.8 cm at every 0.5 s mark in " << c.within_at_marks << " of " << c.trials;
}

// Measured: lost 21 watching vs 57 looking at the target goal, of 200 (2.7 times; 19 vs 61 before
// the at-rest ball mode), both judged on
// the decisions that end within 4 s of the kick.
TEST_F(KickTracking, WatchingAtTheKickAtLeastHalvesTheLostRate) {
  const Counts& c = counts_;
  std::cout << "lost within 4 s of the kick: watching " << c.lost_watching
            << ", looking at the target goal " << c.lost_landmark << " of " << c.trials << "\n";
  EXPECT_GT(c.lost_landmark, 0);
  EXPECT_LE(2 * c.lost_watching, c.lost_landmark)
      << "watching " << c.lost_watching << " vs landmark " << c.lost_landmark;
}

// Measured: 57 of 88 kicks from 40–95 cm, 48 of 112 from 95–150 cm, 105 of the 200 (55 and 43
// before the at-rest ball mode, 51 and 36 before the kick bound allowed for the detections' noise;
// docs/kick-far-2026-12-24.md). The reference is the Bayesian observer of the same detections
// under the filter's own kick prior (1 /s, σ 150 cm/s) that does not know when the kick came
// (KickObserver, kick time unknown, true pose): 63 of 88 and 64 of 112 — far off the filter still
// trails what its own model could infer (48 vs 64; far, v_b alone shows 1 kick, the reference
// alone 17). Measured against it: hardly the reading (the observer read as v_b is, by its mean
// velocity over both hypotheses, 62 and 62); in part the robot pose (with the filter's pose
// estimate instead, 59 and 60), and the particles' pose spread, which the reference with each
// particle's own pose walk loses most of the rest to (bench/kick_trace --variants, (d)).
// (Told the kick's frame and weighing it with one frame's prior odds, 3 %, an observer sees 63
// and 51: neither a bound nor the filter's problem, printed for the prior's weight.) Asserted: a
// majority of all 200 (5 trials of margin; a binomial sd is 7) and of the near ones; near, at
// least four fifths of the reference (0.90 measured); the reference sees at least as many as the
// filter in both ranges (a check on the reference); far, at least three fifths of it — a floor
// against regressions at the measured 0.75, not the goal.
TEST_F(KickTracking,
       TheEstimatedSpeedShowsMostWatchedKicksWithinFiveFramesAndTrailsTheReferenceFarOff) {
  const Counts& c = counts_;
  std::cout << "v_b > 100 cm/s within 5 frames of a watched kick: " << c.speed_seen_near << " of "
            << c.near << " from 40-95 cm, " << c.speed_seen_far << " of " << c.far
            << " from 95-150 cm; by the reference observer of the same detections (kick time "
               "unknown, the filter's kick prior, true pose): "
            << c.unknown_seen_near << " and " << c.unknown_seen_far
            << " (with the filter's pose estimate instead: " << c.unknown_estimated_pose_seen_near
            << " and " << c.unknown_estimated_pose_seen_far
            << "; told the kick's frame: " << c.known_seen_near << " and " << c.known_seen_far
            << "; read as v_b is, by its mean velocity over both hypotheses: "
            << c.unknown_mean_velocity_seen_near << " and " << c.unknown_mean_velocity_seen_far
            << "); far, v_b only " << c.far_filter_not_reference << ", reference only "
            << c.far_reference_not_filter << "\n"
            << "; the far trials' ball detected in " << c.far_detections << " of their "
            << 5 * c.far << " first five frames\n"
            << "kicks ruled out by the kick bound at the kick: " << c.far_ruled_out_at_kick
            << " of the far trials; before the kick, the ball and the kicker (17 cm apart) read "
               "over 40 cm apart in "
            << c.read_over_40cm_before << " of " << c.both_seen_before << " frames that saw both\n";
  EXPECT_GT(2 * (c.speed_seen_near + c.speed_seen_far), c.trials)
      << c.speed_seen_near + c.speed_seen_far << " of " << c.trials;
  EXPECT_GT(2 * c.speed_seen_near, c.near) << c.speed_seen_near << " of " << c.near;
  EXPECT_GE(5 * c.speed_seen_near, 4 * c.unknown_seen_near)
      << c.speed_seen_near << " vs the reference's " << c.unknown_seen_near;
  EXPECT_GE(c.unknown_seen_near, c.speed_seen_near);
  EXPECT_GE(c.unknown_seen_far, c.speed_seen_far);
  EXPECT_GE(5 * c.speed_seen_far, 3 * c.unknown_seen_far)
      << c.speed_seen_far << " vs the reference's " << c.unknown_seen_far;
}

// How late, where five frames are not enough: far off the filter's v_b trails the reference at the
// fifth frame (above), and the question is whether it is blind there or slower. Measured: over 100
// cm/s for the first time within 10 frames (1/3 s) in 74 of 88 near and 91 of 112 far, 165 of the
// 200; within 15 frames (0.5 s) 75 and 97 (15 far kicks not by then); at the 15th frame itself 66
// and 86 (the reading can fall back meanwhile); read by the first decision after the kick, which
// comes at a uniform moment within 0.5 s, about 53 and 60. So most far kicks the fifth frame misses
// show a few frames later. What keeps the fifth-frame count far off below the reference's is the
// particles' own pose draws, not the pose estimate (the reference given the filter's mean pose
// sees 59 and 60; with each particle's pose walk added, bench/kick_trace --variants (d), it loses
// most of the rest); docs/kick-far-2026-12-24.md, session 18: a filter that carries each
// particle's ball through its draw reads 62 far at the fifth frame (the reference 64) but with
// 2.5 × and 1.8 × the false alarms at rest, and 41 at this filter's false alarms. Asserted: three
// quarters of all 200 within 10 frames (15 trials of margin; a binomial sd is 5) and a majority of
// the far ones — a description's floor; the five-frame test above is the regression guard.
TEST_F(KickTracking, TheEstimatedSpeedShows165Of200WatchedKicksWithinTenFrames) {
  const Counts& c = counts_;
  std::cout << "v_b > 100 cm/s within 10 frames of a watched kick: " << c.speed_by_10_near
            << " of " << c.near << " from 40-95 cm, " << c.speed_by_10_far << " of " << c.far
            << " from 95-150 cm; within 15 frames (0.5 s): " << c.speed_by_15_near << " and "
            << c.speed_by_15_far << "; at the 15th frame: " << c.speed_at_15_near << " and "
            << c.speed_at_15_far << "; read by the first decision after the kick, at a uniform "
               "moment within its 0.5 s: "
            << std::lround(c.speed_frames_near / 15.0) << " and "
            << std::lround(c.speed_frames_far / 15.0) << " (expected counts)\n";
  EXPECT_GE(4 * (c.speed_by_10_near + c.speed_by_10_far), 3 * c.trials)
      << c.speed_by_10_near + c.speed_by_10_far << " of " << c.trials;
  EXPECT_GT(2 * c.speed_by_10_far, c.far) << c.speed_by_10_far << " of " << c.far;
}

}  // namespace
}  // namespace activesense
