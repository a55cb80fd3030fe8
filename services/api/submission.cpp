// See submission.hpp.
#include "submission.hpp"

#include <set>
#include <vector>

#include "config/experiment_config.hpp"
#include "crypto.hpp"
#include "policy/policy_file.hpp"
#include "wire/experiment_id.hpp"

namespace activesense::api {

Result<nlohmann::json> parse_json_strictly(std::string_view text, const std::string& what) {
  using R = Result<nlohmann::json>;
  std::vector<std::set<std::string>> keys;
  std::string duplicate;
  const auto callback = [&](int, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
    switch (event) {
      case nlohmann::json::parse_event_t::object_start:
        keys.emplace_back();
        break;
      case nlohmann::json::parse_event_t::object_end:
        if (!keys.empty()) keys.pop_back();
        break;
      case nlohmann::json::parse_event_t::key:
        if (!keys.empty() && !keys.back().insert(parsed.get<std::string>()).second &&
            duplicate.empty())
          duplicate = parsed.get<std::string>();
        break;
      default:
        break;
    }
    return true;
  };
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text.begin(), text.end(), callback);
  } catch (const nlohmann::json::exception& e) {
    // nlohmann's text names the byte position and what it expected; it quotes no input beyond
    // the last token read.
    return R::failure(what + " is not valid JSON: " + json_error_reason(e));
  }
  if (!duplicate.empty())
    return R::failure(what + " has the key \"" + duplicate.substr(0, 64) +
                      "\" twice in one object");
  return j;
}

namespace {

using R = Result<Submission>;

const char* type_of(const nlohmann::json& v) {
  if (v.is_null()) return "null";
  if (v.is_boolean()) return "a boolean";
  if (v.is_number()) return "a number";
  if (v.is_string()) return "a string";
  if (v.is_array()) return "an array";
  return "an object";
}

// A whole number within [lo, hi] (not a boolean, not 3.5, not 1e300).
Result<std::int64_t> whole_number(const nlohmann::json& v, const std::string& field,
                                  std::int64_t lo, std::int64_t hi) {
  const std::string range =
      " must be a whole number from " + std::to_string(lo) + " to " + std::to_string(hi);
  if (v.is_number_integer()) {
    if (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(hi))
      return Result<std::int64_t>::failure(field + range + ", got " + v.dump());
    const std::int64_t n = v.get<std::int64_t>();
    if (n < lo || n > hi) return Result<std::int64_t>::failure(field + range + ", got " + v.dump());
    return n;
  }
  return Result<std::int64_t>::failure(field + range + ", got " +
                                       (v.is_number() ? v.dump() : std::string(type_of(v))));
}

Result<WarmStartFrom> parse_warm_start_from(const nlohmann::json& v) {
  using W = Result<WarmStartFrom>;
  if (!v.is_object())
    return W::failure(std::string("warm_start_from must be an object {experiment_id, "
                                  "policy_version?}, got ") +
                      type_of(v));
  WarmStartFrom w;
  for (const auto& [key, value] : v.items()) {
    if (key == "experiment_id") {
      if (!value.is_string())
        return W::failure(std::string("warm_start_from.experiment_id must be a string, got ") +
                          type_of(value));
      if (Status s =
              wire::ExperimentId::check(value.get<std::string>(), "warm_start_from.experiment_id");
          !s)
        return W::failure(s.error());
      w.experiment_id = value.get<std::string>();
    } else if (key == "policy_version") {
      auto n = whole_number(value, "warm_start_from.policy_version", 1, std::int64_t{1} << 40);
      if (!n) return n.error_value();
      w.policy_version = n.value();
    } else {
      return W::failure("warm_start_from has an unknown field \"" + key.substr(0, 64) +
                        "\" (allowed: experiment_id, policy_version)");
    }
  }
  if (w.experiment_id.empty()) return W::failure("warm_start_from.experiment_id is required");
  return w;
}

}  // namespace

Result<Submission> parse_submission(const nlohmann::json& body) {
  if (!body.is_object())
    return R::failure(std::string("the request body must be a JSON object {config, name?, "
                                  "submission_id?, warm_start_from?, max_attempts?}, got ") +
                      type_of(body));
  Submission s;
  const nlohmann::json* config = nullptr;
  std::optional<std::string> name;
  for (const auto& [key, value] : body.items()) {
    if (key == "submission_id") {
      if (!value.is_string())
        return R::failure(std::string("submission_id must be a string, got ") + type_of(value));
      if (Status st = wire::check_process_id(value.get<std::string>(), "submission_id"); !st)
        return R::failure(st.error());
      s.submission_id = value.get<std::string>();
    } else if (key == "name") {
      if (!value.is_string())
        return R::failure(std::string("name must be a string, got ") + type_of(value));
      if (Status st = wire::check_experiment_label(value.get<std::string>()); !st)
        return R::failure(st.error());
      name = value.get<std::string>();
    } else if (key == "config") {
      config = &value;
    } else if (key == "warm_start_from") {
      auto w = parse_warm_start_from(value);
      if (!w) return w.error_value();
      s.warm_start_from = std::move(w.value());
    } else if (key == "max_attempts") {
      auto n = whole_number(value, "max_attempts", 1, kMaxMaxAttempts);
      if (!n) return n.error_value();
      s.max_attempts = n.value();
    } else {
      return R::failure("the request has an unknown field \"" + key.substr(0, 64) +
                        "\" (allowed: config, name, submission_id, warm_start_from, "
                        "max_attempts)");
    }
  }
  if (!config) return R::failure("config is required: the experiment configuration object");
  if (!config->is_object())
    return R::failure(std::string("config must be an object, got ") + type_of(*config));
  auto parsed = config_from_json(*config);
  if (!parsed) return parsed.error_value("config: ");
  const nlohmann::json full = config_to_json(parsed.value());
  s.config_json = full.dump();
  s.batches_total = parsed->training.max_batches;
  s.name = name ? *name : parsed->name;
  if (Status st = wire::check_experiment_label(s.name); !st)
    return R::failure("config.name: " + st.error());
  nlohmann::json canonical = {{"name", s.name}, {"config", full}, {"max_attempts", s.max_attempts}};
  if (s.warm_start_from) {
    canonical["warm_start_from"] = {{"experiment_id", s.warm_start_from->experiment_id}};
    if (s.warm_start_from->policy_version)
      canonical["warm_start_from"]["policy_version"] = *s.warm_start_from->policy_version;
  }
  s.fingerprint = sha256_hex(canonical.dump());
  return s;
}

}  // namespace activesense::api
