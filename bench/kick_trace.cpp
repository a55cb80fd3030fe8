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
#include <limits>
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
// The reference observer with one or more of the filter's approximations (ModelApproximations).
struct Variant {
  std::string name;
  ModelApproximations a;
  FilterParams fp{};
};

ModelApproximations all_approximations() {
  ModelApproximations a;
  a.process_noise = a.one_kicked_gaussian = a.gate = a.kicks_during_rest = a.exit_rate = true;
  a.filter_order = a.deferred_prediction = a.kick_bound = true;
  return a;
}

// The whole stack with one part taken out, the same in the tables without and with (d): the name
// after "but" and what is taken out.
struct LeaveOut {
  const char* name;
  void (*take_out)(ModelApproximations&);
};
const LeaveOut kLeaveOuts[] = {
    {"(b, e)", [](ModelApproximations& a) { a.one_kicked_gaussian = a.exit_rate = false; }},
    {"(c)", [](ModelApproximations& a) { a.gate = false; }},
    {"(e1, e)", [](ModelApproximations& a) { a.kicks_during_rest = a.exit_rate = false; }},
    {"(e)", [](ModelApproximations& a) { a.exit_rate = false; }},
    {"(f)", [](ModelApproximations& a) { a.filter_order = false; }},
    {"(g)", [](ModelApproximations& a) { a.deferred_prediction = false; }},
    {"(h)", [](ModelApproximations& a) { a.kick_bound = false; }},
};

std::vector<Variant> variants() {
  std::vector<Variant> v;
  const auto add = [&](const std::string& name, auto&& set) {
    ModelApproximations a;
    set(a);
    v.push_back({name, a});
  };
  add("reference (none)", [](ModelApproximations&) {});
  add("(a) process noise", [](ModelApproximations& a) { a.process_noise = true; });
  add("(a1) noise on rolling only",
      [](ModelApproximations& a) { a.process_noise_rolling_only = true; });
  add("(a2) noise on kicked only",
      [](ModelApproximations& a) { a.process_noise_kicked_only = true; });
  add("(a3) velocity prior only", [](ModelApproximations& a) { a.velocity_prior_only = true; });
  add("(a4) accel noise only", [](ModelApproximations& a) { a.acceleration_noise_only = true; });
  add("(b) one kicked Gaussian", [](ModelApproximations& a) { a.one_kicked_gaussian = true; });
  add("(c) gate", [](ModelApproximations& a) { a.gate = true; });
  add("(e1) kicks during the rest", [](ModelApproximations& a) { a.kicks_during_rest = true; });
  add("(e) b + e1 + exit rate", [](ModelApproximations& a) {
    a.one_kicked_gaussian = a.kicks_during_rest = a.exit_rate = true;
  });
  add("(f) filter's order", [](ModelApproximations& a) { a.filter_order = true; });
  add("(g) deferred prediction", [](ModelApproximations& a) { a.deferred_prediction = true; });
  add("(h) kick bound", [](ModelApproximations& a) { a.kick_bound = true; });
  add("(a)+(b)", [](ModelApproximations& a) { a.process_noise = a.one_kicked_gaussian = true; });
  add("(b)+(e1)",
      [](ModelApproximations& a) { a.one_kicked_gaussian = a.kicks_during_rest = true; });
  add("(a)+(e1)", [](ModelApproximations& a) { a.process_noise = a.kicks_during_rest = true; });
  add("(a3) + kick resets velocity",
      [](ModelApproximations& a) { a.velocity_prior_only = a.kick_resets_velocity = true; });
  add("(a) + kick resets velocity",
      [](ModelApproximations& a) { a.process_noise = a.kick_resets_velocity = true; });
  const auto with_fp = [&](const char* name, double velocity_prior_sd, double accel_sd) {
    ModelApproximations a;
    a.process_noise = true;
    Variant x{name, a};
    x.fp.ball_initial_velocity_sd_cm_s = velocity_prior_sd;
    x.fp.ball_accel_sd_cm_s2 = accel_sd;
    v.push_back(x);
  };
  with_fp("(a) velocity prior 5", 5.0, 40.0);
  with_fp("(a) velocity prior 0", 0.0, 40.0);
  with_fp("(a) accel sd 20", 20.0, 20.0);
  with_fp("(a) accel sd 80", 20.0, 80.0);
  add("all", [](ModelApproximations& a) { a = all_approximations(); });
  // The whole stack with some taken out (or, for the kick reset, one more added).
  const auto all_but = [&](const std::string& name, auto&& change) {
    add(name, [&](ModelApproximations& a) {
      a = all_approximations();
      change(a);
    });
  };
  all_but("all but (a), (e)",
          [](ModelApproximations& a) { a.process_noise = a.exit_rate = false; });
  all_but("all + kick resets velocity",
          [](ModelApproximations& a) { a.kick_resets_velocity = true; });
  all_but("all but (a)", [](ModelApproximations& a) { a.process_noise = false; });
  for (const LeaveOut& l : kLeaveOuts)
    all_but(std::string("all but ") + l.name, l.take_out);
  return v;
}

// (d) the particles' pose spread: kParticles observers, each reading the detections through its own
// pose, which walks away from the true one by the filter's motion noise (apply_motion) frame by
// frame, weighted by their ball evidence as particles are (no resampling, no landmarks); v_b's
// reading: the weighted mean of each one's more probable mode's velocity over 100 cm/s.
constexpr int kParticles = 200;  // the filter's particle_count

struct PoseSpread {
  std::vector<KickModelObserver> obs;
  std::vector<Pose> error;  // each observer's pose error (field frame offset, heading)
  Rng rng{0};               // the pose walks' draws: the same for every model (common numbers)
  bool seen = false;
};

void pose_spread_frame(PoseSpread& ps, const KickFrame& f, const FilterParams& fp,
                       const WorldParams& wp, bool predicted, Rng& rng) {
  const Pose& odo = f.observation.odometry;
  const double dist_m = std::hypot(odo.x_cm, odo.y_cm) / 100.0;
  const double scale = fp.motion_noise_scale;
  const double sd_along = scale * wp.odometry_along_sd_cm_per_m * std::sqrt(dist_m);
  const double sd_across = scale * wp.odometry_across_sd_cm_per_m * std::sqrt(dist_m);
  const double sd_head =
      scale * std::hypot(wp.odometry_heading_sd_rad_per_m * std::sqrt(dist_m),
                         wp.odometry_turn_sd_per_rad * std::sqrt(std::abs(odo.theta_rad)));
  const Pose truth = f.world.robot.pose;
  double total = 0.0, top = -std::numeric_limits<double>::infinity();
  for (KickModelObserver& o : ps.obs) top = std::max(top, o.log_evidence());
  Eigen::Vector2d v_b = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < ps.obs.size(); ++i) {
    Pose& e = ps.error[i];
    const double a = sd_along * rng.normal(), b = sd_across * rng.normal();
    const double c = std::cos(truth.theta_rad), s = std::sin(truth.theta_rad);
    e.x_cm += c * a - s * b;
    e.y_cm += s * a + c * b;
    e.theta_rad += sd_head * rng.normal();
    const Pose pose{truth.x_cm + e.x_cm, truth.y_cm + e.y_cm, truth.theta_rad + e.theta_rad};
    std::vector<Vec2> z;
    std::vector<Eigen::Matrix2d> R;
    if (f.ball) {
      Eigen::Matrix2d Ri;
      z.push_back(detection_in_field(pose, *f.ball, wp, Ri));
      R.push_back(Ri);
    }
    ps.obs[i].frame(f.after, f.kick_possible, predicted, z, R);
  }
  top = -std::numeric_limits<double>::infinity();
  for (KickModelObserver& o : ps.obs) top = std::max(top, o.log_evidence());
  for (KickModelObserver& o : ps.obs) {
    const double w = std::exp(o.log_evidence() - top);
    total += w;
    v_b += w * o.more_probable_velocity_cm_s();
  }
  if (f.after >= 1 && f.after <= kFramesTraced && (v_b / total).norm() > 100.0) ps.seen = true;
}

// The premise test's 200 watched trials (40-150 cm when the conditions part, seeds as the test's):
// near and far counts of v_b, of the reference and of each variant seeing the kick within 5 frames.
int measure_variants() {
  const WorldParams wp;
  const FilterParams fp;
  const std::vector<Variant> vs = variants();
  std::vector<int> near_seen(vs.size()), far_seen(vs.size()), rest_alarms(vs.size()),
      disagree(vs.size());
  std::vector<std::vector<double>> share0(vs.size()), rolling_sd0(vs.size());
  // (d) on the reference's model, with (a), and on all the approximations with each left out.
  std::vector<Variant> spread_models;
  const auto spread_model = [&](const std::string& name, auto&& set) {
    Variant x{name, {}};
    set(x.a);
    spread_models.push_back(x);
  };
  spread_model("(d) pose spread", [](ModelApproximations&) {});
  spread_model("(d) at the world's motion noise", [](ModelApproximations&) {});
  spread_models.back().fp.motion_noise_scale = 1.0;
  spread_model("(d) at half of it", [](ModelApproximations&) {});
  spread_models.back().fp.motion_noise_scale = 0.5;
  spread_model("(a)+(d)", [](ModelApproximations& a) { a.process_noise = true; });
  spread_model("all + (d)", [](ModelApproximations& a) { a = all_approximations(); });
  // The whole stack with (d), some of it taken out.
  const auto spread_all_but = [&](const std::string& name, auto&& change) {
    spread_model(name, [&](ModelApproximations& a) {
      a = all_approximations();
      change(a);
    });
  };
  spread_all_but("all + (d) but (a)", [](ModelApproximations& a) { a.process_noise = false; });
  spread_all_but("all + (d) but (a) velocity prior", [](ModelApproximations& a) {
    a.process_noise = false;
    a.acceleration_noise_only = true;
  });
  spread_all_but("all + (d) but (a), (e)",
                 [](ModelApproximations& a) { a.process_noise = a.exit_rate = false; });
  spread_model("all + (d), the world's motion noise",
               [](ModelApproximations& a) { a = all_approximations(); });
  spread_models.back().fp.motion_noise_scale = 1.0;
  for (const LeaveOut& l : kLeaveOuts)
    spread_all_but(std::string("all + (d) but ") + l.name, l.take_out);
  std::vector<int> spread_near(spread_models.size()), spread_far(spread_models.size());
  int trials = 0, near = 0, far = 0, filter_near = 0, filter_far = 0, ref_near = 0, ref_far = 0;
  for (int i = 0; trials < 200; ++i) {
    const std::uint64_t seed = 77000 + 10 * static_cast<std::uint64_t>(i);
    std::vector<KickModelObserver> obs;
    for (const Variant& v : vs) obs.emplace_back(v.fp, wp, v.a);
    std::vector<PoseSpread> spread(spread_models.size());
    for (std::size_t k = 0; k < spread.size(); ++k) {
      spread[k].rng = Rng(seed + 99);
      for (int i = 0; i < kParticles; ++i)
        spread[k].obs.emplace_back(spread_models[k].fp, wp, spread_models[k].a);
      spread[k].error.assign(kParticles, Pose{});
    }
    std::vector<bool> seen(vs.size(), false), alarm(vs.size(), false);
    std::vector<double> s0(vs.size()), sd0(vs.size());
    const KickTrial t = run_kick_trial(seed, /*watch=*/true, [&](const KickFrame& f) {
      if (f.after > kFramesTraced) return;
      bool predicted = false;
      std::vector<Vec2> real_z, all_z;
      std::vector<Eigen::Matrix2d> real_R, all_R;
      for (int k = 0; k < f.observation.detection_count; ++k) {
        const Detection& d = f.observation.detections[k];
        predicted |= d.object != ObjectId::kOpponent;
        if (d.object != ObjectId::kBall) continue;
        Eigen::Matrix2d R;
        const Vec2 z = detection_in_field(f.world.robot.pose, d, wp, R);
        all_z.push_back(z);
        all_R.push_back(R);
        if (&d == f.ball) {
          real_z.push_back(z);
          real_R.push_back(R);
        }
      }
      for (std::size_t k = 0; k < spread.size(); ++k)
        pose_spread_frame(spread[k], f, spread_models[k].fp, wp, predicted, spread[k].rng);
      for (std::size_t v = 0; v < vs.size(); ++v) {
        const bool all = vs[v].a.gate;
        obs[v].frame(f.after, f.kick_possible, predicted, all ? all_z : real_z,
                     all ? all_R : real_R);
        const KickReading r = obs[v].reading();
        if (f.after >= 1) seen[v] = seen[v] || r.seen;
        if (f.after <= 0) alarm[v] = alarm[v] || r.seen;
        if (f.after == 0) {
          s0[v] = r.kicked_probability;
          sd0[v] = obs[v].rolling_velocity_sd_cm_s();
        }
      }
    });
    if (t.kick_range_cm < 40.0 || t.kick_range_cm > 150.0) continue;
    ++trials;
    const bool is_near = t.kick_range_cm < 95.0;
    (is_near ? near : far) += 1;
    (is_near ? filter_near : filter_far) += t.speed_seen;
    (is_near ? ref_near : ref_far) += t.unknown_time_seen;
    for (std::size_t k = 0; k < spread.size(); ++k)
      (is_near ? spread_near : spread_far)[k] += spread[k].seen;
    for (std::size_t v = 0; v < vs.size(); ++v) {
      (is_near ? near_seen : far_seen)[v] += seen[v];
      rest_alarms[v] += alarm[v];
      disagree[v] += seen[v] != t.unknown_time_seen;
      share0[v].push_back(s0[v]);
      rolling_sd0[v].push_back(sd0[v]);
    }
  }
  std::printf("the premise test's 200 watched trials: %d near (40-95 cm), %d far (95-150 cm)\n",
              near, far);
  const auto median = [](std::vector<double> x) {
    std::sort(x.begin(), x.end());
    return x.empty() ? 0.0 : x[x.size() / 2];
  };
  std::printf("%-30s %5s %5s  %s\n", "seen within 5 frames by", "near", "far",
              "| trials read as kicked in the rest second, differing from the reference; at the "
              "frame before the kick, median: kicked share, rolling velocity sd cm/s");
  std::printf("%-30s %5d %5d\n", "the filter's v_b", filter_near, filter_far);
  std::printf("%-30s %5d %5d\n", "KickObserver (kick time unknown)", ref_near, ref_far);
  for (std::size_t v = 0; v < vs.size(); ++v)
    std::printf("%-30s %5d %5d  | %3d %3d  %.3f %5.1f\n", vs[v].name.c_str(), near_seen[v], far_seen[v],
                rest_alarms[v], disagree[v], median(share0[v]), median(rolling_sd0[v]));
  for (std::size_t k = 0; k < spread_models.size(); ++k)
    std::printf("%-30s %5d %5d\n", spread_models[k].name.c_str(), spread_near[k], spread_far[k]);
  return 0;
}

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
  bool help = false, variants_only = false, trials_given = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help") {
      help = true;
    } else if (a == "--variants") {
      variants_only = true;
    } else if (a == "--trials") {
      if (!parse_count(i + 1 < argc ? argv[i + 1] : nullptr, 100000, trials)) {
        std::fprintf(stderr, "kick_trace: --trials needs a count from 1 to 100000, got '%s'\n",
                     i + 1 < argc ? argv[i + 1] : "");
        return 2;
      }
      ++i;
      trials_given = true;
    } else {
      std::fprintf(stderr, "kick_trace: unknown argument '%s' (see --help)\n", argv[i]);
      return 2;
    }
  }
  if (help) {
    std::printf(
        "usage: kick_trace [--trials N] [--variants]\n\nFrame by frame around a watched opponent "
        "kick from "
        "95-150 cm (the premise test's trials): the ball filter's kicked share, v_b and kick "
        "bound next to the reference observer of the same detections (kick time unknown, the "
        "filter's kick prior, the true pose); then totals over the far trials of the first N "
        "seeds (default 400, at most 100000).\n\n--variants: instead, on the premise test's 200 "
        "watched trials, the near and far counts of the reference observer with each of the "
        "filter's approximations added (ModelApproximations in tests/support/kick_trial.hpp).\n");
    return 0;
  }
  if (variants_only && trials_given) {
    std::fprintf(stderr,
                 "kick_trace: --variants reads the premise test's 200 trials; --trials does not "
                 "apply\n");
    return 2;
  }
  if (variants_only) return measure_variants();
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
