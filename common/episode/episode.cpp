// The episode loop; see episode.hpp. The order inside one frame: head and motion commands from the
// current estimate, one world step, the estimator update, then the end conditions.
#include "episode/episode.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <string>
#include <utility>

#include "episode/entropy_prediction.hpp"
#include "estimation/opponent_view.hpp"

namespace activesense {
namespace {

nlohmann::json pose_json(const Pose& p) {
  return {std::round(p.x_cm * 100) / 100, std::round(p.y_cm * 100) / 100,
          std::round(p.theta_rad * 1e4) / 1e4};
}
nlohmann::json vec_json(Vec2 v) {
  return {std::round(v.x * 100) / 100, std::round(v.y * 100) / 100};
}

}  // namespace

std::string_view outcome_name(Outcome o) {
  switch (o) {
    case Outcome::kGoal:
      return "goal";
    case Outcome::kMiss:
      return "miss";
    case Outcome::kKickFailure:
      return "kick_failure";
    case Outcome::kLostBall:
      return "lost_ball";
    case Outcome::kTimeLimit:
      return "time_limit";
  }
  return "unknown";
}

bool is_blind_ball_look(SensingAction action, bool ball_seen, bool ball_hidden_by_opponent,
                        bool holding) {
  return action == SensingAction::kLookAtBall && !ball_seen && !ball_hidden_by_opponent && !holding;
}

double miss_reward(const RewardParams& r, double m) {
  if (!(m < r.miss_far_distance_cm)) return r.miss_far;
  return r.miss_at_post +
         (r.miss_far - r.miss_at_post) * (std::max(0.0, m) / r.miss_far_distance_cm);
}

Result<EpisodeResult> run_episode(const EpisodeConfig& cfg, SensingPolicy& policy,
                                  std::uint64_t seed, const TraceOptions& trace) {
  const WorldParams& wp = cfg.world;
  const FieldGeometry field = make_field_geometry(wp);
  Rng start_rng(derive_seed(seed, 0, static_cast<std::uint64_t>(EpisodeStream::kStart)));
  Rng world_rng(derive_seed(seed, 0, static_cast<std::uint64_t>(EpisodeStream::kWorld)));
  Rng filter_rng(derive_seed(seed, 0, static_cast<std::uint64_t>(EpisodeStream::kFilter)));
  Rng policy_rng(derive_seed(seed, 0, static_cast<std::uint64_t>(EpisodeStream::kPolicy)));
  Rng prediction_rng(derive_seed(seed, 0, static_cast<std::uint64_t>(EpisodeStream::kPrediction)));

  auto start =
      make_start_world(wp, cfg.opponent, start_rng, cfg.placement ? &*cfg.placement : nullptr);
  if (!start) return start.error_value("episode " + std::to_string(seed) + ": ");
  World world = std::move(start.value());
  // The initial belief is offset from the truth by a typical error, then spread around that centre.
  const Pose& truth = world.robot.pose;
  const Pose centre{
      truth.x_cm + cfg.filter.initial_belief_sd_cm * start_rng.normal(),
      truth.y_cm + cfg.filter.initial_belief_sd_cm * start_rng.normal(),
      wrap_angle(truth.theta_rad + cfg.filter.initial_belief_sd_rad * start_rng.normal())};
  const Vec2 ball_rel = to_robot_frame(truth, world.ball.position_cm);
  const double d0 = ball_rel.norm();
  const Detection first_ball{
      ObjectId::kBall,
      std::max(wp.min_range_cm,
               d0 + std::sqrt(wp.ball_range_variance_cm2 + wp.ball_range_variance_per_cm * d0) *
                        start_rng.normal()),
      wrap_angle(ball_rel.angle() + wp.ball_bearing_sd_rad * start_rng.normal()), false};
  // The robot knows whether it plays alone: only an opponent kicks the ball (our own kick ends the
  // episode), so only then does its filter expect kicks.
  BallPoseFilter filter(wp, cfg.filter, field, cfg.opponent);
  filter.reset(centre, &first_ball, filter_rng);
  MotionController motion(wp, cfg.control, field);
  motion.reset();
  policy.begin_episode();

  EpisodeResult result;
  result.seed = seed;
  const double dt = wp.frame_dt_s();
  const auto max_frames = static_cast<std::int64_t>(std::llround(cfg.episode.time_limit_s / dt));
  const double cap = cfg.episode.opponent_distance_cap_cm;
  // o_d, o_u and, for the filter's kicked mode, a lower bound on the opponent's distance from the
  // ball (unknown, 0, at the start).
  OpponentView opp = initial_opponent_view(cap);
  double since_ball_seen_s = 0.0;
  int blind_ball_looks = 0;
  bool ball_seen_this_decision = false;
  bool ball_hidden_this_decision = false;  // the opponent was seen where the ball was looked for
  SensingAction action = SensingAction::kLookAtBall;
  Estimate est = filter.estimate();

  const auto augmented_state = [&]() {
    const Entropies h = filter.entropies(filter_rng);
    est = filter.estimate();
    AugmentedState s;
    s.ball_distance_cm = est.ball_relative_cm.norm();
    s.ball_bearing_rad = est.ball_relative_cm.angle();
    s.goal_bearing_rad = est.goal_bearing_rad;
    s.robot_entropy = h.robot;
    s.ball_entropy = h.ball;
    s.goal_bearing_entropy = h.goal_bearing;
    s.pan_rad = world.robot.pan_rad;  // the robot knows its own joint angle
    s.target_pan_rad = target_pans(est, field, wp);
    s.ball_speed_cm_s = est.ball_velocity_cm_s.norm();
    s.opponent_distance_cm = opp.distance_cm;
    s.opponent_free_distance_cm = opp.free_distance_cm;
    s.ball_held = est.ball_held;
    return s;
  };

  std::optional<Outcome> outcome;
  double terminal_reward = 0.0;
  for (std::int64_t frame = 0;; ++frame) {
    if (outcome || frame % cfg.episode.frames_per_decision == 0) {
      const AugmentedState s = augmented_state();
      if (!result.actions.empty()) {
        // Close the previous sample. Looking at the ball for a whole decision without seeing it
        // counts toward the blind-look rule; anything else breaks the run.
        const bool blind = is_blind_ball_look(action, ball_seen_this_decision,
                                              ball_hidden_this_decision, motion.holding());
        blind_ball_looks = blind ? blind_ball_looks + 1 : 0;
        if (!outcome && blind_ball_looks >= cfg.episode.lost_ball_after_blind_looks) {
          outcome = Outcome::kLostBall;
          terminal_reward = cfg.reward.lost_ball;
        }
        result.rewards.push_back(cfg.reward.step_cost + (outcome ? terminal_reward : 0.0));
      }
      result.states.push_back(s);
      if (outcome) break;
      if (policy.wants_entropy_predictions())
        policy.set_entropy_predictions(
            predict_entropies(filter, {s.robot_entropy, s.ball_entropy, s.goal_bearing_entropy},
                              field, wp, prediction_rng));
      action = policy.choose(s, policy_rng);
      result.actions.push_back(action);
      ball_seen_this_decision = false;
      ball_hidden_this_decision = false;
      if (trace.out) {
        nlohmann::json j = {{"decision", result.actions.size() - 1},
                            {"t_s", frame * dt},
                            {"action", name_of(action)},
                            {"d_b", s.ball_distance_cm},
                            {"theta_b", s.ball_bearing_rad},
                            {"H_r", s.robot_entropy},
                            {"H_b", s.ball_entropy},
                            {"H_theta_g", s.goal_bearing_entropy},
                            {"theta_g", s.goal_bearing_rad},
                            {"v_b", s.ball_speed_cm_s},
                            {"o_d", s.opponent_distance_cm},
                            {"o_u", s.opponent_free_distance_cm},
                            {"ball_held", s.ball_held}};
        *trace.out << j.dump() << '\n';
      }
    }

    Commands cmd;
    const HeadCommand head =
        pace_head(head_command(action, est, field, wp), world.robot.pan_rad, wp);
    cmd.target_pan_rad = head.pan_rad;
    cmd.tilt_rad = head.tilt_rad;
    cmd.head_tracks_ball = head.tracks_ball;
    motion.command(est, cmd);
    const FrameResult fr = step(world, wp, field, cmd, world_rng);
    motion.on_event(fr.event);
    if (fr.opponent_kicked && result.opponent_kick_decision < 0)
      result.opponent_kick_decision = static_cast<int>(result.actions.size()) - 1;
    const bool kicks_expected = kick_possible(opp, cfg.filter);
    filter.set_kick_possible(kicks_expected);
    filter.update(fr.observation, filter_rng);
    if (fr.event == FrameEvent::kGrabbed) filter.on_grabbed(filter_rng);
    if (fr.event == FrameEvent::kGrabMissed) filter.on_grab_missed();

    // What the camera told the robot about the ball and the opponent.
    bool ball_seen = false;
    for (int k = 0; k < fr.observation.detection_count; ++k)
      ball_seen |= fr.observation.detections[k].object == ObjectId::kBall;
    ball_seen_this_decision |= ball_seen;
    ball_hidden_this_decision |= fr.observation.ball_hidden_by_opponent;
    since_ball_seen_s = (ball_seen || motion.holding()) ? 0.0 : since_ball_seen_s + dt;
    update_opponent_view(opp, fr.observation, action == SensingAction::kLookAtBall,
                         filter.estimate().ball_relative_cm, wp, cap);
    if (trace.out) {
      nlohmann::json dets = nlohmann::json::array();
      for (int k = 0; k < fr.observation.detection_count; ++k) {
        const Detection& d = fr.observation.detections[k];
        dets.push_back({{"object", static_cast<int>(d.object)},
                        {"range_cm", d.range_cm},
                        {"bearing_rad", d.bearing_rad},
                        {"false_positive", d.false_positive}});
      }
      const Estimate e = filter.estimate();
      *trace.out << nlohmann::json{{"frame", frame},
                                   {"t_s", (frame + 1) * dt},
                                   {"true_pose", pose_json(world.robot.pose)},
                                   {"est_pose", pose_json(e.pose)},
                                   {"true_ball", vec_json(world.ball.position_cm)},
                                   {"true_ball_velocity", vec_json(world.ball.velocity_cm_s)},
                                   {"est_ball", vec_json(e.ball_cm)},
                                   {"est_ball_velocity", vec_json(e.ball_velocity_cm_s)},
                                   {"pan_rad", world.robot.pan_rad},
                                   {"blurred", fr.observation.blurred},
                                   {"detections", dets},
                                   {"action", name_of(action)},
                                   {"event", static_cast<int>(fr.event)},
                                   {"true_opponent", pose_json(world.opponent.pose)},
                                   {"opponent_kicked", fr.opponent_kicked},
                                   {"opponent_ball_hit_robot", fr.opponent_ball_hit_robot},
                                   {"ball_kicked_by_opponent", world.ball.kicked_by_opponent},
                                   {"ball_hidden_by_opponent",
                                    fr.observation.ball_hidden_by_opponent},
                                   {"blind_ball_looks", blind_ball_looks},
                                   {"opponent_at_least_cm", opp.at_least_cm},
                                   {"kicks_expected", kicks_expected}}
                        .dump()
                 << '\n';
    }

    switch (fr.event) {
      case FrameEvent::kLegsTouchedBall:
      case FrameEvent::kKickFailed:
        outcome = Outcome::kKickFailure;
        terminal_reward = cfg.reward.kick_failure;
        break;
      case FrameEvent::kKicked: {
        const KickResult k =
            roll_kicked_ball(world.ball.position_cm, fr.kick_velocity_cm_s, wp, &world.opponent);
        outcome = k.goal ? Outcome::kGoal : Outcome::kMiss;
        result.miss_distance_cm = k.miss_distance_cm;
        terminal_reward = k.goal ? cfg.reward.goal : miss_reward(cfg.reward, k.miss_distance_cm);
        break;
      }
      default:
        break;
    }
    if (!outcome && since_ball_seen_s >= cfg.episode.lost_ball_after_s) {
      outcome = Outcome::kLostBall;
      terminal_reward = cfg.reward.lost_ball;
    }
    if (!outcome && frame + 1 >= max_frames) {
      outcome = Outcome::kTimeLimit;
      terminal_reward = cfg.reward.time_limit;
    }
    est = filter.estimate();
    result.duration_s = (frame + 1) * dt;
  }
  result.outcome = *outcome;
  if (result.outcome != Outcome::kMiss) result.miss_distance_cm = 0.0;
  for (double r : result.rewards) result.total_return += r;
  return result;
}

}  // namespace activesense
