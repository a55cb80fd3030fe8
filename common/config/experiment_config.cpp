// Configuration loading and dumping over the parameter tables of each room.
#include "config/experiment_config.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <set>
#include <sstream>
#include <string_view>

#include "policy/augmented_state.hpp"
#include "policy/basis.hpp"
#include "policy/policy_file.hpp"
#include "sim/start_placement.hpp"

namespace activesense {
namespace {

std::string format_number(double v) {
  std::ostringstream os;
  os << std::setprecision(15) << v;  // 1000000, not 1e+06
  return os.str();
}

// Keys that once existed. Every stored configuration (the API's database, a learner's store)
// holds every key of its day with its default, so a retired key is read and ignored, never
// refused: refusing it would fail every experiment stored before it was retired. It is not
// written back. world.opponent_kick_cooldown_s: the opponent kicks once (issue #14).
bool is_retired_key(std::string_view section, std::string_view key) {
  return section == "world" && key == "opponent_kick_cooldown_s";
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
    if (!known.count(key) && !is_retired_key(section, key))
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

std::string bytes_text(double bytes) {
  const char* units[] = {"bytes", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
  int u = 0;
  while (bytes >= 1024.0 && u < 6) bytes /= 1024.0, ++u;
  std::ostringstream os;
  os << std::setprecision(3) << bytes << ' ' << units[u];
  return os.str();
}

// "a.x (5) must be below b.y (3)"-style checks of one pair.
Status ordered(const char* low_name, double low, const char* high_name, double high,
               bool strictly) {
  if (strictly ? low < high : low <= high) return ok_status();
  return error_status(std::string(low_name) + " (" + format_number(low) + ") must be " +
                      (strictly ? "below " : "at most ") + high_name + " (" + format_number(high) +
                      ")");
}

bool untuned_strategy(const std::string& s) { return is_fileless_strategy(s); }

Result<std::vector<std::string>> read_names(const nlohmann::json& v, const std::string& where,
                                            bool (*allowed)(const std::string&),
                                            const char* allowed_text) {
  using R = Result<std::vector<std::string>>;
  if (!v.is_array()) return R::failure(where + " must be an array of strategy names");
  std::vector<std::string> out;
  for (const auto& item : v) {
    if (!item.is_string()) return R::failure(where + " must hold strings");
    const std::string s = item.get<std::string>();
    if (!allowed(s))
      return R::failure(where + " must hold " + allowed_text + ", got '" +
                        (s.size() > 64 ? s.substr(0, 64) + "..." : s) + "'");
    if (std::find(out.begin(), out.end(), s) != out.end())
      return R::failure(where + " names '" + s + "' twice");
    out.push_back(s);
  }
  return out;
}

bool baseline_strategy(const std::string& s) {
  return s == "pointing" || s == "panning" || s == "greedy";
}

Status read_evaluation(const nlohmann::json& j, EvaluationParams& e) {
  if (!j.contains("evaluation")) return ok_status();
  const auto& obj = j.at("evaluation");
  if (!obj.is_object()) return error_status("evaluation must be an object");
  for (const auto& [key, v] : obj.items()) {
    const std::string where = "evaluation." + key;
    if (key == "enabled") {
      if (!v.is_boolean()) return error_status(where + " must be true or false");
      e.enabled = v.get<bool>();
    } else if (key == "tuning_seed" || key == "evaluation_seed") {
      if (!v.is_number_unsigned()) return error_status(where + " must be a non-negative integer");
      (key == "tuning_seed" ? e.tuning_seed : e.evaluation_seed) = v.get<std::uint64_t>();
    } else if (key == "tuning_episodes" || key == "evaluation_episodes") {
      const double x = v.is_number() ? v.get<double>() : NAN;
      if (!v.is_number() || !std::isfinite(x) || x < 1 || x > kMaxEvaluationEpisodes ||
          x != std::floor(x))
        return error_status(where + " must be a whole number between 1 and " +
                            std::to_string(kMaxEvaluationEpisodes) +
                            (v.is_number() ? ", got " + format_number(x) : std::string()));
      (key == "tuning_episodes" ? e.tuning_episodes : e.evaluation_episodes) = static_cast<int>(x);
    } else if (key == "baselines" || key == "also") {
      auto names = key == "baselines"
                       ? read_names(v, where, baseline_strategy, "pointing, panning or greedy")
                       : read_names(v, where, untuned_strategy,
                                    "random, ball, always-ACTION, pointing, panning or greedy");
      if (!names) return names.error_value();
      (key == "baselines" ? e.baselines : e.also) = std::move(names.value());
    } else if (key == "tuning_values") {
      if (!v.is_array()) return error_status(where + " must be an array of numbers");
      if (v.size() > kMaxTuningValues)
        return error_status(where + " may hold at most " + std::to_string(kMaxTuningValues) +
                            " values, got " + std::to_string(v.size()));
      e.tuning_values.clear();
      for (const auto& item : v) {
        const double x = item.is_number() ? item.get<double>() : NAN;
        if (!item.is_number() || !std::isfinite(x) || x < 0 || x > 100)
          return error_status(where + " must hold numbers between 0 and 100" +
                              (item.is_number() ? ", got " + format_number(x) : std::string()));
        e.tuning_values.push_back(x);
      }
    } else {
      return error_status("unknown configuration key " + where);
    }
  }
  // The evaluation table is keyed by strategy name: a tuned and an untuned copy of one baseline
  // would be two rows of the same name.
  for (const auto& s : e.also)
    if (std::find(e.baselines.begin(), e.baselines.end(), s) != e.baselines.end())
      return error_status("evaluation.also names '" + s +
                          "', which evaluation.baselines already tunes and evaluates");
  return ok_status();
}

std::string transitions_text(const EpisodeConfig& c) {
  return std::to_string(max_transitions_per_episode(c)) + " transitions per episode (" +
         "episode.time_limit_s " + format_number(c.episode.time_limit_s) +
         " x world.frame_rate_hz " + format_number(c.world.frame_rate_hz) +
         " / episode.frames_per_decision " + std::to_string(c.episode.frames_per_decision) +
         ", + 1)";
}

}  // namespace

bool is_fileless_strategy(std::string_view s) {
  if (s == "random" || s == "ball" || s == "pointing" || s == "panning" || s == "greedy")
    return true;
  return s.substr(0, 7) == "always-" && action_named(s.substr(7)).has_value();
}

std::uint64_t max_transitions_per_episode(const EpisodeConfig& c) {
  const double frames = std::llround(c.episode.time_limit_s * c.world.frame_rate_hz);
  return static_cast<std::uint64_t>(std::ceil(frames / c.episode.frames_per_decision)) + 1;
}

std::uint64_t sample_bytes_per_transition() {
  return sizeof(AugmentedState) + kMaxActiveFeatures * (sizeof(int) + sizeof(double)) +
         2 * sizeof(std::int64_t) + sizeof(double) + sizeof(std::uint8_t);
}

std::uint64_t episode_bytes_per_transition() {
  return sizeof(AugmentedState) + sizeof(SensingAction) + sizeof(double);
}

Status validate_config(const ExperimentConfig& c) {
  const WorldParams& w = c.episode.world;
  const ControlParams& k = c.episode.control;
  for (const Status& s : {
           ordered("world.marker_band_low_cm", w.marker_band_low_cm, "world.marker_band_high_cm",
                   w.marker_band_high_cm, true),
           ordered("world.marker_band_high_cm", w.marker_band_high_cm, "world.marker_height_cm",
                   w.marker_height_cm, false),
           ordered("world.min_range_cm", w.min_range_cm, "world.max_range_cm", w.max_range_cm,
                   true),
           ordered("world.min_range_cm", w.min_range_cm, "world.false_positive_max_range_cm",
                   w.false_positive_max_range_cm, false),
           ordered("world.ball_detection_probability_min", w.ball_detection_probability_min,
                   "world.ball_detection_probability_at_0m", w.ball_detection_probability_at_0m,
                   false),
           ordered("world.goal_width_cm", w.goal_width_cm, "world.field_width_cm", w.field_width_cm,
                   true),
           ordered("control.dock_fix_within_cm", k.dock_fix_within_cm,
                   "control.dock_release_beyond_cm", k.dock_release_beyond_cm, false),
           check_start_placement(w, c.episode.opponent),
       }) {
    if (!s) return s;
  }
  // The filter's kick bound is a number of its own (a robot's filter has no world to read), so a
  // world whose opponent reaches farther would have its kicks ruled out unseen: refused instead.
  const FilterParams& fp = c.episode.filter;
  const double kick_reach_cm =
      w.grab_window_ahead_cm + w.opponent_reach_cm + w.opponent_speed_cm_s * w.frame_dt_s();
  if (c.episode.opponent && fp.ball_kick_rate_per_s > 0.0 &&
      fp.ball_kick_possible_within_cm < kick_reach_cm)
    return error_status(
        "with the opponent, filter.ball_kick_possible_within_cm (" +
        format_number(fp.ball_kick_possible_within_cm) +
        ") must be at least world.grab_window_ahead_cm (" + format_number(w.grab_window_ahead_cm) +
        ") plus world.opponent_reach_cm (" + format_number(w.opponent_reach_cm) +
        ") plus a frame of world.opponent_speed_cm_s (" + format_number(w.opponent_speed_cm_s) +
        "), " + format_number(kick_reach_cm) +
        ": the filter would rule out kicks from where the opponent kicks");
  // The learner keeps every transition of the experiment.
  const double samples = static_cast<double>(c.training.episodes_per_batch) *
                         c.training.max_batches * max_transitions_per_episode(c.episode);
  const double bytes = samples * sample_bytes_per_transition();
  if (bytes > static_cast<double>(kMemoryBudgetBytes))
    return error_status(
        "training.episodes_per_batch (" + std::to_string(c.training.episodes_per_batch) +
        ") x training.max_batches (" + std::to_string(c.training.max_batches) + ") x " +
        transitions_text(c.episode) + " x " + std::to_string(sample_bytes_per_transition()) +
        " bytes per sample = " + bytes_text(bytes) + " of samples, more than the " +
        bytes_text(static_cast<double>(kMemoryBudgetBytes)) + " an experiment may hold");
  return ok_status();
}

Status check_episode_memory(const ExperimentConfig& c, std::uint64_t episodes,
                            const std::string& what) {
  const double bytes = static_cast<double>(episodes) * max_transitions_per_episode(c.episode) *
                       episode_bytes_per_transition();
  if (bytes <= static_cast<double>(kMemoryBudgetBytes)) return ok_status();
  return error_status(
      what + " (" + std::to_string(episodes) + ") x " + transitions_text(c.episode) + " x " +
      std::to_string(episode_bytes_per_transition()) +
      " bytes per transition = " + bytes_text(bytes) + " of episode results, more than the " +
      bytes_text(static_cast<double>(kMemoryBudgetBytes)) + " a run may hold");
}

Result<ExperimentConfig> config_from_json(const nlohmann::json& j) {
  using R = Result<ExperimentConfig>;
  if (!j.is_object()) return R::failure("configuration must be a JSON object");
  static const std::set<std::string> top = {
      "name",    "seed",     "opponent", "world",    "filter", "control",   "reward",
      "episode", "training", "panning",  "pointing", "greedy", "evaluation"};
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
  for (const Status& s :
       {read_section(j, "world", c.episode.world, kWorld),
        read_section(j, "filter", c.episode.filter, kFilter),
        read_section(j, "control", c.episode.control, kControl),
        read_section(j, "reward", c.episode.reward, kReward),
        read_section(j, "episode", c.episode.episode, kEpisode),
        read_section(j, "training", c.training, kTraining),
        read_section(j, "panning", c.panning, kThreshold),
        read_section(j, "pointing", c.pointing, kThreshold),
        read_section(j, "greedy", c.greedy, kGreedy), read_evaluation(j, c.evaluation)}) {
    if (!s) return R::failure(s.error());
  }
  c.panning.pan_limit_rad = c.pointing.pan_limit_rad = c.episode.world.pan_limit_rad;
  if (Status s = validate_config(c); !s) return s.error_value();
  return c;
}

Result<ExperimentConfig> read_config_file(const std::string& path) {
  auto j = read_json_file(path, "configuration");
  if (!j) return j.error_value();
  auto r = config_from_json(j.value());
  if (!r) return r.error_value(path + ": ");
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
          {"greedy", write_section(c.greedy, kGreedy)},
          {"evaluation",
           {{"enabled", c.evaluation.enabled},
            {"tuning_seed", c.evaluation.tuning_seed},
            {"tuning_episodes", c.evaluation.tuning_episodes},
            {"evaluation_seed", c.evaluation.evaluation_seed},
            {"evaluation_episodes", c.evaluation.evaluation_episodes},
            {"baselines", c.evaluation.baselines},
            {"also", c.evaluation.also},
            {"tuning_values", c.evaluation.tuning_values}}}};
}

}  // namespace activesense
