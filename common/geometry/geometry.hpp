// Plane geometry shared by the world, the estimator and the controllers: a 2-D vector, a robot
// pose (x, y in cm, heading in rad) and angle helpers. Value types only; all functions are pure.
#pragma once

#include <cmath>
#include <numbers>

namespace activesense {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double deg_to_rad(double deg) { return deg * kPi / 180.0; }
inline constexpr double rad_to_deg(double rad) { return rad * 180.0 / kPi; }

// Wraps an angle into (-pi, pi]. The branches cover the common case of a small step past ±pi
// without the cost of std::remainder (a hot spot of the particle filter).
inline double wrap_angle(double a) {
  if (a > -kPi && a <= kPi) return a;
  if (a > kPi && a <= 3.0 * kPi) return a - 2.0 * kPi;
  if (a <= -kPi && a > -3.0 * kPi) return a + 2.0 * kPi;
  a = std::remainder(a, 2.0 * kPi);
  return a <= -kPi ? a + 2.0 * kPi : a;
}

// atan2(y, x), by atan's Taylor series in t = y / x when the angle is within atan(1/4) of the
// +x axis: the particle filter's bearing errors, nearly all small (glibc's atan2 took ~140
// instructions a call there, callgrind).
// 13 terms leave a remainder below t²⁷/27 < 6e-18 there, under a quarter ulp; the evaluation
// adds a few ulps at most (tests/geometry). Anywhere else: std::atan2.
inline double atan2_near_axis(double y, double x) {
  if (!(x > 0.0 && x < INFINITY && std::abs(y) <= 0.25 * x)) return std::atan2(y, x);
  if (y == 0.0) return y;  // ±0 as atan2 gives it (the sum below would give +0 for -0)
  const double t = y / x, t2 = t * t;
  double sum = -1.0 / 25.0;
  sum = 1.0 / 23.0 + t2 * sum;
  sum = -1.0 / 21.0 + t2 * sum;
  sum = 1.0 / 19.0 + t2 * sum;
  sum = -1.0 / 17.0 + t2 * sum;
  sum = 1.0 / 15.0 + t2 * sum;
  sum = -1.0 / 13.0 + t2 * sum;
  sum = 1.0 / 11.0 + t2 * sum;
  sum = -1.0 / 9.0 + t2 * sum;
  sum = 1.0 / 7.0 + t2 * sum;
  sum = -1.0 / 5.0 + t2 * sum;
  sum = 1.0 / 3.0 + t2 * sum;
  return t - t * (t2 * sum);
}

struct Vec2 {
  double x = 0.0;
  double y = 0.0;
  Vec2 operator+(Vec2 o) const { return {x + o.x, y + o.y}; }
  Vec2 operator-(Vec2 o) const { return {x - o.x, y - o.y}; }
  Vec2 operator*(double s) const { return {x * s, y * s}; }
  Vec2& operator+=(Vec2 o) {
    x += o.x;
    y += o.y;
    return *this;
  }
  double norm() const { return std::hypot(x, y); }
  double squared_norm() const { return x * x + y * y; }
  double angle() const { return std::atan2(y, x); }
};

inline Vec2 rotate(Vec2 v, double angle_rad) {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  return {c * v.x - s * v.y, s * v.x + c * v.y};
}
inline Vec2 unit(double angle_rad) { return {std::cos(angle_rad), std::sin(angle_rad)}; }

struct Pose {
  double x_cm = 0.0;
  double y_cm = 0.0;
  double theta_rad = 0.0;
  Vec2 position() const { return {x_cm, y_cm}; }
};

// A point given in field coordinates, expressed in the robot's frame (x ahead, y to the left).
inline Vec2 to_robot_frame(const Pose& pose, Vec2 field_point) {
  return rotate(field_point - pose.position(), -pose.theta_rad);
}
// A point given in the robot's frame, expressed in field coordinates.
inline Vec2 to_field_frame(const Pose& pose, Vec2 robot_point) {
  return pose.position() + rotate(robot_point, pose.theta_rad);
}
// Applies a motion (dx ahead, dy left, dtheta) given in the robot's frame at the start.
inline Pose compose(const Pose& pose, const Pose& delta) {
  const Vec2 p = to_field_frame(pose, {delta.x_cm, delta.y_cm});
  return {p.x, p.y, wrap_angle(pose.theta_rad + delta.theta_rad)};
}

}  // namespace activesense
