// The learning protocol: samples from episodes (and their file format), the batch state machine,
// its determinism, warm starts into the opponent basis, and the greedy baseline's predictions.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "episode/batch.hpp"
#include "episode/entropy_prediction.hpp"
#include "policy/state_json.hpp"
#include "training/trainer.hpp"

namespace activesense {
namespace {

ExperimentConfig small_config() {
  ExperimentConfig c;
  c.seed = 11;
  c.training.episodes_per_batch = 6;
  c.training.max_batches = 3;
  c.training.max_iterations = 8;
  return c;
}

std::vector<double> train(const ExperimentConfig& c, int threads) {
  Trainer t(c, threads);
  while (!t.finished()) {
    const auto policy = t.behaviour_policy();
    auto episodes = run_episodes(c.episode, *policy, c.seed, t.first_episode_of(t.next_batch()),
                                 t.episodes_per_batch(), threads)
                        .value();
    auto r = t.complete_batch(episodes);
    EXPECT_TRUE(r) << r.error();
    if (!r) break;
  }
  return t.weights();
}

TEST(StateJson, RoundTripsExactlyAndRejectsBadStates) {
  AugmentedState s;
  s.ball_distance_cm = 123.456789012345;
  s.ball_bearing_rad = -0.1;
  s.goal_bearing_entropy = 1.0 / 3.0;
  s.target_pan_rad[4] = 0.7;
  s.opponent_distance_cm = 42.0;
  auto back = state_from_json(state_to_json(s));
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(back->ball_distance_cm, s.ball_distance_cm);
  EXPECT_EQ(back->goal_bearing_entropy, s.goal_bearing_entropy);
  EXPECT_EQ(back->target_pan_rad, s.target_pan_rad);
  EXPECT_EQ(back->opponent_distance_cm, 42.0);

  auto j = state_to_json(s);
  j.erase("robot_entropy");
  EXPECT_FALSE(state_from_json(j));
  j = state_to_json(s);
  j["pan_rad"] = "left";
  EXPECT_FALSE(state_from_json(j));
  j = state_to_json(s);
  j["target_pan_rad"] = {1, 2};
  EXPECT_FALSE(state_from_json(j));
  j = state_to_json(s);
  j["colour"] = 1;
  EXPECT_FALSE(state_from_json(j));
}

TEST(SampleSet, HoldsEveryTransitionWithItsFeaturesAndTheLastAbsorbing) {
  ExperimentConfig c = small_config();
  auto policy = make_random_policy();
  const EpisodeResult e = run_episode(c.episode, *policy, 5).value();
  ASSERT_GT(e.transition_count(), 1);
  SampleSet samples{Basis{}};
  samples.add_episode(e);
  const lspi::Problem& p = samples.problem();
  ASSERT_EQ(p.size(), static_cast<std::size_t>(e.transition_count()));
  for (int t = 0; t < e.transition_count(); ++t) {
    EXPECT_EQ(p.reward[t], e.rewards[t]);
    EXPECT_EQ(p.absorbing[t] != 0, t + 1 == e.transition_count());
    int idx[kMaxActiveFeatures], nidx[kMaxActiveFeatures];
    double val[kMaxActiveFeatures], nval[kMaxActiveFeatures];
    const int n = Basis{}.features(e.states[t], e.actions[t], idx, val);
    ASSERT_EQ(p.phi_offset[t + 1] - p.phi_offset[t], n);
    for (int k = 0; k < n; ++k) {
      EXPECT_EQ(p.phi_index[p.phi_offset[t] + k], idx[k]);
      EXPECT_EQ(p.phi_value[p.phi_offset[t] + k], val[k]);
    }
    // φ(s′, a′) comes from the next state.
    const int m = p.next_features(p.next_state[t], 3, nidx, nval);
    const int m_expected = Basis{}.features(e.states[t + 1], action_at(3), idx, val);
    ASSERT_EQ(m, m_expected);
    for (int k = 0; k < m; ++k) EXPECT_EQ(nval[k], val[k]);
  }
}

TEST(SampleSet, TheSampleFileRoundTripsToTheSameProblem) {
  ExperimentConfig c = small_config();
  auto policy = make_random_policy();
  const auto episodes = run_episodes(c.episode, *policy, 3, 0, 4, 2).value();
  SampleSet direct{Basis{}}, read{Basis{}};
  std::stringstream file;
  for (const auto& e : episodes) {
    direct.add_episode(e);
    write_sample_lines(file, e);
  }
  ASSERT_TRUE(read_sample_lines(file, read));
  const auto &a = direct.problem(), &b = read.problem();
  EXPECT_EQ(a.phi_index, b.phi_index);
  EXPECT_EQ(a.phi_value, b.phi_value);
  EXPECT_EQ(a.reward, b.reward);
  EXPECT_EQ(a.absorbing, b.absorbing);
  const auto wa = lspi::lspi(a, Eigen::VectorXd::Zero(324), {0.9, 0.01, 5, 0.1, 1});
  const auto wb = lspi::lspi(b, Eigen::VectorXd::Zero(324), {0.9, 0.01, 5, 0.1, 1});
  ASSERT_TRUE(wa && wb);
  EXPECT_EQ(wa->weights, wb->weights);
}

TEST(SampleSet, BadSampleLinesNameTheLine) {
  SampleSet s{Basis{}};
  std::stringstream in("\n{\"s\": {}, \"a\": \"ball\", \"r\": 0}\n");
  const Status st = read_sample_lines(in, s);
  ASSERT_FALSE(st);
  EXPECT_NE(st.error().find("line 2"), std::string::npos) << st.error();
  std::stringstream bad_action("{\"s\": " + state_to_json({}).dump() +
                               ", \"a\": \"sky\", \"r\": 0, \"absorbing\": true}\n");
  EXPECT_FALSE(read_sample_lines(bad_action, s));
  EXPECT_EQ(s.size(), 0u);
}

TEST(SampleSet, EveryBadSampleNamesTheLineAndTheField) {
  const std::string state = state_to_json({}).dump();
  nlohmann::json huge = state_to_json({});
  huge["robot_entropy"] = 1e300;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"({"s": )" + state + R"(, "a": 5, "r": 0, "absorbing": true})",
       "sample line 1: \"a\" must be an action name"},
      {R"({"s": )" + state + R"(, "a": "ball", "r": 1e300, "absorbing": true})",
       "sample line 1: \"r\" must be a finite number of at most 1e6 in magnitude"},
      {R"({"s": )" + huge.dump() + R"(, "a": "ball", "r": 0, "absorbing": true})",
       "sample line 1: state field \"robot_entropy\" must be finite and at most 1e6 in magnitude"},
      {R"({"s": )" + state + R"(, "a": "ball", "r": 0, "absorbing": "no"})",
       "sample line 1: \"absorbing\" must be true or false"},
      {R"({"s": )" + state + R"(, "a": "ball", "r": 0, "absorbing": false})",
       "sample line 1: a sample that is not absorbing needs \"s_next\""},
      {R"({"s": )" + state.substr(0, 30), "sample line 1: not valid JSON"},
      {R"([1, 2, 3])", "sample line 1: not a JSON object"},
      {std::string("\x7f\x45\x4c\x46\xff\xfe", 6), "sample line 1: not valid JSON"},
      // nlohmann-json ends its input at a NUL byte: what follows one would pass unread.
      {R"({"s": )" + state + R"(, "a": "ball", "r": 0, "absorbing": true})" + std::string(1, '\0') +
           "garbage",
       "sample line 1: holds a NUL byte (not a line of text)"},
  };
  for (const auto& [line, message] : cases) {
    SampleSet s{Basis{}};
    std::stringstream in(line + "\n");
    const Status st = read_sample_lines(in, s);
    ASSERT_FALSE(st) << line;
    EXPECT_EQ(st.error(), message);
    EXPECT_EQ(s.size(), 0u);
  }
}

TEST(WarmStart, BadFieldsAreNamed) {
  Trainer t(ExperimentConfig{}, 1);
  nlohmann::json j = warm_start_to_json(t.warm_start());
  ASSERT_TRUE(warm_start_from_json(j));
  j["b"][0] = "x";
  auto r = warm_start_from_json(j);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "warm start b must be an array of numbers");
  j = warm_start_to_json(t.warm_start());
  j["weights"] = "none";
  r = warm_start_from_json(j);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "warm start weights must be an array of numbers");
}

TEST(Trainer, FirstBatchIsRandomThenEpsilonGreedyAndWeightsChange) {
  const ExperimentConfig c = small_config();
  Trainer t(c);
  EXPECT_EQ(t.behaviour_policy()->name(), "random");
  const auto policy = t.behaviour_policy();
  auto episodes = run_episodes(c.episode, *policy, c.seed, 0, 6, 2).value();
  auto r = t.complete_batch(episodes);
  ASSERT_TRUE(r) << r.error();
  EXPECT_EQ(r->batch, 0);
  EXPECT_EQ(r->behaviour_policy_version, 0);
  EXPECT_EQ(r->policy_version, 1);
  EXPECT_EQ(r->summary.episodes, 6);
  EXPECT_GT(r->samples, 6u);
  EXPECT_EQ(static_cast<int>(r->weight_change.size()), r->lspi_iterations);
  EXPECT_NE(t.behaviour_policy()->name(), "random");
  double norm = 0;
  for (double w : t.weights()) norm += w * w;
  EXPECT_GT(norm, 0.0);
  EXPECT_EQ(t.first_episode_of(t.next_batch()), 6u);
}

TEST(Trainer, AWrongBatchSizeIsAnErrorAndChangesNothing) {
  const ExperimentConfig c = small_config();
  Trainer t(c);
  auto policy = make_random_policy();
  auto episodes = run_episodes(c.episode, *policy, c.seed, 0, 4, 1).value();
  EXPECT_FALSE(t.complete_batch(episodes));
  EXPECT_EQ(t.next_batch(), 0);
  EXPECT_EQ(t.samples().size(), 0u);
}

TEST(Trainer, ASingularSolveRollsTheBatchBack) {
  ExperimentConfig c = small_config();
  c.training.ridge = 0.0;  // six episodes cannot visit all 324 features
  Trainer t(c);
  auto policy = t.behaviour_policy();
  auto episodes = run_episodes(c.episode, *policy, c.seed, 0, 6, 1).value();
  const auto r = t.complete_batch(episodes);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().find("singular"), std::string::npos) << r.error();
  EXPECT_EQ(t.samples().size(), 0u);
  EXPECT_EQ(t.next_batch(), 0);
}

TEST(Trainer, WeightsAreTheSameBitForBitForAnyThreadCount) {
  const ExperimentConfig c = small_config();
  const auto one = train(c, 1);
  const auto three = train(c, 3);
  EXPECT_EQ(one, three);
  ExperimentConfig other = c;
  other.seed = 12;
  EXPECT_NE(train(other, 2), one);
}

TEST(WarmStart, EmbedsTheNoOpponentStateIntoTheOpponentBasis) {
  const ExperimentConfig c = small_config();
  Trainer t(c);
  auto policy = t.behaviour_policy();
  ASSERT_TRUE(t.complete_batch(run_episodes(c.episode, *policy, c.seed, 0, 6, 2).value()));
  const WarmStart plain = t.warm_start();
  auto json_back = warm_start_from_json(warm_start_to_json(plain));
  ASSERT_TRUE(json_back) << json_back.error();
  EXPECT_EQ(json_back->weights, plain.weights);
  EXPECT_EQ(json_back->prior.A, plain.prior.A);

  Basis opponent;
  opponent.opponent = true;
  auto embedded = embed_warm_start(plain, opponent);
  ASSERT_TRUE(embedded) << embedded.error();
  ASSERT_EQ(embedded->weights.size(), 486u);
  // Feature j of block k moves from k*6+j to k*9+j; the opponent features start at zero.
  for (int block = 0; block < 54; ++block)
    for (int j = 0; j < 9; ++j) {
      const double w = embedded->weights[block * 9 + j];
      if (j < 6) {
        EXPECT_EQ(w, plain.weights[block * 6 + j]);
        EXPECT_EQ(embedded->prior.b[block * 9 + j], plain.prior.b[block * 6 + j]);
        EXPECT_EQ(embedded->prior.A(block * 9 + j, 4 * 9 + 1),
                  plain.prior.A(block * 6 + j, 4 * 6 + 1));
      } else {
        EXPECT_EQ(w, 0.0);
        EXPECT_EQ(embedded->prior.A.row(block * 9 + j).norm(), 0.0);
      }
    }
  EXPECT_FALSE(embed_warm_start(embedded.value(), Basis{}));

  ExperimentConfig with_opponent = c;
  with_opponent.episode.opponent = true;
  Trainer adapted(with_opponent);
  EXPECT_FALSE(adapted.set_warm_start(plain));  // needs embedding first
  ASSERT_TRUE(adapted.set_warm_start(embedded.value()));
  EXPECT_EQ(adapted.policy_version(), 1);
  EXPECT_NE(adapted.behaviour_policy()->name(), "random");
  auto p2 = adapted.behaviour_policy();
  ASSERT_TRUE(adapted.complete_batch(
      run_episodes(with_opponent.episode, *p2, with_opponent.seed, 0, 6, 2).value()));
}

TEST(GreedyBaseline, PicksTheLargestWeightedReduction) {
  GreedyParams p{0.0, 1.0, 0.0};
  auto policy = make_greedy_entropy_policy(p);
  ASSERT_TRUE(policy->wants_entropy_predictions());
  AugmentedState s;
  s.robot_entropy = 3.0;
  s.ball_entropy = 2.0;
  s.goal_bearing_entropy = 1.0;
  EntropyPredictions pred;
  for (auto& h : pred) h = {3.0, 2.0, 1.0};
  pred[0] = {3.0, 1.0, 1.0};  // the ball action helps H_b
  pred[7] = {0.5, 2.0, 0.2};  // the goal helps H_r and H_θg
  Rng rng(1);
  policy->set_entropy_predictions(pred);
  EXPECT_EQ(policy->choose(s, rng), SensingAction::kLookAtBall);
  auto pose_first = make_greedy_entropy_policy({1.0, 1.0, 1.0});
  pose_first->set_entropy_predictions(pred);
  EXPECT_EQ(pose_first->choose(s, rng), SensingAction::kLookAtTargetGoal);
}

TEST(GreedyBaseline, PredictionsFallOnlyForObjectsTheHeadCanSee) {
  const WorldParams wp;
  const FieldGeometry field = make_field_geometry(wp);
  FilterParams fp;
  BallPoseFilter filter(wp, fp, field);
  Rng rng(4);
  // The robot believes it stands at the centre facing the target goal; the ball 80 cm ahead.
  const Detection ball{ObjectId::kBall, 80.0, 0.0, false};
  filter.reset({0.0, 0.0, 0.0}, &ball, rng);
  const Entropies now = filter.entropies(rng);
  const auto pred = predict_entropies(filter, now, field, wp, rng);
  // The ball ahead is in view: its entropy falls; the target goal ahead too: the pose entropy.
  EXPECT_LT(pred[0].ball, now.ball);
  EXPECT_LT(pred[7].robot, now.robot);
  // The own goal is behind, beyond the pan range: nothing changes.
  EXPECT_EQ(pred[8].robot, now.robot);
  EXPECT_EQ(pred[8].ball, now.ball);
  EXPECT_EQ(pred[8].goal_bearing, now.goal_bearing);
}

TEST(Greedy, EpisodesAreDeterministic) {
  ExperimentConfig c = small_config();
  auto policy = make_greedy_entropy_policy(c.greedy);
  const auto a = run_episode(c.episode, *policy, 9).value();
  const auto b = run_episode(c.episode, *policy, 9).value();
  EXPECT_EQ(a.actions, b.actions);
  EXPECT_EQ(a.total_return, b.total_return);
}

}  // namespace
}  // namespace activesense
