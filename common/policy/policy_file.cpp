// Policy file reading and writing; see policy_file.hpp.
#include "policy/policy_file.hpp"

#include <cmath>
#include <fstream>

namespace activesense {

nlohmann::json policy_to_json(const PolicyFile& f) {
  const Basis& b = f.policy.basis;
  nlohmann::json actions = nlohmann::json::array();
  for (auto n : kSensingActionNames) actions.push_back(std::string(n));
  return {
      {"format", "activesense-policy"},
      {"format_version", kPolicyFormatVersion},
      {"experiment", f.experiment},
      {"policy_version", f.policy_version},
      {"epsilon", f.policy.epsilon},
      {"actions", actions},
      {"basis",
       {{"id", b.id()},
        {"opponent", b.opponent},
        {"held_block", b.held_block},
        {"entropy_squares", b.entropy_squares},
        {"distance_intervals", kDistanceIntervals},
        {"tiling_one_edges_cm", b.tiling_one_edges_cm},
        {"tiling_two_edges_cm", b.tiling_two_edges_cm},
        {"tiling_weight", b.tiling_weight},
        {"block_features", b.feature_names()},
        {"feature_order",
         "index = (action * intervals + interval) * block_size + block_feature; intervals = "
         "distance_intervals, plus one (the last, for states with the ball held) with held_block"},
        {"scales",
         {{"abs_ball_bearing", b.ball_bearing_scale},
          {"robot_entropy", b.robot_entropy_scale},
          {"ball_entropy", b.ball_entropy_scale},
          {"goal_bearing_entropy", b.goal_bearing_entropy_scale},
          {"abs_pan_distance", b.pan_distance_scale},
          {"ball_speed", b.ball_speed_scale},
          {"opponent_distance", b.opponent_distance_scale}}},
        {"size", b.size()}}},
      {"weights", f.policy.weights},
  };
}

Result<PolicyFile> policy_from_json(const nlohmann::json& j) {
  using R = Result<PolicyFile>;
  try {
    if (!j.is_object() || j.value("format", "") != "activesense-policy")
      return R::failure(
          "not an activesense policy file (missing \"format\": \"activesense-policy\")");
    const int version = j.at("format_version").get<int>();
    if (version != kPolicyFormatVersion)
      return R::failure("policy format_version " + std::to_string(version) +
                        " is not supported (expected " + std::to_string(kPolicyFormatVersion) +
                        ")");
    PolicyFile f;
    f.experiment = j.value("experiment", "");
    f.policy_version = j.value("policy_version", std::int64_t{0});
    f.policy.epsilon = j.value("epsilon", 0.0);
    if (!(f.policy.epsilon >= 0.0 && f.policy.epsilon <= 1.0))
      return R::failure("epsilon must be between 0 and 1");
    const auto& actions = j.at("actions");
    if (actions.size() != kSensingActionCount) return R::failure("policy must name 9 actions");
    for (int i = 0; i < kSensingActionCount; ++i)
      if (actions[i].get<std::string>() != kSensingActionNames[i])
        return R::failure("action " + std::to_string(i) + " must be " +
                          std::string(kSensingActionNames[i]));
    const auto& jb = j.at("basis");
    Basis& b = f.policy.basis;
    b.opponent = jb.at("opponent").get<bool>();
    b.held_block = jb.value("held_block", false);
    b.entropy_squares = jb.value("entropy_squares", false);
    b.tiling_one_edges_cm = jb.at("tiling_one_edges_cm").get<decltype(b.tiling_one_edges_cm)>();
    b.tiling_two_edges_cm = jb.at("tiling_two_edges_cm").get<decltype(b.tiling_two_edges_cm)>();
    b.tiling_weight = jb.at("tiling_weight").get<double>();
    const auto& s = jb.at("scales");
    b.ball_bearing_scale = s.at("abs_ball_bearing").get<double>();
    b.robot_entropy_scale = s.at("robot_entropy").get<double>();
    b.ball_entropy_scale = s.at("ball_entropy").get<double>();
    b.goal_bearing_entropy_scale = s.at("goal_bearing_entropy").get<double>();
    b.pan_distance_scale = s.at("abs_pan_distance").get<double>();
    b.ball_speed_scale = s.at("ball_speed").get<double>();
    b.opponent_distance_scale = s.at("opponent_distance").get<double>();
    if (jb.at("block_features").get<std::vector<std::string>>() != b.feature_names())
      return R::failure("basis block_features do not match basis " + b.id());
    f.policy.weights = j.at("weights").get<std::vector<double>>();
    if (static_cast<int>(f.policy.weights.size()) != b.size())
      return R::failure("policy has " + std::to_string(f.policy.weights.size()) +
                        " weights, basis " + b.id() + " needs " + std::to_string(b.size()));
    for (double w : f.policy.weights)
      if (!std::isfinite(w)) return R::failure("policy weights must be finite");
    return f;
  } catch (const nlohmann::json::exception& e) {
    return R::failure(std::string("malformed policy file: ") + e.what());
  }
}

Result<PolicyFile> read_policy_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Result<PolicyFile>::failure("cannot open policy file " + path);
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded()) return Result<PolicyFile>::failure(path + " is not valid JSON");
  auto r = policy_from_json(j);
  if (!r) return Result<PolicyFile>::failure(path + ": " + r.error());
  return r;
}

Status write_policy_file(const std::string& path, const PolicyFile& file) {
  std::ofstream out(path);
  if (!out) return error_status("cannot write policy file " + path);
  out << policy_to_json(file).dump(2) << '\n';
  return out ? ok_status() : error_status("error writing " + path);
}

}  // namespace activesense
