// Strategy comparisons and baseline sweeps; see evaluation.hpp.
#include "evaluation/evaluation.hpp"

#include <iostream>

#include "policy/policy_file.hpp"

namespace activesense {

Result<std::unique_ptr<SensingPolicy>> make_policy_from_spec(const std::string& spec,
                                                             const ExperimentConfig& c) {
  using R = Result<std::unique_ptr<SensingPolicy>>;
  if (spec == "random") return R(make_random_policy());
  if (spec == "ball") return R(make_always_policy(SensingAction::kLookAtBall));
  if (spec == "panning") return R(make_panning_policy(c.panning));
  if (spec == "pointing") return R(make_pointing_policy(c.pointing));
  if (spec == "greedy") return R(make_greedy_entropy_policy(c.greedy));
  if (auto a = action_named(spec.rfind("always-", 0) == 0 ? spec.substr(7) : ""))
    return R(make_always_policy(*a));
  if (spec.rfind("ball-near:", 0) == 0) {  // a diagnostic: the baselines' near-ball rule on top
    auto inner = make_policy_from_spec(spec.substr(10), c);
    if (!inner) return inner;
    return R(make_ball_near_policy(std::move(inner.value()), c.pointing.always_ball_within_cm));
  }
  if (spec.rfind("opponent-near:", 0) == 0) {  // a diagnostic: ball looks while o_d is small
    // Without the opponent o_d only shrinks from its cap: the rule would mean nothing.
    if (!c.episode.opponent)
      return R::failure("'" + spec + "': opponent-near: needs the opponent (--opponent)");
    auto inner = make_policy_from_spec(spec.substr(14), c);
    if (!inner) return inner;
    return R(make_opponent_near_policy(std::move(inner.value()), c.pointing.always_ball_within_cm));
  }
  if (spec.size() > 5 && spec.substr(spec.size() - 5) == ".json") {
    auto file = read_policy_file(spec);
    if (!file) return R::failure(file.error());
    if (file->policy.basis.opponent != c.episode.opponent)
      std::cerr << "note: policy basis " << file->policy.basis.id() << " used "
                << (c.episode.opponent ? "with" : "without") << " an opponent\n";
    return R(make_linear_policy(std::move(file.value().policy)));
  }
  return R::failure(
      "a policy must be random, ball, panning, pointing, greedy, always-ACTION, a .json policy "
      "file, ball-near:POLICY or opponent-near:POLICY, got '" +
      spec + "'");
}

Result<Protocol> protocol_named(const std::string& name) {
  if (name == "random") return Protocol::kRandomStarts;
  if (name == "robot") return Protocol::kRobot;
  return Result<Protocol>::failure("protocol must be random or robot, got '" + name + "'");
}

// Field frame: x toward the target goal (goal line at +220 cm), y to the left. Robot starts face
// across or along the field so that the goal is rarely in view at the start.
std::vector<Pose> robot_protocol_robot_starts() {
  return {{60.0, 100.0, -1.5707963}, {60.0, -100.0, 1.5707963}, {20.0, 0.0, 0.0}};
}
std::vector<Vec2> robot_protocol_ball_positions() {
  return {{150.0, 0.0}, {120.0, 60.0}, {120.0, -60.0}, {80.0, 30.0}, {170.0, -40.0}};
}

namespace {

template <std::size_t N>
std::size_t bin_of(const std::array<double, N>& edges, double value) {
  std::size_t bin = 0;
  while (bin < N && value >= edges[bin]) ++bin;
  return bin;
}

template <std::size_t N, std::size_t B>
nlohmann::json profile_json(const std::array<double, N>& edges,
                            const std::array<ActionProfile::Counts, B>& counts) {
  static_assert(B == N + 1);
  nlohmann::json profile = nlohmann::json::array();
  for (std::size_t bin = 0; bin < B; ++bin) {
    nlohmann::json row = {{"from_cm", bin == 0 ? 0.0 : edges[bin - 1]}};
    row["to_cm"] = bin < N ? nlohmann::json(edges[bin]) : nlohmann::json(nullptr);
    nlohmann::json actions = nlohmann::json::object();
    for (int a = 0; a < kSensingActionCount; ++a)
      actions[std::string(kSensingActionNames[a])] = counts[bin][a];
    row["actions"] = actions;
    profile.push_back(row);
  }
  return profile;
}

}  // namespace

void ActionProfile::add(const EpisodeResult& e) {
  for (int t = 0; t < e.transition_count(); ++t) {
    const AugmentedState& s = e.states[t];
    const int a = index_of(e.actions[t]);
    ++counts[bin_of(kProfileEdgesCm, s.ball_distance_cm)][a];
    const std::size_t o = bin_of(kOpponentEdgesCm, s.opponent_distance_cm);
    ++by_opponent[o][a];
    if (s.ball_distance_cm < kNearBallCm) {
      ++by_opponent_near_ball[o][a];
      if (e.opponent_kick_decision < 0 || t <= e.opponent_kick_decision)
        ++by_opponent_near_ball_before_kick[o][a];
    }
  }
}

Result<Evaluation> evaluate(const EpisodeConfig& config, const SensingPolicy& policy,
                            const std::string& name, Protocol protocol, std::uint64_t seed,
                            int episodes, int threads,
                            const std::function<void(int, int)>& progress) {
  std::vector<EpisodeResult> results;
  if (protocol == Protocol::kRandomStarts) {
    auto all = run_episodes(config, policy, seed, 0, episodes, threads, progress);
    if (!all) return all.error_value();
    results = std::move(all.value());
  } else {
    // Episode index = (start × balls + ball) × runs + run: each placement gets its own seeds.
    const auto starts = robot_protocol_robot_starts();
    const auto balls = robot_protocol_ball_positions();
    const int total = static_cast<int>(starts.size() * balls.size()) * kRobotProtocolRuns;
    int done = 0;
    for (std::size_t i = 0; i < starts.size(); ++i)
      for (std::size_t j = 0; j < balls.size(); ++j) {
        EpisodeConfig placed = config;
        placed.placement = StartPlacement{starts[i], balls[j]};
        const auto first = static_cast<std::uint64_t>(i * balls.size() + j) * kRobotProtocolRuns;
        auto part = run_episodes(placed, policy, seed, first, kRobotProtocolRuns, threads);
        if (!part) return part.error_value();
        results.insert(results.end(), part->begin(), part->end());
        done += kRobotProtocolRuns;
        if (progress) progress(done, total);
      }
  }
  Evaluation e;
  e.policy = name;
  e.opponent = config.opponent;
  e.summary = summarise(results);
  for (const auto& r : results) e.profile.add(r);
  e.episodes = episode_records(results);
  return e;
}

nlohmann::json evaluation_to_json(const Evaluation& e) {
  nlohmann::json j = {{"policy", e.policy},
                      {"summary", summary_to_json(e.summary)},
                      {"profile", profile_json(kProfileEdgesCm, e.profile.counts)}};
  if (e.opponent)
    j["opponent_profile"] = {
        {"all", profile_json(kOpponentEdgesCm, e.profile.by_opponent)},
        {"ball_within_cm", kNearBallCm},
        {"near_ball", profile_json(kOpponentEdgesCm, e.profile.by_opponent_near_ball)},
        {"near_ball_before_kick",
         profile_json(kOpponentEdgesCm, e.profile.by_opponent_near_ball_before_kick)}};
  j["episodes"] = episode_records_to_json(e.episodes);
  return j;
}

Result<std::vector<PairedComparison>> paired_against_first(const std::vector<Evaluation>& results) {
  std::vector<PairedComparison> out;
  for (std::size_t i = 1; i < results.size(); ++i) {
    auto c = paired_comparison(results[0].policy, results[0].episodes, results[i].policy,
                               results[i].episodes);
    if (!c) return c.error_value();
    out.push_back(std::move(c.value()));
  }
  return out;
}

void TuneResult::add(TunePoint p) {
  points.push_back(std::move(p));
  const int i = static_cast<int>(points.size()) - 1;
  if (best < 0 || points[i].summary.return_mean > points[best].summary.return_mean) best = i;
}

nlohmann::json tune_points_to_json(const TuneResult& r,
                                   nlohmann::json (*summary_json)(const Summary&)) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& p : r.points)
    out.push_back({{"params", p.params}, {"summary", summary_json(p.summary)}});
  return out;
}

Result<std::vector<nlohmann::json>> tune_candidates(const std::string& strategy,
                                                    const std::vector<double>& values) {
  using R = Result<std::vector<nlohmann::json>>;
  std::vector<nlohmann::json> out;
  if (strategy == "panning" || strategy == "pointing") {
    std::vector<double> thresholds = values;
    if (thresholds.empty())
      for (int i = 0; i <= 12; ++i) thresholds.push_back(0.25 * i);
    for (double t : thresholds)
      out.push_back({{strategy, {{"goal_bearing_entropy_threshold", t}}}});
    return out;
  }
  if (strategy == "greedy") {
    // Only ratios matter, so the ball weight is held at 1 (plus the ball-blind corner).
    for (double wr : {0.0, 0.5, 1.0, 2.0, 4.0})
      for (double wg : {0.0, 0.5, 1.0, 2.0, 4.0, 8.0})
        out.push_back(
            {{"greedy",
              {{"robot_weight", wr}, {"ball_weight", 1.0}, {"goal_bearing_weight", wg}}}});
    return out;
  }
  return R::failure("--strategy must be panning, pointing or greedy, got '" + strategy + "'");
}

Status apply_tuned(ExperimentConfig& config, const nlohmann::json& fragment) {
  if (!fragment.is_object()) return error_status("a tuned setting must be a JSON object");
  nlohmann::json j = config_to_json(config);
  j.merge_patch(fragment);
  auto c = config_from_json(j);
  if (!c) return error_status(c.error());
  config = c.value();
  return ok_status();
}

}  // namespace activesense
