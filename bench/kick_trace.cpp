// kick_trace: frame by frame around a watched opponent kick from 95–150 cm, what the ball filter
// makes of it next to the reference observer of the same detections — kick time unknown, the
// filter's own kick prior, the true pose (tests/support/kick_trial.hpp;
// docs/kick-far-2026-12-24.md). The trials are the premise test's watched ones
// (tests/estimation/kick_tracking_test.cpp: the same code, seeds and range at the kick). Prints the
// first three far trials frame by frame, then over the far trials of the first N (default 400): how
// often v_b and the observers showed the kick within 5 frames, how often the kick bound had the
// kicked mode shut, and the median kicked share at frame 5, filter vs reference.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "support/kick_trial.hpp"

namespace activesense {
namespace {

struct FrameLog {
  bool detected = false;
  Vec2 z_cm;  // the ball detection in the field frame by the true pose
  bool kick_possible = false;
  double at_least_cm = 0.0;
  double kicked_share = 0.0;       // weighted mean over particles
  double kicked_majority = 0.0;    // weight of the particles whose kicked share exceeds 0.5
  double kicked_speed_cm_s = 0.0;  // weighted mean speed of the kicked mode's mean
  double v_b = 0.0;
  KickReading reference;  // the unknown-kick-time observer (frames 1-5)
};

struct TracedTrial {
  KickTrial trial;
  Vec2 rest_cm;  // the mean of the detections at rest, for the along/across view
  int rest_detections = 0;
  double kick_direction_rad = 0.0;
  std::vector<FrameLog> frames;  // [0]: the frame before the kick; [k]: k frames from it
};

constexpr int kFramesTraced = 5;

TracedTrial trace(std::uint64_t seed) {
  TracedTrial out;
  const WorldParams wp;
  out.frames.resize(kFramesTraced + 1);
  out.trial = run_kick_trial(seed, /*watch=*/true, [&](const KickFrame& f) {
    if (f.after <= 0 && f.ball) {
      Eigen::Matrix2d R;
      const Vec2 z = detection_in_field(f.world.robot.pose, *f.ball, wp, R);
      out.rest_cm = out.rest_cm + z;
      ++out.rest_detections;
    }
    if (f.after == 1) out.kick_direction_rad = f.world.ball.velocity_cm_s.angle();
    if (f.after < 0 || f.after > kFramesTraced) return;
    FrameLog& L = out.frames[f.after];
    if (f.ball) {
      Eigen::Matrix2d R;
      L.detected = true;
      L.z_cm = detection_in_field(f.world.robot.pose, *f.ball, wp, R);
    }
    L.kick_possible = f.kick_possible;
    L.at_least_cm = f.view_before.at_least_cm;
    for (int i = 0; i < f.filter.particle_count(); ++i) {
      const double wi = f.filter.particle_weight(i), p = f.filter.kicked_probability(i);
      const Eigen::Vector4d m = f.filter.kicked_mode_mean(i);
      L.kicked_share += wi * p;
      L.kicked_majority += p > 0.5 ? wi : 0.0;
      L.kicked_speed_cm_s += wi * std::hypot(m(2), m(3));
    }
    L.v_b = f.filter.estimate().ball_velocity_cm_s.norm();
    L.reference = f.unknown_time;
  });
  if (out.rest_detections > 0) out.rest_cm = out.rest_cm * (1.0 / out.rest_detections);
  return out;
}

// Parses a positive count of at most `max`; false on anything else.
bool parse_count(const char* s, long max, int& out) {
  if (!s || !*s) return false;
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s, &end, 10);
  if (errno != 0 || *end != '\0' || v < 1 || v > max) return false;
  out = static_cast<int>(v);
  return true;
}

}  // namespace
}  // namespace activesense

int main(int argc, char** argv) {
  using namespace activesense;
  int trials = 400;
  bool help = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help") {
      help = true;
    } else if (a == "--trials") {
      if (!parse_count(i + 1 < argc ? argv[i + 1] : nullptr, 100000, trials)) {
        std::fprintf(stderr, "kick_trace: --trials needs a count from 1 to 100000, got '%s'\n",
                     i + 1 < argc ? argv[i + 1] : "");
        return 2;
      }
      ++i;
    } else {
      std::fprintf(stderr, "kick_trace: unknown argument '%s' (see --help)\n", argv[i]);
      return 2;
    }
  }
  if (help) {
    std::printf(
        "usage: kick_trace [--trials N]\n\nFrame by frame around a watched opponent kick from "
        "95-150 cm (the premise test's trials): the ball filter's kicked share, v_b and kick "
        "bound next to the reference observer of the same detections (kick time unknown, the "
        "filter's kick prior, the true pose); then totals over the far trials of the first N "
        "seeds (default 400, at most 100000).\n");
    return 0;
  }
  int far = 0, filter_seen = 0, reference_seen = 0, estimated_pose_seen = 0, known_seen = 0;
  int mean_velocity_seen = 0, bound_shut_at_kick = 0, shut_frames = 0;
  std::vector<double> filter_share5, reference_share5;
  for (int i = 0; i < trials; ++i) {
    const std::uint64_t seed = 77000 + 10 * static_cast<std::uint64_t>(i);
    const TracedTrial r = trace(seed);
    const KickTrial& t = r.trial;
    if (t.kick_range_cm < 95.0 || t.kick_range_cm > 150.0) continue;
    ++far;
    filter_seen += t.speed_seen;
    reference_seen += t.unknown_time_seen;
    estimated_pose_seen += t.unknown_time_estimated_pose_seen;
    known_seen += t.known_time_seen;
    mean_velocity_seen += t.unknown_time_mean_velocity_seen;
    for (int k = 1; k <= kFramesTraced; ++k) shut_frames += !r.frames[k].kick_possible;
    bound_shut_at_kick += !r.frames[1].kick_possible;
    filter_share5.push_back(r.frames[kFramesTraced].kicked_share);
    reference_share5.push_back(r.frames[kFramesTraced].reference.kicked_probability);
    if (far > 3) continue;
    std::printf("seed %llu, %.0f cm when the conditions part; frame 0 is the one before the kick\n",
                static_cast<unsigned long long>(seed), t.kick_range_cm);
    std::printf(
        "frame  detection (along, across the kick from the rest mean, cm)  kick bound cm  "
        "kicks expected  kicked share  particles > 0.5  kicked |v|  v_b  | reference share  |v|\n");
    const double c = std::cos(r.kick_direction_rad), s = std::sin(r.kick_direction_rad);
    for (int k = 0; k <= kFramesTraced; ++k) {
      const FrameLog& L = r.frames[k];
      char det[64] = "none";
      if (L.detected) {
        const double dx = L.z_cm.x - r.rest_cm.x, dy = L.z_cm.y - r.rest_cm.y;
        std::snprintf(det, sizeof det, "%6.1f %6.1f", c * dx + s * dy, c * dy - s * dx);
      }
      std::printf("%5d  %-13s  %6.0f  %3s  %6.3f  %6.3f  %5.0f  %5.0f  | %6.3f  %5.0f\n", k, det,
                  L.at_least_cm, L.kick_possible ? "yes" : "no", L.kicked_share, L.kicked_majority,
                  L.kicked_speed_cm_s, L.v_b, L.reference.kicked_probability,
                  L.reference.velocity_cm_s.norm());
    }
  }
  const auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
  };
  std::printf(
      "far trials (95-150 cm when the conditions part) of the first %d: %d; shown within 5 "
      "frames by v_b > 100 cm/s: filter %d; reference (kick time unknown, true pose) %d, the same "
      "with the filter's pose %d, read by its mean velocity as v_b %d, told the kick's frame %d; "
      "kicks shut off by the bound at the kick frame in %d, in %d of the %d frames 1-5; median "
      "kicked share at frame 5: filter %.3f, reference %.3f\n",
      trials, far, filter_seen, reference_seen, estimated_pose_seen, mean_velocity_seen, known_seen,
      bound_shut_at_kick, shut_frames, 5 * far, median(filter_share5), median(reference_share5));
  return 0;
}
