// Policy file reading and writing; see policy_file.hpp.
#include "policy/policy_file.hpp"

#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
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

namespace {

// A field that is missing, of the wrong type or out of range: the message names it.
struct BadField {
  std::string message;
};

const nlohmann::json& field(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) throw BadField{where + key + " is missing"};
  return j.at(key);
}

double finite_number(const nlohmann::json& j, const char* key, const std::string& where) {
  const auto& v = field(j, key, where);
  if (!v.is_number()) throw BadField{where + key + " must be a number"};
  const double x = v.get<double>();
  if (!std::isfinite(x)) throw BadField{where + key + " must be finite"};
  return x;
}

bool boolean(const nlohmann::json& j, const char* key, const std::string& where, bool fallback,
             bool required) {
  if (!j.contains(key) && !required) return fallback;
  const auto& v = field(j, key, where);
  if (!v.is_boolean()) throw BadField{where + key + " must be true or false"};
  return v.get<bool>();
}

template <std::size_t N>
std::array<double, N> increasing_edges(const nlohmann::json& j, const char* key,
                                       const std::string& where) {
  const auto& v = field(j, key, where);
  if (!v.is_array() || v.size() != N)
    throw BadField{where + key + " must be an array of " + std::to_string(N) + " numbers"};
  std::array<double, N> out{};
  for (std::size_t i = 0; i < N; ++i) {
    if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
      throw BadField{where + key + " must hold finite numbers"};
    out[i] = v[i].get<double>();
    if (i > 0 && !(out[i] > out[i - 1])) throw BadField{where + key + " must increase"};
  }
  return out;
}

}  // namespace

Result<PolicyFile> policy_from_json(const nlohmann::json& j) {
  using R = Result<PolicyFile>;
  try {
    if (!j.is_object() || !j.contains("format") || j["format"] != "activesense-policy")
      return R::failure(
          "not an activesense policy file (missing \"format\": \"activesense-policy\")");
    const auto& version_field = field(j, "format_version", "");
    if (!version_field.is_number_integer())
      return R::failure("format_version must be a whole number");
    const auto version = version_field.get<std::int64_t>();
    if (version != kPolicyFormatVersion)
      return R::failure("policy format_version " + std::to_string(version) +
                        " is not supported (expected " + std::to_string(kPolicyFormatVersion) +
                        ")");
    PolicyFile f;
    if (j.contains("experiment")) {
      if (!j["experiment"].is_string()) return R::failure("experiment must be a string");
      f.experiment = j["experiment"].get<std::string>();
    }
    if (j.contains("policy_version")) {
      if (!j["policy_version"].is_number_integer() || j["policy_version"].get<std::int64_t>() < 0)
        return R::failure("policy_version must be a whole number >= 0");
      f.policy_version = j["policy_version"].get<std::int64_t>();
    }
    if (j.contains("epsilon")) f.policy.epsilon = finite_number(j, "epsilon", "");
    if (!(f.policy.epsilon >= 0.0 && f.policy.epsilon <= 1.0))
      return R::failure("epsilon must be between 0 and 1");
    const auto& actions = field(j, "actions", "");
    if (!actions.is_array() || actions.size() != kSensingActionCount)
      return R::failure("actions must name the 9 actions");
    for (int i = 0; i < kSensingActionCount; ++i)
      if (!actions[i].is_string() || actions[i].get<std::string>() != kSensingActionNames[i])
        return R::failure("action " + std::to_string(i) + " must be " +
                          std::string(kSensingActionNames[i]));
    const auto& jb = field(j, "basis", "");
    if (!jb.is_object()) return R::failure("basis must be an object");
    Basis& b = f.policy.basis;
    b.opponent = boolean(jb, "opponent", "basis.", false, true);
    b.held_block = boolean(jb, "held_block", "basis.", false, false);
    b.entropy_squares = boolean(jb, "entropy_squares", "basis.", false, false);
    // The README tells other readers to check these two; this reader checks them as well.
    const auto& intervals = field(jb, "distance_intervals", "basis.");
    if (!intervals.is_number_integer() || intervals.get<std::int64_t>() != kDistanceIntervals)
      return R::failure("basis.distance_intervals must be " + std::to_string(kDistanceIntervals));
    b.tiling_one_edges_cm =
        increasing_edges<kDistanceIntervals - 1>(jb, "tiling_one_edges_cm", "basis.");
    b.tiling_two_edges_cm =
        increasing_edges<kDistanceIntervals - 1>(jb, "tiling_two_edges_cm", "basis.");
    b.tiling_weight = finite_number(jb, "tiling_weight", "basis.");
    const auto& s = field(jb, "scales", "basis.");
    const std::string scales = "basis.scales.";
    b.ball_bearing_scale = finite_number(s, "abs_ball_bearing", scales);
    b.robot_entropy_scale = finite_number(s, "robot_entropy", scales);
    b.ball_entropy_scale = finite_number(s, "ball_entropy", scales);
    b.goal_bearing_entropy_scale = finite_number(s, "goal_bearing_entropy", scales);
    b.pan_distance_scale = finite_number(s, "abs_pan_distance", scales);
    b.ball_speed_scale = finite_number(s, "ball_speed", scales);
    b.opponent_distance_scale = finite_number(s, "opponent_distance", scales);
    const auto& names = field(jb, "block_features", "basis.");
    if (!names.is_array()) return R::failure("basis.block_features must be an array of names");
    for (const auto& n : names)
      if (!n.is_string()) return R::failure("basis.block_features must be an array of names");
    if (names.get<std::vector<std::string>>() != b.feature_names())
      return R::failure("basis block_features do not match basis " + b.id());
    const auto& size = field(jb, "size", "basis.");
    if (!size.is_number_integer() || size.get<std::int64_t>() != b.size())
      return R::failure("basis.size must be " + std::to_string(b.size()) + " for basis " + b.id());
    const auto& weights = field(j, "weights", "");
    if (!weights.is_array()) return R::failure("weights must be an array of numbers");
    if (static_cast<int>(weights.size()) != b.size())
      return R::failure("policy has " + std::to_string(weights.size()) + " weights, basis " +
                        b.id() + " needs " + std::to_string(b.size()));
    f.policy.weights.reserve(weights.size());
    for (const auto& w : weights) {
      if (!w.is_number() || !std::isfinite(w.get<double>()))
        return R::failure("policy weights must be finite numbers");
      f.policy.weights.push_back(w.get<double>());
    }
    return f;
  } catch (const BadField& e) {
    return R::failure(e.message);
  } catch (const nlohmann::json::exception& e) {
    return R::failure(std::string("malformed policy file: ") + e.what());
  }
}

std::string json_error_reason(const nlohmann::json::exception& e) {
  std::string why = e.what();
  if (const auto close = why.find("] "); close != std::string::npos) why = why.substr(close + 2);
  for (char& ch : why)
    if (static_cast<unsigned char>(ch) < 0x20 || static_cast<unsigned char>(ch) >= 0x7f) ch = '?';
  return why;
}

Result<nlohmann::json> read_json_file(const std::string& path, const std::string& what) {
  using R = Result<nlohmann::json>;
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status))
    return R::failure("cannot open " + what + " file " + path + ": it does not exist",
                      ErrorKind::kNotFound);
  if (std::filesystem::is_directory(status))
    return R::failure(what + " file " + path + " is a directory, not a file");
  // Opening a FIFO blocks until someone writes to it (and a signal does not end the wait).
  if (std::filesystem::is_fifo(status) || std::filesystem::is_socket(status))
    return R::failure(what + " file " + path + " is a pipe or socket, not a file");
  if (std::filesystem::is_regular_file(status)) {
    const auto size = std::filesystem::file_size(path, ec);
    if (!ec && size > kMaxJsonFileBytes)
      return R::failure(what + " file " + path + " has " + std::to_string(size) +
                        " bytes, more than the " + std::to_string(kMaxJsonFileBytes >> 20) +
                        " MiB a JSON file may have");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return R::failure("cannot open " + what + " file " + path + ": " + std::strerror(errno));
  std::string text;
  char buffer[1 << 16];
  while (in.read(buffer, sizeof buffer) || in.gcount() > 0) {
    text.append(buffer, static_cast<std::size_t>(in.gcount()));
    if (text.size() > kMaxJsonFileBytes)
      return R::failure(what + " file " + path + " is larger than " +
                        std::to_string(kMaxJsonFileBytes >> 20) + " MiB");
  }
  if (in.bad()) return R::failure("error reading " + what + " file " + path);
  if (text.find_first_not_of(" \t\r\n") == std::string::npos)
    return R::failure(what + " file " + path + " is empty");
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return R::failure(what + " file " + path + " is not valid JSON: " + json_error_reason(e));
  }
}

Result<PolicyFile> read_policy_file(const std::string& path) {
  auto j = read_json_file(path, "policy");
  if (!j) return j.error_value();
  auto r = policy_from_json(j.value());
  if (!r) return r.error_value(path + ": ");
  return r;
}

Status write_policy_file(const std::string& path, const PolicyFile& file) {
  std::ofstream out(path);
  if (!out) return error_status("cannot write policy file " + path);
  out << policy_to_json(file).dump(2) << '\n';
  return out ? ok_status() : error_status("error writing " + path);
}

}  // namespace activesense
