// Configuration loading and dumping over the parameter tables of each room.
#include "config/experiment_config.hpp"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <set>
#include <sstream>

namespace activesense {
namespace {

std::string format_number(double v) {
  std::ostringstream os;
  os << std::setprecision(15) << v;  // 1000000, not 1e+06
  return os.str();
}

// Reads the object `section` of j into params through its for_each table.
template <class P, class ForEach>
Status read_section(const nlohmann::json& j, const char* section, P& params, ForEach for_each) {
  if (!j.contains(section)) return ok_status();
  const auto& obj = j.at(section);
  if (!obj.is_object()) return error_status(std::string(section) + " must be an object");
  std::set<std::string> known;
  std::string error;
  for_each(params, [&](const char* name, auto& field, double lo, double hi) {
    known.insert(name);
    if (!error.empty() || !obj.contains(name)) return;
    const auto& v = obj.at(name);
    const std::string where = std::string(section) + "." + name;
    if (!v.is_number()) {
      error = where + " must be a number";
      return;
    }
    const double x = v.get<double>();
    if (!std::isfinite(x) || x < lo || x > hi) {
      error = where + " must be between " + format_number(lo) + " and " + format_number(hi) +
              ", got " + format_number(x);
      return;
    }
    using T = std::decay_t<decltype(field)>;
    if constexpr (std::is_integral_v<T>) {
      if (x != std::floor(x)) {
        error = where + " must be a whole number, got " + format_number(x);
        return;
      }
    }
    field = static_cast<std::decay_t<decltype(field)>>(x);
  });
  if (!error.empty()) return error_status(error);
  for (const auto& [key, value] : obj.items())
    if (!known.count(key))
      return error_status("unknown configuration key " + std::string(section) + "." + key);
  return ok_status();
}

template <class P, class ForEach>
nlohmann::json write_section(const P& params, ForEach for_each) {
  nlohmann::json out = nlohmann::json::object();
  P copy = params;
  for_each(copy, [&](const char* name, auto& field, double, double) { out[name] = field; });
  return out;
}

const auto kWorld = [](auto& p, auto&& f) { for_each_param(p, f); };
const auto kFilter = [](auto& p, auto&& f) { for_each_filter_param(p, f); };
const auto kControl = [](auto& p, auto&& f) { for_each_control_param(p, f); };
const auto kReward = [](auto& p, auto&& f) { for_each_reward_param(p, f); };
const auto kEpisode = [](auto& p, auto&& f) { for_each_episode_param(p, f); };
const auto kTraining = [](auto& p, auto&& f) { for_each_training_param(p, f); };
const auto kThreshold = [](auto& p, auto&& f) {
  f("goal_bearing_entropy_threshold", p.goal_bearing_entropy_threshold, 0.0, 100.0);
  f("always_ball_within_cm", p.always_ball_within_cm, 0.0, 1000.0);
};

const auto kGreedy = [](auto& p, auto&& f) {
  f("robot_weight", p.robot_weight, 0.0, 1000.0);
  f("ball_weight", p.ball_weight, 0.0, 1000.0);
  f("goal_bearing_weight", p.goal_bearing_weight, 0.0, 1000.0);
};

}  // namespace

Result<ExperimentConfig> config_from_json(const nlohmann::json& j) {
  using R = Result<ExperimentConfig>;
  if (!j.is_object()) return R::failure("configuration must be a JSON object");
  static const std::set<std::string> top = {"name",     "seed",    "opponent", "world",
                                            "filter",   "control", "reward",   "episode",
                                            "training", "panning", "pointing", "greedy"};
  for (const auto& [key, value] : j.items())
    if (!top.count(key)) return R::failure("unknown configuration key " + key);
  ExperimentConfig c;
  if (j.contains("name")) {
    if (!j["name"].is_string() || j["name"].get<std::string>().empty())
      return R::failure("name must be a non-empty string");
    c.name = j["name"].get<std::string>();
  }
  if (j.contains("seed")) {
    if (!j["seed"].is_number_unsigned()) return R::failure("seed must be a non-negative integer");
    c.seed = j["seed"].get<std::uint64_t>();
  }
  if (j.contains("opponent")) {
    if (!j["opponent"].is_boolean()) return R::failure("opponent must be true or false");
    c.episode.opponent = j["opponent"].get<bool>();
  }
  for (const Status& s : {read_section(j, "world", c.episode.world, kWorld),
                          read_section(j, "filter", c.episode.filter, kFilter),
                          read_section(j, "control", c.episode.control, kControl),
                          read_section(j, "reward", c.episode.reward, kReward),
                          read_section(j, "episode", c.episode.episode, kEpisode),
                          read_section(j, "training", c.training, kTraining),
                          read_section(j, "panning", c.panning, kThreshold),
                          read_section(j, "pointing", c.pointing, kThreshold),
                          read_section(j, "greedy", c.greedy, kGreedy)}) {
    if (!s) return R::failure(s.error());
  }
  c.panning.pan_limit_rad = c.pointing.pan_limit_rad = c.episode.world.pan_limit_rad;
  return c;
}

Result<ExperimentConfig> read_config_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Result<ExperimentConfig>::failure("cannot open configuration file " + path);
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded()) return Result<ExperimentConfig>::failure(path + " is not valid JSON");
  auto r = config_from_json(j);
  if (!r) return Result<ExperimentConfig>::failure(path + ": " + r.error());
  return r;
}

nlohmann::json config_to_json(const ExperimentConfig& c) {
  return {{"name", c.name},
          {"seed", c.seed},
          {"opponent", c.episode.opponent},
          {"world", write_section(c.episode.world, kWorld)},
          {"filter", write_section(c.episode.filter, kFilter)},
          {"control", write_section(c.episode.control, kControl)},
          {"reward", write_section(c.episode.reward, kReward)},
          {"episode", write_section(c.episode.episode, kEpisode)},
          {"training", write_section(c.training, kTraining)},
          {"panning", write_section(c.panning, kThreshold)},
          {"pointing", write_section(c.pointing, kThreshold)},
          {"greedy", write_section(c.greedy, kGreedy)}};
}

}  // namespace activesense
