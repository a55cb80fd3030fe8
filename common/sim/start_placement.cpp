// The start regions' feasibility: the share of uniform draws that clear the robot (and the
// opponent's discs), in closed form, and the checks built on it.
#include "sim/start_placement.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <string>

namespace activesense {
namespace {

// Area of the rectangle [-a, a] x [-b, b] inside the disc of radius r at its centre.
double centred_rectangle_disc_area(double a, double b, double r) {
  if (a <= 0.0 || b <= 0.0 || r <= 0.0) return 0.0;
  // One quadrant: the integral over x of min(b, sqrt(r^2 - x^2)), up to min(a, r).
  const double x_end = std::min(a, r);
  const double x_flat = std::min(x_end, r > b ? std::sqrt(r * r - b * b) : 0.0);
  const auto circle = [r](double x) {
    return 0.5 * (x * std::sqrt(std::max(0.0, r * r - x * x)) + r * r * std::asin(x / r));
  };
  return 4.0 * (b * x_flat + circle(x_end) - circle(x_flat));
}

// Share of the rectangle outside the disc: the chance a uniform draw clears it.
double share_outside(double a, double b, double r) {
  return 1.0 - centred_rectangle_disc_area(a, b, r) / (4.0 * a * b);
}

std::string number_text(double v) {
  std::ostringstream os;
  os << std::setprecision(6) << v;
  return os.str();
}

// The largest value of one distance (found by bisection) that keeps the acceptance above the
// minimum, for the error message.
template <class F>
double largest_feasible(double hi, F acceptance_at) {
  double lo = 0.0;
  if (acceptance_at(hi) >= kMinStartAcceptance) return hi;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (acceptance_at(mid) >= kMinStartAcceptance ? lo : hi) = mid;
  }
  return std::floor(lo);
}

}  // namespace

double worst_start_acceptance(const WorldParams& p, bool with_opponent) {
  const double ra = p.half_length_cm() - p.start_min_wall_distance_cm;
  const double rb = p.half_width_cm() - p.start_min_wall_distance_cm;
  const double ba = p.half_length_cm() - p.ball_start_min_wall_distance_cm;
  const double bb = p.half_width_cm() - p.ball_start_min_wall_distance_cm;
  if (ra <= 0.0 || rb <= 0.0 || ba <= 0.0 || bb <= 0.0) return 0.0;
  // Both regions are centred on the field, so a robot (or ball) at the centre leaves the least.
  const double ball = share_outside(ba, bb, p.ball_start_min_robot_distance_cm);
  if (!with_opponent) return ball;
  // The opponent must clear the ball and our robot; the union bound covers both discs.
  const double opponent = share_outside(ra, rb, p.ball_start_min_robot_distance_cm) +
                          share_outside(ra, rb, p.opponent_start_min_robot_distance_cm()) - 1.0;
  return std::min(ball, opponent);
}

Status check_start_placement(const WorldParams& p, bool with_opponent) {
  const auto room = [&](const char* margin_name, double margin) -> Status {
    if (2.0 * margin < p.field_width_cm) return ok_status();
    return error_status("world." + std::string(margin_name) + " (" + number_text(margin) +
                        ") must be below half of world.field_width_cm (" +
                        number_text(p.field_width_cm) + "): no room is left to place the " +
                        (margin_name[0] == 'b' ? "ball" : "robot"));
  };
  if (Status s = room("start_min_wall_distance_cm", p.start_min_wall_distance_cm); !s) return s;
  if (Status s = room("ball_start_min_wall_distance_cm", p.ball_start_min_wall_distance_cm); !s)
    return s;
  if (worst_start_acceptance(p, false) < kMinStartAcceptance) {
    WorldParams q = p;
    const double largest = largest_feasible(p.ball_start_min_robot_distance_cm, [&](double d) {
      q.ball_start_min_robot_distance_cm = d;
      return worst_start_acceptance(q, false);
    });
    return error_status(
        "world.ball_start_min_robot_distance_cm (" +
        number_text(p.ball_start_min_robot_distance_cm) + ") must be at most " +
        number_text(largest) + " on a field of world.field_length_cm " +
        number_text(p.field_length_cm) + " x world.field_width_cm " +
        number_text(p.field_width_cm) + " with world.ball_start_min_wall_distance_cm " +
        number_text(p.ball_start_min_wall_distance_cm) +
        ": farther, a ball is placed in fewer than 1 % of draws from a robot at the centre");
  }
  // The opponent kicks when the ball is within opponent_reach_cm of its nose (grab_window_ahead_cm
  // ahead of its centre), but its body holds the ball off at body radius plus ball radius: a
  // larger body than that leaves it pushing the ball for ever, never kicking.
  if (with_opponent &&
      p.opponent_body_radius_cm + p.ball_radius_cm > p.grab_window_ahead_cm + p.opponent_reach_cm)
    return error_status("with the opponent, world.opponent_body_radius_cm (" +
                        number_text(p.opponent_body_radius_cm) + ") plus world.ball_radius_cm (" +
                        number_text(p.ball_radius_cm) +
                        ") must be at most world.grab_window_ahead_cm (" +
                        number_text(p.grab_window_ahead_cm) + ") plus world.opponent_reach_cm (" +
                        number_text(p.opponent_reach_cm) +
                        "): its body would hold the ball beyond its reach and it would never kick");
  if (with_opponent && worst_start_acceptance(p, true) < kMinStartAcceptance)
    return error_status(
        "with the opponent, world.ball_start_min_robot_distance_cm (" +
        number_text(p.ball_start_min_robot_distance_cm) +
        ") and the opponent's clearance from our robot (the larger of world.body_length_cm (" +
        number_text(p.body_length_cm) + ") and twice world.opponent_body_radius_cm (" +
        number_text(p.opponent_body_radius_cm) +
        ")) leave room for the opponent in fewer than 1 % of " +
        "draws on a field of world.field_length_cm " + number_text(p.field_length_cm) +
        " x world.field_width_cm " + number_text(p.field_width_cm) +
        " with world.start_min_wall_distance_cm " + number_text(p.start_min_wall_distance_cm));
  return ok_status();
}

}  // namespace activesense
